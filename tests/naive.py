"""The naive loop every kernel speed is measured against: one Gymnasium ``CartPoleEnv``
stepped in Python with one textbook numpy Oja 4-32-32-2 ANN (``np.tanh(W @ x)``,
``np.outer``), the loop a user would write first."""

from __future__ import annotations

import itertools

import numpy as np
from gymnasium.envs.classic_control.cartpole import CartPoleEnv


class NaiveOjaAgent:
    """A textbook numpy Oja ANN, one individual: the peer of the naive loop."""

    def __init__(self, rng: np.random.Generator, sizes=(4, 32, 32, 2), alpha=0.01):
        self.w = [rng.normal(0, 1 / np.sqrt(a), (b, a)) for a, b in itertools.pairwise(sizes)]
        self.alpha = alpha

    def act(self, obs: np.ndarray) -> int:
        x = obs
        for k, w in enumerate(self.w):
            y = np.tanh(w @ x)
            self.w[k] = (1 - self.alpha) * w + self.alpha * np.outer(y, x - w.T @ y)
            x = y
        return int(np.argmax(x))


def naive_loop(steps: int) -> None:
    """``steps`` agent-steps of the naive loop (episodes restart when the pole falls)."""
    env = CartPoleEnv()
    agent = NaiveOjaAgent(np.random.default_rng(0))
    obs, _ = env.reset(seed=0)
    for _ in range(steps):
        obs, _, terminated, _, _ = env.step(agent.act(obs))
        if terminated:
            obs, _ = env.reset()
