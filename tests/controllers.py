"""Scripted CartPole controllers with known behaviour, shared by the tests and benchmarks.

- Linear controllers ``push right iff k · (x, ẋ, θ, θ̇) > 0`` for a Gymnasium-style loop
  (:func:`linear_policy`).
- Hand-wired balancing individuals of the reference agents (:func:`balancing_params`):
  random parameters drop the pole within ~10 steps, which says nothing about the speed of a
  long lifetime. These route the linear controller through the network (all other weights
  zero) and set every rule coefficient to zero, so plasticity is computed every step but
  changes nothing. They balance for the whole benchmark horizon.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from gymnasium.envs.classic_control.cartpole import CartPoleEnv

if TYPE_CHECKING:
    from timegen.baselines.agents import PlasticAgent

BALANCING_GAINS = np.array([0.5, 1.0, 10.0, 2.0])
"""A linear controller that keeps the pole up for at least 20,000 steps from every seed."""

WEAK_GAINS = np.array([0.0, 0.0, 1.0, 1.0])
"""``theta + theta_dot > 0``: balances for a while, then the cart drifts off the track
(2,618 steps from seed 1 on Gymnasium's CartPoleEnv)."""

ANN_GAINS = BALANCING_GAINS
"""``k`` of the hand-wired ANNs: cart position, cart velocity, pole angle, angular velocity."""

SNN_GAINS = np.array([2.6, 1.2, 24.0, 4.9])
"""``k`` of the hand-wired SNNs with the default settings (found by a small random search)."""


SNN_POPULATION_GAINS = 3 * SNN_GAINS
"""``k`` of the hand-wired SNNs with ``encoding="population"`` (they balance with CartPole's
observation scale, ``tests.baselines.options.CARTPOLE_OBS_SCALE``)."""


def linear_policy(gains: np.ndarray, obs: np.ndarray) -> int:
    """Push right when ``gains · obs > 0``."""
    return int(np.dot(gains, obs) > 0)


def lifespan_on_gymnasium(gains: np.ndarray, seed: int, cap: int = 100_000) -> int:
    """Steps until Gymnasium's own CartPoleEnv terminates under the controller (or ``cap``)."""
    env = CartPoleEnv()
    obs, _ = env.reset(seed=seed)
    for step in range(1, cap + 1):
        obs, _, terminated, _, _ = env.step(linear_policy(gains, obs))
        if terminated:
            return step
    return cap


def balancing_params(agent: PlasticAgent) -> np.ndarray:
    """One individual ``(M,)`` of ``agent`` (CartPole shapes) wired as a balancing controller."""
    if (agent.obs_dim, agent.action_dim, agent.discrete) != (4, 2, True):
        raise ValueError("balancing_params needs a CartPole agent (obs_dim=4, action_dim=2)")
    mats = {k: np.zeros((1, *shape)) for k, shape in agent.layout.entries}
    if agent.family == "ann":
        mats["W1"][0, 0, :] = 0.1 * ANN_GAINS  # h1_0 = tanh(0.1 k·s)
        mats["W2"][0, 0, 0] = 1.0
        mats["W3"][0, 1, 0], mats["W3"][0, 0, 0] = 1.0, -1.0  # right iff h2_0 > 0
    elif agent.snn.encoding == "population":
        # neuron j of component k is tuned to c_j; Σ_j c_j·(current_kj) = G·z_k (hat curves
        # interpolate linearly), so these weights read out k·z through the input spikes
        k = agent.snn.inputs_per_component
        centres = np.linspace(-1.0, 1.0, k)
        mats["W1"][0, 0, :] = np.outer(SNN_POPULATION_GAINS, centres).ravel()
        mats["W1"][0, 1, :] = -mats["W1"][0, 0, :]
    elif agent.snn.encoding == "direct":
        # inputs: the scaled observation itself; hidden_0 fires for k·s > 0, hidden_1 for < 0
        # ``SNN_GAINS`` as currents: the input gain already multiplies the observation
        mats["W1"][0, 0, :] = SNN_GAINS / agent.snn.input_gain
        mats["W1"][0, 1, :] = -mats["W1"][0, 0, :]
    else:
        # inputs: [s+, s-]; hidden_0 fires for k·s > 0, hidden_1 for k·s < 0
        k = SNN_GAINS
        mats["W1"][0, 0, :] = np.concatenate([k, -k])
        mats["W1"][0, 1, :] = np.concatenate([-k, k])
    if agent.family == "snn":
        mats["W2"][0, 0, 0] = mats["W2"][0, 1, 1] = 5.0
        mats["W3"][0, 1, 0] = mats["W3"][0, 0, 1] = 5.0
    return agent.layout.flatten(mats)[0]
