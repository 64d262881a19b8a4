"""ES trainer throughput: generations/s on CartPole H=400, P=64, 1 vs 2 workers, pool and Ray.

Run: ``pytest benchmarks/test_es.py --benchmark-enable -s`` (figures in BENCHMARKS.md, "ES
trainer"). The agent is ``ann-abcd`` ff (32, 32), whose lifetimes run in the compiled CartPole
kernel. To time real work, θ is first trained at H=400 (serial, seed 0, 60 generations) until
the population mostly survives; each round then resumes a copy of that run directory and runs
``GENERATIONS`` more generations of the real training loop (ask, evaluate, tell, and the
per-generation checkpoint: es_state.npz, log.csv, agent_mean.npz, agent_best.npz). Worker
start-up is excluded (done once per executor).

``test_two_worker_speedup`` measures the same speed-up with 1- and 2-worker rounds alternated
(robust to the load of other jobs drifting during the run).

``test_machine_two_process_scaling`` measures the machine's own ceiling for that speed-up:
two independent processes each evaluating a whole generation at once, over one alone.

``test_executor_overhead_measured_in_the_workers`` reports the same overhead against the
evaluation time the workers measure themselves in the same call.

``test_executor_overhead`` reports, per generation, the executor's ``evaluate`` wall time
minus the ideal time (the same fitness call made in-process on one thread, divided by the
number of workers), relative to that ideal time (each the fastest of 15 calls, the two
kinds of call interleaved, one generation after another). Start-up excluded, it is what the
executor costs per generation: transfer, scheduling, and with 2 workers also load imbalance,
less what the workers save by computing the noise ahead (the driver rebuilds it).
"""

from __future__ import annotations

import os
import shutil
import sys
import time
from dataclasses import replace
from pathlib import Path

import numba
import numpy as np
import pytest

from timegen.baselines.agent_training import save_agent_checkpoints
from timegen.baselines.es import ESHyperParams, OpenES, Population
from timegen.baselines.executors import make_executor
from timegen.baselines.fitness import AgentFitness
from timegen.baselines.training import run_es

HORIZON, POPULATION, GENERATIONS, TRAINED = 400, 64, 60, 60
HYPER = ESHyperParams(population=POPULATION, sigma=0.05, lr=0.01, antithetic=True,
                      shaping="centered_rank", optimizer="adam")  # fmt: skip


def _cpu_idle(seconds: float = 2.0) -> float:
    """Fraction of all CPUs' time that was idle over the next ``seconds`` (Linux)."""

    def snap() -> tuple[int, int]:
        with open("/proc/stat") as f:
            values = [int(x) for x in f.readline().split()[1:]]
        return values[3] + values[4], sum(values)

    idle0, total0 = snap()
    time.sleep(seconds)
    idle1, total1 = snap()
    return (idle1 - idle0) / max(1, total1 - total0)


@pytest.fixture(autouse=True)
def quiet_cpus():
    """Wait (up to 20 s) until the CPUs are >= 90% idle: other jobs skew the ratios."""
    deadline = time.monotonic() + 20
    try:
        while _cpu_idle() < 0.90 and time.monotonic() < deadline:
            pass
    except OSError:  # no /proc/stat
        pass


@pytest.fixture(scope="module")
def problem(tmp_path_factory):
    fitness = AgentFitness("ann-abcd", "timegen/CartPole-v1", HORIZON)
    theta0 = fitness.init_params(np.random.default_rng(0))
    run_dir = tmp_path_factory.mktemp("trained")
    result = run_es(fitness, HYPER, theta0, 0, TRAINED, out=run_dir, on_checkpoint=_agent_file)
    mean_fitness = result.history["mean"][-1]
    print(f"\nbenchmark θ: generation-{TRAINED} mean fitness {mean_fitness} at H={HORIZON}")
    return fitness, result, run_dir


EXECUTOR_KINDS = ["process", "ray"]


@pytest.fixture
def kind(request) -> str:
    """The executor kind of a test parametrised over :data:`EXECUTOR_KINDS` (``indirect``);
    Ray's tests are skipped where Ray is not installed."""
    if request.param == "ray":
        pytest.importorskip("ray", reason='Ray is not installed (pip install "timegen[ray]")')
    return request.param


_SPEC = AgentFitness("ann-abcd", "timegen/CartPole-v1", HORIZON).agent.spec


def _agent_file(out: Path, params, state) -> None:
    save_agent_checkpoints(out, _SPEC, params, state, "timegen/CartPole-v1", HORIZON)


def _train_more(fitness, executor, run_dir: Path, generations: int):
    return run_es(fitness, HYPER, np.zeros(0), 0, generations, out=run_dir, executor=executor,
                  resume=True, on_checkpoint=_agent_file)  # fmt: skip


