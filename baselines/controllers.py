"""Hand-wired balancing individuals for CartPole: long lifetimes for benchmarks and tests.

Random parameters drop the pole within ~10 steps, which says nothing about the speed of a
long lifetime. These individuals route a linear balancing controller
``push right iff k · (x, ẋ, θ, θ̇) > 0`` through the network (all other weights zero) and
set every rule coefficient to zero, so plasticity is computed every step but changes
nothing. They balance for the whole benchmark horizon.
"""

from __future__ import annotations

import numpy as np

from timegen.baselines.agents import PlasticAgent

ANN_GAINS = np.array([0.5, 1.0, 10.0, 2.0])
"""``k`` for ANNs: cart position, cart velocity, pole angle, pole angular velocity."""
SNN_GAINS = np.array([2.6, 1.2, 24.0, 4.9])
"""``k`` for SNNs with the default settings (found by a small random search)."""


def balancing_params(agent: PlasticAgent) -> np.ndarray:
    """One individual ``(M,)`` of ``agent`` (CartPole shapes) wired as a balancing controller."""
    if (agent.obs_dim, agent.action_dim, agent.discrete) != (4, 2, True):
        raise ValueError("balancing_params needs a CartPole agent (obs_dim=4, action_dim=2)")
    mats = {k: np.zeros((1, *shape)) for k, shape in agent.layout.entries}
    if agent.family == "ann":
        mats["W1"][0, 0, :] = 0.1 * ANN_GAINS  # h1_0 = tanh(0.1 k·s)
        mats["W2"][0, 0, 0] = 1.0
        mats["W3"][0, 1, 0], mats["W3"][0, 0, 0] = 1.0, -1.0  # right iff h2_0 > 0
    else:
        # inputs: [s+, s-]; hidden_0 fires for k·s > 0, hidden_1 for k·s < 0
        k = SNN_GAINS
        mats["W1"][0, 0, :] = np.concatenate([k, -k])
        mats["W1"][0, 1, :] = np.concatenate([-k, k])
        mats["W2"][0, 0, 0] = mats["W2"][0, 1, 1] = 5.0
        mats["W3"][0, 1, 0] = mats["W3"][0, 0, 1] = 5.0
    return agent.layout.flatten(mats)[0]
