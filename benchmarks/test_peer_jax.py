"""The peer a user would otherwise pick: the same Oja ANN in JAX over gymnax's CartPole.

Run (optional extra ``bench``, not in CI; skipped where jax or gymnax is missing)::

    pip install -e ".[dev,bench]"
    pytest benchmarks/test_peer_jax.py --benchmark-enable

Measured in the same run, agent + environment steps per second, population ``P`` of 64 and
256, every lifetime 2,000 steps (agent-steps = ``P * 2,000`` per round):

- ``test_jax_gymnax_oja[P]``: timegen's ``ann-oja`` ff network (4 -> 32 -> 32 -> 2, the
  rational tanh of :func:`timegen.baselines.numerics.fast_tanh` on every layer, argmax of
  the 2 outputs as the action, :func:`timegen.baselines.rules.oja` with its per-synapse
  ``α`` on all three weight matrices) written in ``jax.numpy``; one lifetime is a
  ``jax.lax.scan`` over the steps of gymnax's ``CartPole-v1`` (whose ``step`` auto-resets),
  batched over the population with ``jax.vmap``, jitted, float32, on one host device.
- ``test_jax_gymnax_oja_pmap[256]``: the same, the population split over 2 host devices
  with ``jax.pmap`` (``XLA_FLAGS=--xla_force_host_platform_device_count=2``, set here
  before jax is imported): the fastest JAX form on 2 cores.
- ``test_timegen_kernel_oja[P]``: :func:`timegen.baselines.cartpole_lifetimes` on the same
  network, as ``benchmarks/test_agents.py::test_kernel`` measures it. Its ratio (printed by
  ``benchmarks/conftest.py`` and in the "timegen kernel vs JAX" section) is timegen's
  speed-up over JAX.

Both sides run the hand-wired balancers of ``tests/controllers.py`` (rule
coefficients zero: every Oja update is computed but changes nothing), so every individual
lives the whole horizon on both sides and the step count is exact. JAX is compiled once
outside the timed region; each timed call ends in ``block_until_ready``.
``test_jax_step_matches_numpy_reference`` holds the JAX network equal to timegen's numpy
reference (one step of :func:`~timegen.baselines.rules.oja`, and one step of the agent).
"""

from __future__ import annotations

import os
from collections.abc import Callable

import numpy as np
import pytest

from tests.controllers import balancing_params
from timegen.baselines import cartpole_lifetimes, make_agent, rules
from timegen.baselines.numerics import TANH_CLAMP, TINY

HOST_DEVICES = 2
_FLAG = f"--xla_force_host_platform_device_count={HOST_DEVICES}"
if "xla_force_host_platform_device_count" not in os.environ.get("XLA_FLAGS", ""):
    os.environ["XLA_FLAGS"] = f"{os.environ.get('XLA_FLAGS', '')} {_FLAG}".strip()

jax = pytest.importorskip("jax")
gymnax = pytest.importorskip("gymnax")
jnp = jax.numpy

HORIZON = 2_000
POPS = (64, 256)
LAYERS = 3  # W1: 4 -> 32, W2: 32 -> 32, W3: 32 -> 2
JAX_VMAP = "test_jax_gymnax_oja"
JAX_PMAP = "test_jax_gymnax_oja_pmap"
TIMEGEN = "test_timegen_kernel_oja"
BASELINE = {64: f"{JAX_VMAP}[64]", 256: f"{JAX_PMAP}[256]"}
"""The JAX benchmark each ``test_timegen_kernel_oja[P]`` is compared with (the fastest)."""

Weights = tuple  # (W1, W2, W3), each (post, pre) for one individual or (P, post, pre)


# ------------------------------------------------------------------- the network in JAX


def fast_tanh(x: jax.Array) -> jax.Array:
    """timegen's rational tanh (Lambert's continued fraction, order 7) on ``x`` clamped."""
    xc = jnp.clip(x, -TANH_CLAMP, TANH_CLAMP)
    x2 = xc * xc
    num = xc * (135135.0 + x2 * (17325.0 + x2 * (378.0 + x2)))
    den = 135135.0 + x2 * (62370.0 + x2 * (3150.0 + x2 * 28.0))
    return num / den


