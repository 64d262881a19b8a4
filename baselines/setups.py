"""The CartPole sensitivity setups (issue 25, part 3): what the paper leaves open, one named
change each of the sensitivity grid :data:`CARTPOLE_SENSITIVITY`.

- budget: ``until-h`` (timegen's own rule, the reference), ``fixed-after-h``,
  ``five-lifetimes``;
- plasticity scale: ``scale-1e-2``, ``scale-1e-1``;
- rule form: ``snn-oja-as-printed``, ``stdp-soft-bound`` (:func:`with_rule_form`: only the
  replaced kind's rows, judged in the paper kind's role, ``Experiment.stands_for``).

:data:`SETUP_NOTES` says what each changes and why; each is ``timegen reproduce cartpole
--setup NAME [--quick]``, in its own run folder; :mod:`timegen.baselines.sensitivity` reads
them back into the claim × setup table.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

from timegen.baselines.reproduce import CARTPOLE, PAPER_KINDS, SETUPS, Experiment
from timegen.baselines.training import RECIPE

CARTPOLE_SENSITIVITY = replace(
    CARTPOLE,
    name="cartpole-until-h",
    kinds=PAPER_KINDS,
    extensions=(),
    topologies=("ff",),
    horizons=(400, 800, 1600),
)
"""The grid every sensitivity setup re-runs (:data:`SETUP_NOTES`): the paper grid
(:data:`CARTPOLE`, 216 cells) does not fit 2 cores once per setup, so it is the ff rows of
the 4 paper kinds (ann-oja, ann-abcd, snn-oja, snn-stdp) at H = 400, 800 and 1600, seeds
0, 1, 2 (36 cells), evaluated like :data:`CARTPOLE`: 5 uncapped lifetimes to 10⁷ steps,
frozen twins capped at 10⁶, the best θ and the yardsticks. H ≥ 400 is where claim 2 speaks,
and three horizons still give claim 1 a slope. This choice was fixed (2026-12-21) before
any sensitivity result was seen. As it stands it is the ``until-h`` setup: timegen's own
budget and scale."""
CARTPOLE_SENSITIVITY_QUICK = replace(
    CARTPOLE_SENSITIVITY,
    horizons=(400,),
    seeds=(0,),
    generations=60,
    episodes=2,
    max_lifetime=100_000,
    es=replace(RECIPE, population=32),
)
"""The reduced sensitivity grid (``--quick``): :data:`CARTPOLE_QUICK`'s budget at H = 400."""


RULE_FORM_SETUPS: dict[str, dict[str, str]] = {
    "snn-oja-as-printed": {"snn-oja": "snn-oja-printed"},
    "stdp-soft-bound": {"snn-stdp": "snn-stdp-soft"},
}
"""The rule-form setups of the CartPole sensitivity study: setup -> {kind of the grid: the kind
that replaces it} (:mod:`timegen.baselines.rule_forms`). ``snn-oja-as-printed``: the paper's
SNN-Oja equation as printed (``η (x̄_post − W x̄_pre) x̄_preᵀ`` with decay) instead of the
subspace form; ``stdp-soft-bound``: STDP with multiplicative soft bounds ``A₊(W)``,
``A₋(W)`` instead of additive amplitudes. Everything else (front end, θ units, ES, budget,
seeds) is the grid's own. :func:`with_rule_form` builds a setup's grid."""


def with_rule_form(exp: Experiment, setup: str) -> Experiment:
    """The grid of rule-form ``setup`` on ``exp``: only the kinds it replaces, each swapped
    for its rule form (the other rows are ``exp``'s own: same seeds and settings, same bits),
    named ``<exp.name>-<setup>``. Agents in its tables are named by the new kinds (e.g.
    ``snn-oja-printed-ff`` where ``exp`` has ``snn-oja-ff``)."""
    swap = RULE_FORM_SETUPS.get(setup)
    if swap is None:
        raise ValueError(f"unknown rule-form setup {setup!r}; choose from {list(RULE_FORM_SETUPS)}")
    kinds = tuple(swap[k] for k in exp.kinds if k in swap)
    if not kinds:
        raise ValueError(
            f"setup {setup!r} replaces {sorted(swap)}, none of which is in {exp.name}'s kinds "
            f"{list(exp.kinds)}"
        )
    extensions = tuple(swap[k] for k in exp.extensions if k in swap)
    stands_for = tuple((new, old) for old, new in swap.items() if old in exp.kinds)
    return replace(exp, name=f"{exp.name}-{setup}", kinds=kinds, extensions=extensions,
                   stands_for=stands_for)  # fmt: skip


def _rule_form_setup(setup: str, what: str, why: str) -> Setup:
    """The :class:`Setup` of rule-form ``setup`` on :data:`CARTPOLE_SENSITIVITY`: its kinds
    (the replaced ones only: the others would be ``until-h``'s own rows, bit for bit) and the
    paper kinds they stand for in the verdicts."""
    grid = with_rule_form(CARTPOLE_SENSITIVITY, setup)
    return Setup("rule form", {"kinds": grid.kinds, "stands_for": grid.stands_for}, what, why)


