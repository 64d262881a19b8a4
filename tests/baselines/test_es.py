"""OpenAI-ES (timegen.baselines.es), its executors and its training loop.

Test problem for the machinery: :class:`~timegen.baselines.fitness.Sphere`,
``f(x) = -Σ_j (x_j - 1)²``; agent-level checks use ``ann-abcd`` on timegen/CartPole-v1.
Expected values are computed by hand in the tests, from the formulas quoted in es.py.
"""

from __future__ import annotations

import itertools
import json
import math
import os
import signal
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces

import timegen
import timegen.baselines.es as es
from timegen.baselines import make_agent
from timegen.baselines.es import (
    NOISE_TABLE_SEED,
    ESHyperParams,
    OpenES,
    Population,
    centered_ranks,
    epsilon,
    evaluation_seed,
    from_arrays,
    noise_table,
    to_arrays,
)
from timegen.baselines.executors import (
    Candidates,
    ProcessExecutor,
    SerialExecutor,
    evaluate_slice,
    make_executor,
    split,
)
from timegen.baselines.fitness import AgentFitness, Sphere, episode_seeds, observation_scale
from timegen.baselines.training import (
    HISTORY,
    LOG_COLUMNS,
    RunDirectoryError,
    load_npz,
    npz_bytes,
    run_es,
)

REPO = Path(__file__).resolve().parents[2]

# --------------------------------------------------------------------------------------
# the update, by hand


def _tiny(**kw):
    hyper = ESHyperParams(population=4, sigma=0.2, lr=0.1, **kw)
    strategy = OpenES(3, hyper)
    params, state = strategy.init(np.array([0.5, -1.0, 2.0]), seed=7)
    return strategy, params, state


def test_defaults_are_the_papers_update():
    h = ESHyperParams(population=4)
    assert (h.antithetic, h.shaping, h.optimizer, h.weight_decay) == (False, "none", "sgd", 0.0)
    assert (h.lr_decay, h.sigma_decay) == (1.0, 1.0)


def test_candidates_are_mean_plus_sigma_times_seeded_noise():
    strategy, params, state = _tiny()
    pop = strategy.ask(params, state)
    cands = pop.params()
    table = np.random.default_rng(NOISE_TABLE_SEED).standard_normal(2**23, dtype=np.float32)
    offsets = set()
    for i in range(4):
        # offset: 64 bits from SeedSequence(seed, spawn_key=(0, generation, i)), mod (size - M + 1)
        lo, hi = np.random.SeedSequence(7, spawn_key=(0, 0, i)).generate_state(2, np.uint32)
        offset = ((int(hi) << 32) + int(lo)) % (2**23 - 3 + 1)
        offsets.add(offset)
        for j in range(3):
            assert cands[i, j] == params.mean[j] + 0.2 * float(table[offset + j])
    assert len(offsets) == 4


def test_noise_table_is_standard_normal():
    table = noise_table()
    assert table.shape == (2**23,) and table.dtype == np.float32
    assert abs(float(table.mean())) < 3 / np.sqrt(2**23)  # 3 standard errors
    assert abs(float(table.astype(np.float64).std()) - 1) < 1e-3
    with pytest.raises(ValueError):
        table[0] = 0.0  # read-only


def test_huge_parameter_vectors_draw_fresh_noise():
    m = 2**21 + 1
    rng = np.random.default_rng(np.random.SeedSequence(3, spawn_key=(0, 1, 2)))
    np.testing.assert_array_equal(epsilon(3, 1, 2, m), rng.standard_normal(m))


def test_paper_update_equals_hand_computation():
    strategy, params, state = _tiny()
    pop = strategy.ask(params, state)
    cands = pop.params()
    r = [1.0, -2.0, 0.5, 3.0]
    new, new_state = strategy.tell(params, state, pop, np.array(r))
    # θ_{t+1} = θ_t + α/(Nσ²) Σ_i v_i r_i
    for j in range(3):
        v = [cands[i, j] - params.mean[j] for i in range(4)]
        expected = params.mean[j] + 0.1 / (4 * 0.2**2) * sum(v[i] * r[i] for i in range(4))
        assert new.mean[j] == pytest.approx(expected, rel=1e-12, abs=1e-15)
    assert new_state.generation == 1
    assert new.best_fitness == 3.0
    np.testing.assert_array_equal(new.best, cands[3])
    # the input state is not modified
    assert state.generation == 0
    np.testing.assert_array_equal(params.mean, [0.5, -1.0, 2.0])


