"""Scripted third-party agents with known behaviour, loaded by submissions in the tests.

Each factory is called as ``factory(env_id=..., horizon=..., checkpoint=..., **kwargs)``.
"""

import time

import numpy as np

BALANCING_GAINS = np.array([0.5, 1.0, 10.0, 2.0])


class Linear:
    """Push right when ``gains · obs > 0`` (balances CartPole indefinitely)."""

    def __init__(self, gains=BALANCING_GAINS):
        self.gains = np.asarray(gains)

    def reset(self, seed=None):
        pass

    def act(self, obs):
        return int(np.dot(self.gains, obs) > 0)


class Random:
    """Uniform random actions from ``numpy.random.default_rng(seed)``."""

    def reset(self, seed=None):
        self.rng = np.random.default_rng(seed)

    def act(self, obs):
        return int(self.rng.integers(2))


class Misbehaving(Linear):
    """Balances, then at step ``at`` does ``what``: raise, hang, nan or shape."""

    def __init__(self, what, at=3):
        super().__init__()
        self.what, self.at = what, at

    def reset(self, seed=None):
        self.step = 0

    def act(self, obs):
        self.step += 1
        if self.step <= self.at:
            return super().act(obs)
        if self.what == "raise":
            raise ValueError("the agent broke on purpose")
        if self.what == "hang":
            time.sleep(3600)
        if self.what == "nan":
            return float("nan")
        return [0, 1]


def balancer(env_id, horizon, checkpoint=None, **kwargs):
    return Linear()


def random_agent(env_id, horizon, checkpoint=None, **kwargs):
    return Random()


def misbehaving(env_id, horizon, checkpoint=None, what="raise", at=3):
    return Misbehaving(what, at)


def from_gains_file(env_id, horizon, checkpoint=None):
    """Reads its gains from a text checkpoint (four numbers)."""
    return Linear(np.loadtxt(checkpoint))


class Chatty:
    """Always pushes left (CartPole falls in ~10 steps), printing ``size`` characters on
    stdout and on stderr at every step."""

    def __init__(self, size):
        self.size = size

    def reset(self, seed=None):
        pass

    def act(self, obs):
        import sys

        print("x" * self.size)
        print("e" * self.size, file=sys.stderr)
        return 0


def chatty(env_id, horizon, checkpoint=None, size=1000):
    return Chatty(size)
