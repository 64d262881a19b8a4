"""Point 3 of the kernels' tolerance contract: over many lifetimes of shipped checkpoints,
the compiled kernels' lifespans are statistically indistinguishable from the numpy
reference's (``timegen.baselines.kernels``)."""

from pathlib import Path

import numpy as np
import pytest
from gymnasium.envs.classic_control.cartpole import CartPoleEnv
from scipy import stats

from timegen.baselines.checkpoint import load_checkpoint
from timegen.baselines.kernels import cartpole_lifetimes, cartpole_lifetimes_single

CHECKPOINTS = Path(__file__).resolve().parents[2] / "baselines" / "checkpoints"
LIFETIMES = 24
CAP = 1_000
SEEDS = list(range(5_000, 5_000 + LIFETIMES))


def reference_lifespans(agent, params: np.ndarray, seeds: list[int], cap: int) -> np.ndarray:
    """Lifespans of the numpy reference agent on Gymnasium's CartPoleEnv, all lifetimes
    stepped together (a lifetime that ended is no longer stepped or counted)."""
    n = len(seeds)
    agent.set_params(np.tile(params, (n, 1)))
    envs = [CartPoleEnv() for _ in seeds]
    obs = np.stack([env.reset(seed=s)[0] for env, s in zip(envs, seeds, strict=True)])
    life = np.full(n, cap)
    alive = np.ones(n, bool)
    for t in range(cap):
        actions = agent.act(obs)
        for i in np.flatnonzero(alive):
            if agent.diverged[i]:
                life[i], alive[i] = t, False
                continue
            obs[i], _, terminated, _, _ = envs[i].step(int(actions[i]))
            if terminated:
                life[i], alive[i] = t + 1, False
        if not alive.any():
            break
    return life


def indistinguishable(a: np.ndarray, b: np.ndarray) -> bool:
    """The contract's test: the same lifespan in at least 90 % of paired lifetimes, and a
    two-sample Kolmogorov-Smirnov test that does not reject at the 1 % level."""
    same = np.mean(a == b)
    if np.array_equal(a, b):
        return True
    return bool(same >= 0.9 and stats.ks_2samp(a, b).pvalue >= 0.01)


@pytest.mark.slow  # the numpy reference steps 48 lifetimes for a minute; CI runs it (.ci/run)
@pytest.mark.parametrize("name", ["ann-oja-ff-h100-s0", "snn-stdp-ff-h400-s0"])
def test_kernels_match_the_reference_over_many_lifetimes(name):
    checkpoint = load_checkpoint(CHECKPOINTS / f"{name}.npz")
    reference = reference_lifespans(checkpoint.make_agent(), checkpoint.params, SEEDS, CAP)
    agent = checkpoint.make_agent(backend="numba")
    params = np.tile(checkpoint.params, (LIFETIMES, 1))
    for kernel in (cartpole_lifetimes, cartpole_lifetimes_single):
        got = kernel(agent, params, None, max_lifetime=CAP, seeds=SEEDS).lifespan
        assert indistinguishable(reference, got), (kernel.__name__, reference, got)
    assert len(set(reference.tolist())) > 1  # the lifetimes differ: the test has power


def test_the_contract_test_can_fail():
    """Lifespans shifted by a fifth, as an off kernel would give, are told apart."""
    rng = np.random.default_rng(0)
    a = rng.integers(100, 1_000, LIFETIMES * 4)
    assert indistinguishable(a, a.copy())
    assert not indistinguishable(a, (a * 0.8).astype(int))
    assert not indistinguishable(a, rng.permutation(a))  # same distribution, unpaired