def oja(w: jax.Array, alpha: jax.Array, pre: jax.Array, post: jax.Array) -> jax.Array:
    """:func:`timegen.baselines.rules.oja` for one individual: ``W + α ⊙ (x^(l) vᵀ − W)``.

    ``v = x^(l-1) − Wᵀ x^(l)``; results below the smallest normal float32 flushed to zero.
    """
    v = pre - w.T @ post
    new = w + alpha * (jnp.outer(post, v) - w)
    return jnp.where(jnp.abs(new) < TINY, jnp.float32(0.0), new)


def network_step(ws: Weights, alphas: Weights, obs: jax.Array) -> tuple[Weights, jax.Array]:
    """One env step of one individual: forward pass, then Oja on every layer's weights."""
    xs = [obs]
    for w in ws:
        xs.append(fast_tanh(w @ xs[-1]))
    pairs = enumerate(zip(ws, alphas, strict=True))
    new = tuple(oja(w, a, xs[k], xs[k + 1]) for k, (w, a) in pairs)
    return new, xs[-1]


def lifetime(
    ws: Weights, alphas: Weights, key: jax.Array, horizon: int
) -> tuple[Weights, jax.Array]:
    """One individual's lifetime on gymnax CartPole: final weights and total reward."""
    env, env_params = gymnax.make("CartPole-v1")
    key, reset_key = jax.random.split(key)
    obs, state = env.reset(reset_key, env_params)

    def body(carry, _):
        ws, state, obs, key, ret = carry
        ws, out = network_step(ws, alphas, obs)
        key, step_key = jax.random.split(key)
        obs, state, reward, _, _, _ = env.step(step_key, state, jnp.argmax(out), env_params)
        return (ws, state, obs, key, ret + reward), None

    init = (ws, state, obs, key, jnp.float32(0.0))
    (ws, _, _, _, ret), _ = jax.lax.scan(body, init, None, length=horizon)
    return ws, ret


def population(pop: int) -> tuple[Weights, Weights, jax.Array]:
    """``pop`` balancing ``ann-oja`` ff individuals: weights, ``α`` (both float32), keys."""
    agent = make_agent("ann-oja", 4, 2, True)
    mats = agent.layout.unflatten(np.tile(balancing_params(agent), (pop, 1)))
    ws = tuple(jnp.asarray(mats[f"W{k}"]) for k in range(1, LAYERS + 1))
    alphas = tuple(jnp.asarray(mats[f"W{k}.alpha"]) for k in range(1, LAYERS + 1))
    return ws, alphas, jax.random.split(jax.random.key(0), pop)


def vmapped(horizon: int) -> Callable:
    """Jitted lifetimes of a population on one device (``vmap`` over ``lax.scan``)."""
    return jax.jit(jax.vmap(lambda w, a, k: lifetime(w, a, k, horizon)))


def pmapped(horizon: int) -> Callable:
    """Lifetimes of a population split over the host devices: ``pmap`` of :func:`vmapped`."""
    return jax.pmap(jax.vmap(lambda w, a, k: lifetime(w, a, k, horizon)))