def test_antithetic_pairs_mirror_and_update_by_hand():
    strategy, params, state = _tiny(antithetic=True)
    pop = strategy.ask(params, state)
    cands = pop.params()
    for k in range(2):
        np.testing.assert_allclose(cands[2 * k] + cands[2 * k + 1], 2 * params.mean, atol=1e-15)
    eps0 = epsilon(7, 0, 0, 3)
    np.testing.assert_array_equal(cands[1], params.mean - 0.2 * eps0)
    r = [4.0, 1.0, -1.0, 2.0]
    new, _ = strategy.tell(params, state, pop, np.array(r))
    eps1 = epsilon(7, 0, 1, 3)
    for j in range(3):
        # 1/(Nσ) Σ_k (r_{2k} - r_{2k+1}) ε_k
        g = ((r[0] - r[1]) * eps0[j] + (r[2] - r[3]) * eps1[j]) / (4 * 0.2)
        assert new.mean[j] == pytest.approx(params.mean[j] + 0.1 * g, rel=1e-12)


def test_centered_ranks_by_hand():
    # sorted: 1 (rank 0), 2, 2 (ranks 1 and 2 -> 1.5 each), 3 (rank 3); then rank/3 - 0.5
    np.testing.assert_allclose(centered_ranks(np.array([3.0, 1.0, 2.0, 2.0])), [0.5, -0.5, 0, 0])
    np.testing.assert_allclose(centered_ranks(np.array([10.0, -5.0])), [0.5, -0.5])


def test_centered_rank_adam_weight_decay_and_decays_by_hand():
    strategy, params, state = _tiny(
        shaping="centered_rank",
        optimizer="adam",
        weight_decay=0.05,
        lr_decay=0.5,
        lr_min=0.06,
        sigma_decay=0.9,
        sigma_min=0.01,
    )
    pop = strategy.ask(params, state)
    cands = pop.params()
    fitness = [5.0, 7.0, -1.0, 5.0]
    shaped = [1.5 / 3 - 0.5, 3 / 3 - 0.5, 0 / 3 - 0.5, 1.5 / 3 - 0.5]
    new, new_state = strategy.tell(params, state, pop, np.array(fitness))
    b1, b2, eps = 0.9, 0.999, 1e-8
    for j in range(3):
        v = [cands[i, j] - params.mean[j] for i in range(4)]
        g = sum(v[i] * shaped[i] for i in range(4)) / (4 * 0.2**2) - 0.05 * params.mean[j]
        m, s = (1 - b1) * g, (1 - b2) * g * g
        step = 0.1 * math.sqrt(1 - b2) / (1 - b1)
        assert new.mean[j] == pytest.approx(params.mean[j] + step * m / (math.sqrt(s) + eps))
        assert new_state.m[j] == pytest.approx(m)
        assert new_state.v[j] == pytest.approx(s)
    assert new_state.lr == 0.06  # max(0.1 * 0.5, 0.06)
    assert new_state.sigma == pytest.approx(0.2 * 0.9)
    # the second generation samples with the decayed σ
    assert strategy.ask(new, new_state).sigma == new_state.sigma


def test_best_keeps_the_earliest_of_ties_across_generations():
    strategy, params, state = _tiny()
    pop = strategy.ask(params, state)
    params1, state1 = strategy.tell(params, state, pop, np.array([2.0, 2.0, 1.0, 0.0]))
    np.testing.assert_array_equal(params1.best, pop.params(0, 1)[0])
    pop2 = strategy.ask(params1, state1)
    params2, _ = strategy.tell(params1, state1, pop2, np.array([2.0, 1.0, 1.0, 1.0]))
    np.testing.assert_array_equal(params2.best, pop.params(0, 1)[0])


@pytest.mark.parametrize(
    ("kw", "message"),
    [
        ({"population": 1}, "at least 2"),
        ({"population": 5, "antithetic": True}, "even"),
        ({"population": 4, "sigma": 0.0}, "sigma"),
        ({"population": 4, "shaping": "rank"}, "shaping"),
        ({"population": 4, "optimizer": "sgdm"}, "optimizer"),
        ({"population": 4, "lr_decay": 1.5}, "lr_decay"),
    ],
)
def test_bad_hyper_parameters_are_refused(kw, message):
    with pytest.raises(ValueError, match=message):
        ESHyperParams(**kw)


