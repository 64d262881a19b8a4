"""Other forms of the paper's SNN rules, where its text leaves the form open: two agent kinds
outside the reference grid, for the rule-form rows of the CartPole sensitivity study.

- ``snn-oja-printed``: the SNN-Oja equation exactly as the paper prints it (Eq. SNNOJA,
  :func:`timegen.baselines.rules.rate_oja_printed`), ``W(t+Δτ) = (1 − η) W + η (x̄_post −
  W x̄_pre) x̄_preᵀ`` on spike rates averaged over the sub-steps of one env step, where the
  reference ``snn-oja`` uses the subspace form ``η (x̄_post (x̄_pre − Wᵀ x̄_post)ᵀ − W)``.
- ``snn-stdp-soft``: STDP with the weight-dependent amplitudes the paper's notation
  ``A₊(W)``, ``A₋(W)`` writes, as multiplicative soft bounds (van Rossum et al. 2000,
  Gütig et al. 2003; :func:`timegen.baselines.rules.stdp_soft`, bound
  :func:`timegen.baselines.parameters.stdp_bound`), where ``snn-stdp`` is additive.

Each has its base kind's parameters (same layout, same θ units, same front end); only the
update differs. Both run in the numpy reference and in both kernel families (same bits).
Registered in :data:`timegen.baselines.agents.VARIANTS` on import (``timegen.baselines``
imports this module).
"""

from __future__ import annotations

from timegen.baselines.agents import VARIANTS, _agent_class

RULE_FORM_KINDS: dict[str, str] = {"snn-oja-printed": "snn-oja", "snn-stdp-soft": "snn-stdp"}
"""New kind -> the reference kind whose rule form it replaces."""

for _kind in RULE_FORM_KINDS:
    VARIANTS[_kind] = _agent_class(_kind, "snn", _kind.removeprefix("snn-"))