def split(tree, parts: int):
    """``(P, ...)`` leaves -> ``(parts, P / parts, ...)``."""
    return jax.tree.map(lambda a: a.reshape(parts, a.shape[0] // parts, *a.shape[1:]), tree)


# ------------------------------------------------------------------- summary table


def peer_table(rates: dict[str, tuple[float, dict]]) -> list[str]:
    """timegen's speed-up over every JAX form at the same population."""
    speed = {name: items for name, (items, _) in rates.items()}
    return [
        f"{ours:28s} {speed[ours]:12,.0f} agent-steps/s"
        f"  x{speed[ours] / speed[peer]:5.2f} vs {peer} {speed[peer]:12,.0f}"
        for pop in POPS
        if (ours := f"{TIMEGEN}[{pop}]") in speed
        for peer in (f"{JAX_VMAP}[{pop}]", f"{JAX_PMAP}[{pop}]")
        if peer in speed
    ]


@pytest.fixture(scope="module", autouse=True)
def _peer_table(end_of_run_section):
    end_of_run_section("timegen-peer-table", "timegen kernel vs JAX (same run)", peer_table)


# ------------------------------------------------------------------- tests


def test_jax_step_matches_numpy_reference():
    """The JAX network computes timegen's numbers: one Oja update, one agent step."""
    rng = np.random.default_rng(0)
    w = rng.normal(size=(2, 5, 3)).astype(np.float32)
    alpha = rng.uniform(0, 0.1, (2, 5, 3)).astype(np.float32)
    pre = rng.normal(size=(2, 3)).astype(np.float32)
    post = np.tanh(rng.normal(size=(2, 5))).astype(np.float32)
    ours = jax.vmap(oja)(*(jnp.asarray(a) for a in (w, alpha, pre, post)))
    np.testing.assert_allclose(np.asarray(ours), rules.oja(w, pre, post, alpha), atol=1e-5)

    agent = make_agent("ann-oja", 4, 2, True)
    params = agent.init_population(rng, 8)
    obs = rng.normal(0, 0.5, (8, 4)).astype(np.float32)
    mats = agent.layout.unflatten(params)
    ws = tuple(jnp.asarray(mats[f"W{k}"]) for k in range(1, LAYERS + 1))
    alphas = tuple(jnp.asarray(mats[f"W{k}.alpha"]) for k in range(1, LAYERS + 1))
    agent.set_params(params)
    actions = agent.act(obs)
    new, out = jax.vmap(network_step)(ws, alphas, jnp.asarray(obs))
    assert (np.argmax(np.asarray(out), axis=1) == actions).all()
    for k in range(LAYERS):
        np.testing.assert_allclose(np.asarray(new[k]), agent.net.mats[f"W{k + 1}"], atol=1e-5)


def _time_jax(benchmark, fn: Callable, args: tuple, pop: int) -> None:
    """Compile and check once, then time ``fn(*args)`` to ``block_until_ready``."""
    _, ret = jax.block_until_ready(fn(*args))
    assert (np.asarray(ret) == HORIZON).all()  # balanced the whole lifetime (gymnax resets)

    def run():
        return jax.block_until_ready(fn(*args))

    benchmark.extra_info["items"] = pop * HORIZON
    benchmark.pedantic(run, rounds=3, iterations=1)


@pytest.mark.benchmark(group="peer-jax-cartpole")
@pytest.mark.parametrize("pop", POPS)
def test_jax_gymnax_oja(benchmark, pop):
    _time_jax(benchmark, vmapped(HORIZON), population(pop), pop)


@pytest.mark.benchmark(group="peer-jax-cartpole")
@pytest.mark.parametrize("pop", [256])
def test_jax_gymnax_oja_pmap(benchmark, pop):
    if jax.local_device_count() < HOST_DEVICES:
        pytest.skip(f"needs {HOST_DEVICES} host devices (jax was imported before XLA_FLAGS)")
    _time_jax(benchmark, pmapped(HORIZON), split(population(pop), HOST_DEVICES), pop)


@pytest.mark.benchmark(group="peer-jax-cartpole")
@pytest.mark.parametrize("pop", POPS)
def test_timegen_kernel_oja(benchmark, pop):
    agent = make_agent("ann-oja", 4, 2, True, "ff")
    params = np.tile(balancing_params(agent), (pop, 1))
    cartpole_lifetimes(agent, params[:2], horizon=10)  # compile / load the cache

    def run():
        res = cartpole_lifetimes(agent, params, horizon=HORIZON, seeds=list(range(pop)))
        assert (res.lifespan == HORIZON).all()

    benchmark.extra_info.update(items=pop * HORIZON, baseline=BASELINE[pop], target=1.0)
    benchmark.pedantic(run, rounds=3, iterations=1)