def test_tell_refuses_wrong_generation_and_nonfinite_fitness():
    strategy, params, state = _tiny()
    pop = strategy.ask(params, state)
    with pytest.raises(ValueError, match="finite"):
        strategy.tell(params, state, pop, np.array([1.0, np.nan, 0.0, 0.0]))
    p1, s1 = strategy.tell(params, state, pop, np.zeros(4))
    with pytest.raises(ValueError, match="generation"):
        strategy.tell(p1, s1, pop, np.zeros(4))


def test_state_round_trips_exactly():
    strategy, params, state = _tiny(optimizer="adam")
    pop = strategy.ask(params, state)
    params, state = strategy.tell(params, state, pop, np.array([1.0, 2.0, 3.0, 4.0]))
    p2, s2 = from_arrays(to_arrays(params, state))
    for a, b in ((p2.mean, params.mean), (p2.best, params.best), (s2.m, state.m), (s2.v, state.v)):
        np.testing.assert_array_equal(a, b)
    assert (s2.seed, s2.generation, s2.sigma, s2.lr) == (7, 1, state.sigma, state.lr)


def test_population_slices_match_the_whole():
    pop = Population(np.arange(5.0), 0.3, seed=3, generation=2, size=8, antithetic=True)
    whole = pop.params()
    for a, b in [(0, 3), (3, 8), (5, 6)]:
        np.testing.assert_array_equal(pop.params(a, b), whole[a:b])
    assert pop.eval_seed == evaluation_seed(3, 2) != evaluation_seed(3, 3)


def test_noise_is_the_candidates_minus_the_mean():
    pop = Population(np.arange(5.0), 0.3, seed=3, generation=2, size=6, antithetic=True)
    v = pop.noise(1, 5)
    eps1 = epsilon(3, 2, 1, 5)
    np.testing.assert_array_equal(v[1], 0.3 * eps1)  # candidate 2 = θ + σ ε_1
    np.testing.assert_array_equal(v[2], -0.3 * eps1)  # candidate 3 = θ - σ ε_1
    np.testing.assert_array_equal(pop.params(1, 5, noise=v), pop.params(1, 5))
    out = np.empty((4, 5))
    assert pop.params(1, 5, out=out) is out
    np.testing.assert_array_equal(out, pop.params()[1:5])


def test_worker_candidates_computed_ahead_are_used_and_equal(monkeypatch):
    pop = Population(np.arange(7.0), 0.2, seed=5, generation=3, size=8, antithetic=True)
    slices = [(0, 4), (4, 8)]
    upcoming = replace(pop, mean=np.arange(7.0) - 1.0, generation=4)
    expected = [upcoming.params(a, b) for a, b in slices]
    candidates = Candidates()
    candidates.compute_ahead(pop, slices)

    def no_noise(*args):
        raise AssertionError("the noise was computed again")

    monkeypatch.setattr(es, "epsilon", no_noise)
    for (a, b), want in zip(slices, expected, strict=True):
        np.testing.assert_array_equal(candidates.params(upcoming, a, b), want)
    monkeypatch.undo()
    # a generation that was not computed ahead (here σ decayed) is rebuilt from the seeds
    candidates.compute_ahead(upcoming, slices)
    decayed = replace(upcoming, generation=5, sigma=0.1)
    np.testing.assert_array_equal(candidates.params(decayed, 0, 4), decayed.params(0, 4))


def test_split_keeps_pairs_and_covers_everything():
    pop = Population(np.zeros(2), 0.1, seed=0, generation=0, size=10, antithetic=True)
    for chunks in (1, 2, 3, 4, 5, 9):
        parts = split(pop, chunks)
        assert parts[0][0] == 0 and parts[-1][1] == 10
        assert all(b == c for (_, b), (c, _) in itertools.pairwise(parts))
        assert all(a % 2 == 0 for a, _ in parts)
        assert len(parts) == min(chunks, 5)


def test_es_solves_the_sphere():
    hyper = ESHyperParams(
        population=20,
        sigma=0.1,
        lr=0.05,
        antithetic=True,
        shaping="centered_rank",
        optimizer="adam",
    )
    result = run_es(Sphere(10), hyper, np.zeros(10), seed=0, generations=150)
    # from f(0) = -10 to within 1% of the optimum 0
    assert Sphere(10)(result.params.mean[None], 0)[0] > -0.1


# --------------------------------------------------------------------------------------
# executors: same numbers wherever the fitness is computed