@pytest.mark.parametrize("workers", [1, 2])
@pytest.mark.parametrize("kind", EXECUTOR_KINDS, indirect=True)
@pytest.mark.benchmark(group="es-executors")
def test_generations_per_second(benchmark, problem, kind, workers):
    fitness, _, trained_dir = problem
    copies = iter(range(1000))

    def fresh_copy():
        target = trained_dir.parent / f"{trained_dir.name}-{kind}-{workers}-{next(copies)}"
        shutil.copytree(trained_dir, target)
        return (fitness, executor, target, TRAINED + GENERATIONS), {}

    with make_executor(kind, fitness, workers=workers) as executor:
        _train_more(*fresh_copy()[0][:3], TRAINED + 1)  # warm up the workers
        benchmark.extra_info["items"] = GENERATIONS
        if workers == 2:
            benchmark.extra_info.update(
                baseline=f"test_generations_per_second[{kind}-1]", target=1.7
            )
        benchmark.pedantic(_train_more, setup=fresh_copy, rounds=3, iterations=1)


@pytest.mark.parametrize("kind", EXECUTOR_KINDS, indirect=True)
def test_two_worker_speedup(problem, kind, rounds: int = 4):
    """Generations/s with 2 workers over 1, the two measured in alternation.

    ``test_generations_per_second`` times each configuration's rounds back to back, so a slow
    or fast spell of the shared machine lands on one side of the ratio; here round r of 1
    worker and round r of 2 workers are adjacent, each with a freshly started, warmed-up
    executor (start-up excluded), and the ratio of each pair is reported.
    """
    fitness, _, trained_dir = problem
    rates: dict[int, list[float]] = {1: [], 2: []}
    for r in range(rounds):
        for workers in (1, 2):
            with make_executor(kind, fitness, workers=workers) as executor:
                warm = trained_dir.parent / f"{trained_dir.name}-pair-{kind}-{workers}-{r}-warm"
                _train_more(fitness, executor, shutil.copytree(trained_dir, warm), TRAINED + 2)
                run_dir = trained_dir.parent / f"{trained_dir.name}-pair-{kind}-{workers}-{r}"
                shutil.copytree(trained_dir, run_dir)
                start = time.perf_counter()
                _train_more(fitness, executor, run_dir, TRAINED + GENERATIONS)
                rates[workers].append(GENERATIONS / (time.perf_counter() - start))
    pairs = [two / one for one, two in zip(rates[1], rates[2], strict=True)]
    one, two, ratio = np.median(rates[1]), np.median(rates[2]), np.median(pairs)
    print(
        f"\n{kind}: 1 worker {one:.1f} gen/s, 2 workers {two:.1f} gen/s (medians of {rounds} "
        f"alternated rounds); speed-up per pair {', '.join(f'x{q:.2f}' for q in pairs)}, "
        f"median x{ratio:.2f}"
    )
    print("  target >= x1.7:", "OK" if ratio >= 1.7 else "BELOW TARGET")


def test_machine_two_process_scaling(problem, rounds: int = 9, generations: int = 10):
    """The ceiling of any 2-worker speed-up on this machine, measured now.

    Two 1-worker process executors each evaluate the same whole generation ``generations``
    times at the same time, against one of them alone, the two kinds of round alternated
    (each round about 0.3 s; single 20 ms generations vary too much): the throughput ratio is
    what two busy cores give over one (the work is identical and nothing is shared, so
    an ideal machine gives x2.00). A 2-worker run of the ES loop cannot beat it.
    """
    fitness, trained, _ = problem
    populations = _successive(trained, generations)
    with (
        make_executor("process", fitness, workers=1) as first,
        make_executor("process", fitness, workers=1) as second,
    ):
        for executor in (first, second):
            executor.evaluate(populations[0])
        ratios = []
        for _ in range(rounds):
            start = time.perf_counter()
            for population in populations:
                first.evaluate(population)
            alone = time.perf_counter() - start
            start = time.perf_counter()
            for population in populations:
                waits = [first.submit(population), second.submit(population)]
                for wait in waits:
                    wait()
            together = time.perf_counter() - start
            ratios.append(2 * alone / together)
    print(
        f"\ntwo processes at once over one ({rounds} alternated rounds of {generations} "
        f"generations): "
        f"median x{np.median(ratios):.2f} (rounds x{min(ratios):.2f} to x{max(ratios):.2f})"
    )


CALLS = 15
"""Timed executor calls per overhead measurement (each after one warm-up call)."""


def _best_times(fns, repeat: int = CALLS) -> list[float]:
    """The fastest of ``repeat`` timed calls of each function, the calls interleaved (so that
    a slower or faster spell of the shared machine affects every function alike)."""
    for fn in fns:
        fn()
    times = [[] for _ in fns]
    for _ in range(repeat):
        for fn, spent in zip(fns, times, strict=True):
            start = time.perf_counter()
            fn()
            spent.append(time.perf_counter() - start)
    return [min(spent) for spent in times]


