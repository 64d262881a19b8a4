"""Shared checks for the perturbation tests: run a perturbed id beside its plain twin.

Every kind is checked against an unperturbed copy run with the same seed and actions: the
trajectories agree bit for bit up to step T and differ afterwards; a reset restores the
unperturbed model. The tests of each module of effects run these on its kinds
(:class:`PerturbationChecks`).
"""

from typing import ClassVar

import gymnasium as gym
import numpy as np

import timegen  # noqa: F401 (registers the ids and every perturbation kind)
from timegen.envs.mujoco_effects import model_arrays
from timegen.wrappers import ApplyPerturbation

CARTPOLE = "timegen/CartPole-v1"
T = 5


def make(env_id, perturbation=None, **kw):
    kw = {"horizon": None, "max_lifetime": 10_000, **kw}
    if perturbation is not None:
        kw["perturbation"] = perturbation
    return gym.make(env_id, **kw)


def actions_for(env, count, seed=0):
    """A fixed sequence of valid actions (small, inside every control range)."""
    space = env.action_space
    if isinstance(space, gym.spaces.Discrete):
        return [int(a) for a in np.random.default_rng(seed).integers(0, space.n, count)]
    rng = np.random.default_rng(seed)
    return [(0.3 * rng.uniform(-1, 1, space.shape)).astype(space.dtype) for _ in range(count)]


def trajectory(env, actions, seed=3):
    obs, _ = env.reset(seed=seed)
    out = [np.asarray(obs, dtype=np.float64)]
    for action in actions:
        obs, reward, terminated, truncated, _ = env.step(action)
        out.append(np.append(np.asarray(obs, dtype=np.float64), [reward, terminated]))
        if terminated or truncated:
            break
    return out


def stack(env):
    """The wrappers of ``env``, outermost first."""
    while isinstance(env, gym.Wrapper):
        yield env
        env = env.env


def find(env):
    """The :class:`ApplyPerturbation` in ``env``'s stack."""
    return next(w for w in stack(env) if isinstance(w, ApplyPerturbation))


class PerturbationChecks:
    """The checks every kind passes, for the kinds of ``SPECS`` (``{env_id: [spec, ...]}``,
    each spec without its ``@STEP``). Subclass it as ``Test...`` to collect them.
    """

    SPECS: ClassVar[dict[str, list[str]]] = {}

    def pytest_generate_tests(self, metafunc):
        if "spec" in metafunc.fixturenames:
            pairs = [(env_id, spec) for env_id, specs in self.SPECS.items() for spec in specs]
            metafunc.parametrize(("env_id", "spec"), pairs, ids=[f"{e}-{s}" for e, s in pairs])

    def test_identical_up_to_t_and_different_after(self, env_id, spec):
        plain, perturbed = make(env_id), make(env_id, f"{spec}@{T}")
        actions = actions_for(plain, T + 3)
        a, b = trajectory(plain, actions), trajectory(perturbed, actions)
        physics = not spec.startswith("sensor")
        for step in range(min(len(a), len(b))):
            # with sensors the observation of step T already changes; with physics step T + 1
            if step < T or (step == T and physics):
                np.testing.assert_array_equal(a[step], b[step], err_msg=f"step {step}")
        last = T + 1 if physics else T
        assert not np.array_equal(a[last], b[last]), f"no change at step {last}"

    def test_reset_restores_the_unperturbed_world(self, env_id, spec):
        env = make(env_id, f"{spec}@{T}")
        base = env.unwrapped
        before = model_arrays(base.model) if hasattr(base, "model") else dict(vars(base))
        env.reset(seed=0)
        for action in actions_for(env, T):
            env.step(action)
        assert find(env).active
        env.reset(seed=0)
        assert not find(env).active
        after = model_arrays(base.model) if hasattr(base, "model") else dict(vars(base))
        for name, value in before.items():
            if isinstance(value, np.ndarray):
                np.testing.assert_array_equal(after[name], value, err_msg=name)
            elif isinstance(value, float):
                assert after[name] == value, name