HYPER = ESHyperParams(
    population=12,
    sigma=0.1,
    lr=0.05,
    antithetic=True,
    shaping="centered_rank",
    optimizer="adam",
    weight_decay=0.01,
)


def _assert_same_run(a, b):
    for x, y in (
        (a.params.mean, b.params.mean),
        (a.params.best, b.params.best),
        (a.state.m, b.state.m),
        (a.state.v, b.state.v),
    ):
        np.testing.assert_array_equal(x, y)
    assert a.params.best_fitness == b.params.best_fitness
    for key in ("mean", "max", "min", "sigma", "diverged", "tied"):
        np.testing.assert_array_equal(a.history[key], b.history[key], err_msg=key)


class _DivergingSphere:
    """:class:`Sphere` that reports, per candidate, ``episodes`` diverged episodes where
    ``x_0 > 0`` (module level: workers import it): rows ``[fitness, diverged]``."""

    def __init__(self, num_params: int, episodes: int = 2):
        self.sphere, self.episodes, self.num_params = Sphere(num_params), episodes, num_params

    def __call__(self, params, seed):
        diverged = self.episodes * (np.asarray(params)[:, 0] > 0)
        return np.stack([self.sphere(params, seed), diverged], axis=1)


def _diverged_by_hand(fitness, hyper, mean0, seed, generations):
    """The ``diverged`` column of a run, counted here from the candidates (ask/tell by hand)."""
    strategy = OpenES(fitness.num_params, hyper)
    params, state = strategy.init(mean0, seed)
    counts = []
    for _ in range(generations):
        population = strategy.ask(params, state)
        candidates = population.params()
        counts.append(fitness.episodes * int(np.sum(candidates[:, 0] > 0)))
        params, state = strategy.tell(params, state, population, fitness.sphere(candidates, 0))
    return counts


def _assert_pool_equals_serial(fitness, workers: int, chunks: int) -> None:
    serial = run_es(fitness, HYPER, np.zeros(6), seed=1, generations=4)
    with ProcessExecutor(fitness, workers=workers, chunks_per_worker=chunks) as ex:
        assert ex.workers == workers
        other = run_es(fitness, HYPER, np.zeros(6), seed=1, generations=4, executor=ex)
    _assert_same_run(serial, other)


def test_process_pool_is_bit_identical_to_serial():
    _assert_pool_equals_serial(_DivergingSphere(6), workers=2, chunks=3)  # uneven slices


@pytest.mark.slow
@pytest.mark.parametrize("fitness", [Sphere(6), _DivergingSphere(6)], ids=["1d", "2d"])
@pytest.mark.parametrize(("workers", "chunks"), [(1, 1), (2, 1), (2, 3)])
def test_process_pool_is_bit_identical_to_serial_for_any_worker_count(fitness, workers, chunks):
    _assert_pool_equals_serial(fitness, workers, chunks)


class _Raising:
    """A fitness function whose evaluation raises (module level: workers import it)."""

    num_params = 2

    def __call__(self, params, seed):
        raise FloatingPointError("candidate blew up")


class _Dying:
    """A fitness function whose worker process dies mid-evaluation."""

    num_params = 2

    def __call__(self, params, seed):
        os._exit(3)


def test_process_workers_report_errors_and_deaths():
    population = OpenES(2, HYPER).ask(*OpenES(2, HYPER).init(np.zeros(2), 0))
    raising = ProcessExecutor(_Raising(), workers=2)
    with raising, pytest.raises(FloatingPointError, match="candidate blew up"):
        raising.evaluate(population)
    dying = ProcessExecutor(_Dying(), workers=1)
    with dying, pytest.raises(RuntimeError, match=r"process worker 0 died \(exit code 3\)"):
        dying.evaluate(population)


def test_unknown_executor_and_stray_address_are_refused():
    with pytest.raises(ValueError, match="unknown executor"):
        make_executor("dask", Sphere(2))
    with pytest.raises(ValueError, match="address"):
        make_executor("process", Sphere(2), address="auto")


@pytest.fixture(scope="module")
def ray_local():
    ray = pytest.importorskip("ray", reason='Ray is not installed (pip install "timegen[ray]")')
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield ray
    ray.shutdown()