def _successive(trained, count: int) -> list[Population]:
    """``count`` populations of successive generations around the trained θ (as a training
    run sends them: a worker computes the next generation's noise ahead)."""
    first = OpenES(trained.params.mean.shape[0], HYPER).ask(trained.params, trained.state)
    return [replace(first, generation=first.generation + g) for g in range(count)]


class _TimedInWorker:
    """A fitness function that appends, in the process that runs it, the seconds each call
    took to ``<directory>/<pid>.txt`` (one unbuffered write to a file opened once): the
    evaluation time measured where it happens."""

    def __init__(self, inner: AgentFitness, directory: Path):
        self.inner, self.directory, self.num_params = inner, str(directory), inner.num_params
        self._fd: int | None = None

    def __getstate__(self) -> dict:
        return {**self.__dict__, "_fd": None}

    def warm_up(self) -> None:
        self.inner.warm_up()

    def __call__(self, params: np.ndarray, seed: int) -> np.ndarray:
        start = time.perf_counter()
        values = self.inner(params, seed)
        spent = time.perf_counter() - start
        if self._fd is None:
            path = Path(self.directory) / f"{os.getpid()}.txt"
            self._fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_APPEND)
        os.write(self._fd, f"{spent}\n".encode())
        return values


def _worker_seconds(directory: Path) -> float:
    """The slowest worker's time for the last call."""
    return max(float(p.read_text().split()[-1]) for p in directory.glob("*.txt"))


@pytest.mark.parametrize("workers", [1, 2])
@pytest.mark.parametrize("kind", EXECUTOR_KINDS, indirect=True)
def test_executor_overhead_measured_in_the_workers(problem, kind, workers, tmp_path):
    """Per generation of the ES loop (ask, evaluate, tell; no checkpoint), the executor's
    ``evaluate`` wall time over the evaluation time the workers measure themselves (the
    slowest worker), median of :data:`CALLS` generations.

    ``test_executor_overhead`` compares with the same work done in the driver process, which
    on this VM also counts the difference between two processes' speeds (the workers run on
    the other vCPU, and a vCPU's speed varies); here both times come from the same call.
    The workers time only the fitness call, so what remains is everything else the executor
    does: sending the population, adding θ to the noise (computed ahead while the
    driver ran the previous ``tell``), returning the fitnesses, waking the driver.
    """
    if kind == "ray":
        import ray  # optional and heavy: only the Ray rows of this benchmark need it

        ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])  # actors cannot import it
    fitness, trained, _ = problem
    strategy = OpenES(fitness.num_params, HYPER)
    params, state = trained.params, trained.state
    with make_executor(kind, _TimedInWorker(fitness, tmp_path), workers=workers) as executor:
        ratios = []
        for g in range(1 + CALLS):
            population = strategy.ask(params, state)
            start = time.perf_counter()
            values = executor.evaluate(population)
            wall = time.perf_counter() - start
            if g:  # the first call is a warm-up
                ratios.append(wall / _worker_seconds(tmp_path) - 1)
            params, state = strategy.tell(params, state, population, values[:, 0])
    overhead = float(np.median(ratios))
    print(
        f"\n{kind}, {workers} worker(s): executor overhead over the workers' own evaluation "
        f"time {overhead:+.1%} (median of {CALLS} generations; {min(ratios):+.1%} to "
        f"{max(ratios):+.1%})"
    )
    print("  target <= 10%:", "OK" if overhead <= 0.10 else "ABOVE TARGET")


@pytest.mark.parametrize("workers", [1, 2])
@pytest.mark.parametrize("kind", EXECUTOR_KINDS, indirect=True)
def test_executor_overhead(problem, kind, workers):
    fitness, trained, _ = problem
    strategy = OpenES(fitness.num_params, HYPER)
    population = strategy.ask(trained.params, trained.state)
    populations = iter(_successive(trained, 1 + CALLS))  # _best_times' warm-up, then CALLS
    threads = numba.get_num_threads()
    now: list[Population] = []

    def compute_here() -> None:  # the next generation in this process, on one thread
        now[:] = [next(populations)]
        numba.set_num_threads(1)
        try:
            fitness(now[0].params(), now[0].eval_seed)
        finally:
            numba.set_num_threads(threads)

    with make_executor(kind, fitness, workers=workers) as executor:
        compute, wall = _best_times([compute_here, lambda: executor.evaluate(now[0])])
    start = time.perf_counter()
    strategy.tell(trained.params, trained.state, population, np.zeros(POPULATION))
    tell = time.perf_counter() - start
    ideal = compute / workers
    overhead = (wall - ideal) / ideal
    print(
        f"\n{kind}, {workers} worker(s): evaluate {wall * 1e3:.1f} ms, compute / workers "
        f"{ideal * 1e3:.1f} ms, executor overhead {overhead:+.1%} of evaluation; ask+tell in "
        f"the driver {tell * 1e3:.1f} ms"
    )
    print("  target <= 10%:", "OK" if overhead <= 0.10 else "ABOVE TARGET")
