"""Scripted CartPole controllers with known behaviour, shared by the tests."""

import numpy as np

BALANCING_GAINS = np.array([0.5, 1.0, 10.0, 2.0])
"""A linear controller that keeps the pole up for at least 20,000 steps from every seed."""

WEAK_GAINS = np.array([0.0, 0.0, 1.0, 1.0])
"""``theta + theta_dot > 0``: balances for a while, then the cart drifts off the track
(2,618 steps from seed 1 on Gymnasium's CartPoleEnv)."""


def linear_policy(gains: np.ndarray, obs: np.ndarray) -> int:
    """Push right when ``gains · obs > 0``."""
    return int(np.dot(gains, obs) > 0)


def lifespan_on_gymnasium(gains: np.ndarray, seed: int, cap: int = 100_000) -> int:
    """Steps until Gymnasium's own CartPoleEnv terminates under the controller (or ``cap``)."""
    from gymnasium.envs.classic_control.cartpole import CartPoleEnv

    env = CartPoleEnv()
    obs, _ = env.reset(seed=seed)
    for step in range(1, cap + 1):
        obs, _, terminated, _, _ = env.step(linear_policy(gains, obs))
        if terminated:
            return step
    return cap