@pytest.mark.slow  # Ray starts in ~5 s: the process pool's tests cover the shared protocol
@pytest.mark.parametrize("fitness", [Sphere(6), _DivergingSphere(6)], ids=["1d", "2d"])
@pytest.mark.parametrize("direct", [True, False])
def test_ray_is_bit_identical_to_serial_for_any_worker_count(ray_local, direct, fitness):
    serial = run_es(fitness, HYPER, np.zeros(6), seed=1, generations=4)
    for workers in (1, 2):
        with make_executor("ray", fitness, workers=workers, direct=direct) as ex:
            assert (ex.workers, ex.direct) == (workers, direct)
            other = run_es(fitness, HYPER, np.zeros(6), seed=1, generations=4, executor=ex)
        _assert_same_run(serial, other)
    assert ray_local.is_initialized()  # the executor did not shut down a Ray it did not start


@pytest.mark.slow
@pytest.mark.parametrize("direct", [True, False])
def test_ray_workers_report_errors_and_deaths(ray_local, direct):
    population = OpenES(2, HYPER).ask(*OpenES(2, HYPER).init(np.zeros(2), 0))
    raising = make_executor("ray", _Raising(), workers=2, direct=direct)
    with raising, pytest.raises(FloatingPointError, match="candidate blew up"):
        raising.evaluate(population)
    dying = make_executor("ray", _Dying(), workers=1, direct=direct)
    with dying, pytest.raises(Exception, match="died"):
        dying.evaluate(population)


# --------------------------------------------------------------------------------------
# the run directory: checkpoint, log, resume


def test_run_directory_files_and_log(tmp_path):
    result = run_es(Sphere(3), HYPER, np.zeros(3), seed=2, generations=3, out=tmp_path)
    lines = (tmp_path / "log.csv").read_text().splitlines()
    assert tuple(lines[0].split(",")) == LOG_COLUMNS
    assert [int(line.split(",")[0]) for line in lines[1:]] == [0, 1, 2]
    for g, line in enumerate(lines[1:]):
        _, mean, mx, mn, sigma, seconds, diverged, tied = line.split(",")
        assert tuple(float(x) for x in (mean, mx, mn, sigma)) == tuple(
            result.history[k][g] for k in ("mean", "max", "min", "sigma")
        )
        assert float(mn) < float(mean) < float(mx) and float(seconds) >= 0
        assert (diverged, tied) == ("0", "0")  # Sphere reports no divergence; no ties
    state = load_npz(tmp_path / "es_state.npz")
    assert int(state["generation"]) == 3
    np.testing.assert_array_equal(state["mean"], result.params.mean)
    assert json.loads((tmp_path / "run.json").read_text())["seed"] == 2
    assert not list(tmp_path.glob(".*.tmp"))


def test_run_directory_refuses_other_runs_and_unasked_resume(tmp_path):
    run_es(Sphere(3), HYPER, np.zeros(3), seed=2, generations=2, out=tmp_path)
    with pytest.raises(RunDirectoryError, match="--resume"):
        run_es(Sphere(3), HYPER, np.zeros(3), seed=2, generations=2, out=tmp_path)
    with pytest.raises(RunDirectoryError, match=r"different run.*seed"):
        run_es(Sphere(3), HYPER, np.zeros(3), seed=3, generations=2, out=tmp_path, resume=True)


def _log_without_seconds(out: Path) -> list[list[str]]:
    rows = [line.split(",") for line in (out / "log.csv").read_text().splitlines()]
    i = rows[0].index("seconds")
    return [row[:i] + row[i + 1 :] for row in rows]


def test_resume_extends_a_finished_run_exactly(tmp_path):
    fitness = _DivergingSphere(4)
    full = run_es(fitness, HYPER, np.zeros(4), seed=5, generations=6, out=tmp_path / "full")
    run_es(fitness, HYPER, np.zeros(4), seed=5, generations=2, out=tmp_path / "resumed")
    resumed = run_es(
        fitness, HYPER, np.zeros(4), seed=5, generations=6, out=tmp_path / "resumed", resume=True
    )
    _assert_same_run(full, resumed)
    assert _log_without_seconds(tmp_path / "full") == _log_without_seconds(tmp_path / "resumed")
    assert full.history["diverged"].sum() > 0  # the diverged column survived the resume


