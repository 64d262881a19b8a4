"""Reference plastic agents for timegen: ANNs (Hebbian, Oja, ABCD) and SNNs (STDP, rate Oja,
rate ABCD) with IF/LIF neurons, after Schmidgall & Hays, "Stable Lifelong Learning".

``AGENTS`` maps each kind to its class; :func:`make_agent` builds one; the numba kernel
:func:`cartpole_lifetimes` runs whole CartPole lifetimes of a population in compiled code;
:func:`save_checkpoint` / :func:`load_checkpoint` store parameters with their metadata.
Weights are shaped ``(population, post, pre)`` throughout.
"""

from timegen.baselines.agents import AGENTS, BACKENDS, AgentSpec, PlasticAgent, make_agent
from timegen.baselines.checkpoint import (
    Checkpoint,
    CheckpointError,
    load_checkpoint,
    save_checkpoint,
)
from timegen.baselines.kernels import CartPoleLifetimes, cartpole_initial_states, cartpole_lifetimes
from timegen.baselines.neurons import SNNSettings

__all__ = [
    "AGENTS",
    "BACKENDS",
    "AgentSpec",
    "CartPoleLifetimes",
    "Checkpoint",
    "CheckpointError",
    "PlasticAgent",
    "SNNSettings",
    "cartpole_initial_states",
    "cartpole_lifetimes",
    "load_checkpoint",
    "make_agent",
    "save_checkpoint",
]

from timegen.baselines import (
    najarro_risi,  # noqa: F401  (registers the ann-abcd-nr variant)
    rule_forms,  # noqa: F401  (registers the rule-form variants)
)