@dataclass(frozen=True)
class Setup:
    """One named setting the paper leaves open, as a change of the sensitivity grid."""

    group: str
    """The open choice it varies: ``budget``, ``plasticity scale`` or ``rule form``."""
    changes: dict[str, Any]
    """The :class:`Experiment` fields it sets (the rest is :data:`CARTPOLE_SENSITIVITY`)."""
    what: str
    """What it changes, in words."""
    why: str
    """Why it is one of the paper's open choices."""
    quick: dict[str, Any] | None = None
    """The changes of its ``--quick`` grid, where they differ from ``changes``."""


SETUP_NOTES = {
    "until-h": Setup(
        "budget",
        {},
        "nothing: train until the population's mean lifespan reaches 0.95·H in 3 "
        "consecutive generations (at most 300), 1 lifetime per candidate, rate = "
        "10⁻³·max(θ, 0)",
        "the paper gives neither a stopping rule nor a budget; this is timegen's own rule "
        "(the last generation's worst candidate may live only 0.2-0.5·H)",
    ),
    "fixed-after-h": Setup(
        "budget",
        {"extra_generations": 100},
        "train 100 more generations after reaching 0.95·H (a cell that never reaches it "
        "still stops at 300)",
        "the paper does not say how long past H it trained; a fixed budget after H asks "
        "whether the verdicts hold once every candidate, not only the mean, lives to H",
        quick={"extra_generations": 10},
    ),
    "five-lifetimes": Setup(
        "budget",
        {"train_episodes": 5},
        "5 lifetimes per candidate, its fitness their mean (otherwise until-h)",
        "the paper does not say how many lifetimes a candidate's fitness averages; one "
        "lifetime rewards a lucky start",
    ),
    "scale-1e-2": Setup(
        "plasticity scale",
        {"rate_scale": 1e-2},
        "rate = 10⁻²·max(θ, 0); θ₀ of a rate stays U(0, 0.1), so initial rates are 10⁻²·U(0, 0.1)",
        "the paper gives no scale for the plasticity rates; at 10⁻³ the evolved rates are "
        "~10⁻⁴ and the agents nearly static",
    ),
    "scale-1e-1": Setup(
        "plasticity scale",
        {"rate_scale": 1e-1},
        "rate = 10⁻¹·max(θ, 0); initial rates 10⁻¹·U(0, 0.1)",
        "the paper gives no scale for the plasticity rates; one decade above scale-1e-2, "
        "initial rates up to 10⁻² change a weight within one lifetime",
    ),
    "snn-oja-as-printed": _rule_form_setup(
        "snn-oja-as-printed",
        "snn-oja's rows trained as snn-oja-printed: Eq. SNNOJA as printed, "
        "η (x̄_post − W x̄_pre) x̄_preᵀ with decay, rates averaged over an env step's sub-steps",
        "the paper prints an SNN-Oja with averaged rates; timegen's snn-oja is the subspace "
        "form on per-step rates",
    ),
    "stdp-soft-bound": _rule_form_setup(
        "stdp-soft-bound",
        "snn-stdp's rows trained as snn-stdp-soft: A₊(W) = A₊[1 − W/w_b]₊, "
        "A₋(W) = A₋[1 + W/w_b]₊, w_b = 4·6/√n_pre",
        "the paper writes A₊(W), A₋(W) (weight-dependent) and gives no form; timegen's "
        "snn-stdp is additive",
    ),
}
"""The CartPole sensitivity setups: name -> what it changes of :data:`CARTPOLE_SENSITIVITY`
and why it is open. ``until-h`` is the 10⁻³ plasticity scale and today's budget. Each is
``timegen reproduce cartpole --setup NAME`` (``--quick``: on
:data:`CARTPOLE_SENSITIVITY_QUICK`), in its own run folder
``reproduce-cartpole-NAME[-quick]``."""


def setup_table() -> str:
    """:data:`SETUP_NOTES` as a Markdown table: setup, its changes, what and why."""
    rows = ["| setup | changes | what it changes | why it is open |", "|---|---|---|---|"]
    for name, note in SETUP_NOTES.items():
        changes = ", ".join(f"{k}={v!r}" for k, v in note.changes.items()) or "none"
        rows.append(f"| `{name}` | {changes} | {note.what} | {note.why} |")
    return "\n".join(rows)


def setup_grid(name: str, quick: bool) -> Experiment:
    """The sensitivity grid of setup ``name`` (:data:`SETUP_NOTES`), reduced with ``quick``."""
    setup = SETUP_NOTES[name]
    changes = setup.quick if quick and setup.quick is not None else setup.changes
    base = CARTPOLE_SENSITIVITY_QUICK if quick else CARTPOLE_SENSITIVITY
    return replace(base, name=f"cartpole-{name}", **changes)


CARTPOLE_SETUPS = {("cartpole", n, q): setup_grid(n, q) for n in SETUP_NOTES for q in (False, True)}
"""The sensitivity setups as ``(experiment, setup, quick) -> grid``."""
ALL_SETUPS = {**SETUPS, **CARTPOLE_SETUPS}
"""Every named setup ``timegen reproduce --setup`` runs: the Ant's
(:data:`timegen.baselines.reproduce.SETUPS`) and the CartPole sensitivity setups."""