def test_the_log_counts_diverged_lifetimes(tmp_path):
    fitness = _DivergingSphere(3, episodes=2)
    result = run_es(fitness, HYPER, np.zeros(3), seed=4, generations=8, out=tmp_path)
    expected = _diverged_by_hand(fitness, HYPER, np.zeros(3), seed=4, generations=8)
    assert expected[0] == HYPER.population  # θ₀ = 0: one of each mirrored pair has x_0 > 0
    assert any(0 < e < 2 * HYPER.population for e in expected)  # not all or nothing
    np.testing.assert_array_equal(result.history["diverged"], expected)
    lines = (tmp_path / "log.csv").read_text().splitlines()
    column = lines[0].split(",").index("diverged")
    assert [int(line.split(",")[column]) for line in lines[1:]] == expected


class _Plateau:
    """``f(x) = min(x_0, 0)``: flat (every candidate ties at 0) wherever ``x_0 > 0``."""

    num_params = 2

    def __call__(self, params, seed):
        return np.minimum(np.asarray(params)[:, 0], 0.0)


def test_a_generation_whose_candidates_all_tie_is_logged_and_reported(tmp_path, caplog):
    with caplog.at_level("WARNING", logger="timegen.baselines.training"):
        result = run_es(_Plateau(), HYPER, np.array([5.0, 0.0]), seed=0, generations=3,
                        out=tmp_path)  # fmt: skip
    np.testing.assert_array_equal(result.history["tied"], [1, 1, 1])
    np.testing.assert_array_equal(result.history["max"], [0, 0, 0])
    lines = (tmp_path / "log.csv").read_text().splitlines()
    column = lines[0].split(",").index("tied")
    assert [line.split(",")[column] for line in lines[1:]] == ["1", "1", "1"]
    (record,) = caplog.records  # one report per run, not one per generation
    assert "3 of 3 generations" in record.getMessage()
    assert "first: generation 0" in record.getMessage()
    caplog.clear()
    with caplog.at_level("WARNING", logger="timegen.baselines.training"):
        slope = run_es(_Plateau(), HYPER, np.array([-5.0, 0.0]), seed=0, generations=3)
    np.testing.assert_array_equal(slope.history["tied"], [0, 0, 0])
    assert not caplog.records


class _Ceiling(_Plateau):
    """The plateau at 0 is the best fitness possible: ties there are success, not a warning."""

    max_fitness = 0.0


def test_ties_at_the_best_fitness_possible_are_logged_but_not_reported(caplog):
    with caplog.at_level("WARNING", logger="timegen.baselines.training"):
        result = run_es(_Ceiling(), HYPER, np.array([5.0, 0.0]), seed=0, generations=3)
    np.testing.assert_array_equal(result.history["tied"], [1, 1, 1])
    assert not caplog.records


def test_resuming_a_state_without_the_new_history_is_refused(tmp_path):
    run_es(Sphere(3), HYPER, np.zeros(3), seed=2, generations=2, out=tmp_path)
    state = load_npz(tmp_path / "es_state.npz")
    old = {k: v for k, v in state.items() if k not in ("history_diverged", "history_tied")}
    (tmp_path / "es_state.npz").write_bytes(npz_bytes(old))
    with pytest.raises(RunDirectoryError, match=r"older timegen.*history_diverged"):
        run_es(Sphere(3), HYPER, np.zeros(3), seed=2, generations=4, out=tmp_path, resume=True)


def test_fitness_rows_pass_through_executors_and_bad_shapes_are_refused():
    population = OpenES(3, HYPER).ask(*OpenES(3, HYPER).init(np.zeros(3), 0))

    def rows(k):
        return lambda params, seed: np.tile(params[:, :1], (1, k))

    np.testing.assert_array_equal(
        evaluate_slice(rows(3), population, 2, 6), np.tile(population.params(2, 6)[:, :1], 3)
    )
    for bad in (lambda p, s: np.zeros(p.shape[0] + 1), lambda p, s: np.zeros((p.shape[0], 0)),
                lambda p, s: np.zeros((p.shape[0], 2, 2)), lambda p, s: np.zeros(())):  # fmt: skip
        with pytest.raises(ValueError, match=r"fitness returned shape"):
            evaluate_slice(bad, population, 0, 4)


_KILLABLE = """
import sys
import numpy as np
from timegen.baselines.es import ESHyperParams
from timegen.baselines.fitness import Sphere
from timegen.baselines.training import run_es
hyper = ESHyperParams(population=12, sigma=0.1, lr=0.05, antithetic=True,
                      shaping="centered_rank", optimizer="adam", weight_decay=0.01)
out, delay, generations = sys.argv[1], float(sys.argv[2]), int(sys.argv[3])
run_es(Sphere(4, delay=delay), hyper, np.zeros(4), seed=5, generations=generations, out=out,
       resume=True)
"""


def _generation_on_disk(out: Path) -> int:
    try:
        return int(load_npz(out / "es_state.npz")["generation"])
    except (OSError, KeyError, ValueError):
        return -1


def test_sigkill_and_resume_equals_an_uninterrupted_run(tmp_path):
    generations = 12
    proc = subprocess.Popen(
        [sys.executable, "-c", _KILLABLE, str(tmp_path), "0.01", str(generations)], cwd=REPO
    )
    deadline = time.monotonic() + 60
    while _generation_on_disk(tmp_path) < 4 and time.monotonic() < deadline:
        time.sleep(0.005)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    killed_at = _generation_on_disk(tmp_path)
    assert proc.returncode == -signal.SIGKILL and 4 <= killed_at < generations
    subprocess.run(
        [sys.executable, "-c", _KILLABLE, str(tmp_path), "0", str(generations)],
        cwd=REPO,
        check=True,
    )
    resumed = load_npz(tmp_path / "es_state.npz")
    full = run_es(Sphere(4), HYPER, np.zeros(4), seed=5, generations=generations)
    np.testing.assert_array_equal(resumed["mean"], full.params.mean)
    np.testing.assert_array_equal(resumed["best"], full.params.best)
    np.testing.assert_array_equal(resumed["adam_v"], full.state.v)
    for key in HISTORY:
        if key != "seconds":
            np.testing.assert_array_equal(resumed[f"history_{key}"], full.history[key])
    assert len((tmp_path / "log.csv").read_text().splitlines()) == generations + 1


def test_serial_executor_reports_one_worker():
    assert SerialExecutor(Sphere(2), workers=8).workers == 1


# --------------------------------------------------------------------------------------
# agent fitness: steps survived / summed info[fitness_key], computed here by hand


def _by_hand(kind, env_id, horizon, params, seed, hidden=(8, 8)):
    """One lifetime of one candidate, stepped here with Gymnasium and the single-form agent."""
    task = timegen.get_task(env_id)
    env = gym.make(env_id, horizon=horizon)
    discrete = isinstance(env.action_space, spaces.Discrete)
    spiking = {"obs_scale": observation_scale(task, env.observation_space)}
    agent = make_agent(kind, int(np.prod(env.observation_space.shape)),
                       int(env.action_space.n) if discrete else env.action_space.shape[0],
                       discrete, hidden=hidden,
                       **(spiking if kind.startswith("snn-") else {}))  # fmt: skip
    agent.set_params(params)
    agent.reset(seed)
    obs, _ = env.reset(seed=seed)
    total = 0.0
    while True:
        action = agent.act(obs)
        if agent.diverged:
            return total
        if not discrete:  # agent actions are in [-1, 1]; Ant's box is [-1, 1] too
            action = np.asarray(action, env.action_space.dtype)
        obs, _, terminated, truncated, info = env.step(action)
        total += 1.0 if task.kind == "lifespan" else info[task.fitness_key]
        if terminated or truncated:
            return total


@pytest.mark.parametrize("kind", ["ann-abcd", "snn-stdp"])
def test_cartpole_fitness_is_steps_survived_on_both_paths(kind):
    kernel = AgentFitness(kind, "timegen/CartPole-v1", 60, agent_options={"hidden": (8, 8)})
    generic = AgentFitness(kind, "timegen/CartPole-v1", 60, agent_options={"hidden": (8, 8)},
                           use_kernel=False)  # fmt: skip
    assert kernel.uses_kernel and not generic.uses_kernel
    rng = np.random.default_rng(3)
    params = np.stack([kernel.init_params(rng) for _ in range(6)])
    a, b = kernel(params, 11), generic(params, 11)
    (s,) = episode_seeds(11, 1)
    expected = [_by_hand(kind, "timegen/CartPole-v1", 60, p, s) for p in params]
    np.testing.assert_array_equal(a[:, 0], expected)
    np.testing.assert_array_equal(b, a)
    np.testing.assert_array_equal(a[:, 1], 0)  # no divergence
    assert len(set(expected)) > 1  # candidates differ
    np.testing.assert_array_equal(kernel(params[2:4], 11), a[2:4])  # batch-independent


@pytest.mark.parametrize("kind", ["ann-abcd", "snn-stdp"])
def test_fitness_counts_the_episodes_that_diverged_on_both_paths(kind):
    options = {"agent_options": {"hidden": (8, 8)}, "episodes": 3}
    kernel = AgentFitness(kind, "timegen/CartPole-v1", 60, **options)
    generic = AgentFitness(kind, "timegen/CartPole-v1", 60, use_kernel=False, **options)
    rng = np.random.default_rng(5)
    params = np.stack([kernel.init_params(rng) for _ in range(4)])
    params[1] = np.nan  # a non-finite network: diverges on its first step, in every episode
    a, b = kernel(params, 2), generic(params, 2)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(a[:, 1], [0, 3, 0, 0])
    assert a[1, 0] == 0  # the lifetime ended at step 0
    finite = kernel(params[[0, 2, 3]], 2)
    np.testing.assert_array_equal(a[[0, 2, 3]], finite)  # batch-independent


def test_a_diverging_agent_run_logs_its_diverged_lifetimes(tmp_path):
    fitness = AgentFitness("ann-abcd", "timegen/CartPole-v1", 20, episodes=2,
                           agent_options={"hidden": (4, 4)})  # fmt: skip
    hyper = ESHyperParams(population=4, antithetic=True)
    theta0 = np.full(fitness.num_params, np.nan)  # every candidate diverges
    result = run_es(fitness, hyper, theta0, seed=0, generations=2, out=tmp_path)
    np.testing.assert_array_equal(result.history["diverged"], [8, 8])  # 4 candidates × 2
    np.testing.assert_array_equal(result.history["tied"], [1, 1])
    lines = (tmp_path / "log.csv").read_text().splitlines()
    header = lines[0].split(",")
    for line in lines[1:]:
        row = dict(zip(header, line.split(","), strict=True))
        assert (row["diverged"], row["tied"]) == ("8", "1")


def test_several_episodes_average_their_lifetimes():
    f = AgentFitness("ann-abcd", "timegen/CartPole-v1", 60, episodes=3,
                     agent_options={"hidden": (8, 8)})  # fmt: skip
    params = np.stack([f.init_params(np.random.default_rng(i)) for i in range(3)])
    per_episode = [
        [_by_hand("ann-abcd", "timegen/CartPole-v1", 60, p, s) for s in episode_seeds(5, 3)]
        for p in params
    ]
    np.testing.assert_array_equal(f(params, 5)[:, 0], [sum(e) / 3 for e in per_episode])


def test_ant_fitness_is_the_forward_reward_not_the_survival_bonus():
    f = AgentFitness("ann-hebbian", "timegen/Ant-v5", 8, agent_options={"hidden": (4, 4)})
    assert f.task.fitness_key == "reward_forward"
    params = np.stack([f.init_params(np.random.default_rng(i)) for i in range(2)])
    (s,) = episode_seeds(2, 1)
    expected = [_by_hand("ann-hebbian", "timegen/Ant-v5", 8, p, s, hidden=(4, 4)) for p in params]
    np.testing.assert_allclose(f(params, 2)[:, 0], expected, rtol=1e-12)


def test_a_failing_checkpoint_write_stops_the_run(tmp_path):
    def broken(out, params, state):
        raise OSError("disk full")

    with pytest.raises(OSError, match="disk full"):
        run_es(Sphere(2), HYPER, np.zeros(2), seed=0, generations=50, out=tmp_path,
               on_checkpoint=broken)  # fmt: skip


def test_the_last_generation_is_on_disk_when_run_es_returns(tmp_path):
    seen = []
    result = run_es(Sphere(2), HYPER, np.zeros(2), seed=0, generations=30, out=tmp_path,
                    on_checkpoint=lambda out, p, s: seen.append(s.generation))  # fmt: skip
    assert seen[-1] == 30 and seen == sorted(seen)  # newest snapshot wins, in order
    np.testing.assert_array_equal(load_npz(tmp_path / "es_state.npz")["mean"], result.params.mean)


def test_checkpoint_interval_skips_snapshots_but_not_the_last(tmp_path):
    seen = []
    run_es(Sphere(2), HYPER, np.zeros(2), seed=0, generations=40, out=tmp_path,
           on_checkpoint=lambda out, p, s: seen.append(s.generation),
           checkpoint_interval=60.0)  # fmt: skip
    # 41 snapshots submitted: at most one early write, then (at close) the newest
    assert len(seen) <= 2 and seen[-1] == 40
    lines = (tmp_path / "log.csv").read_text().splitlines()
    assert [int(line.split(",")[0]) for line in lines[1:]] == list(range(40))
