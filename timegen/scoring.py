"""Score a submission under the benchmark protocol: lifetimes table, summary, figures.

:func:`score_submission` evaluates every checkpoint of a submission at its training
horizon for the protocol's episodes, uncapped up to the protocol's ``max_lifetime``, and
:func:`timegen.summary.summarize` turns the lifetimes table into every metric with its CI.
Third-party agents run isolated (:mod:`timegen.isolation`); when one misbehaves, scoring stops, the
lifetimes measured so far are kept and the error names the agent, episode and step.

Tasks of the perturbation suite (protocol ``perturb-v1``) score agents trained on the base
task: checkpoints are checked against the base id, a third-party factory is called with the
base id (the agent is not told that the world will change), and the summary adds the perturbation
metrics (:func:`timegen.summary.perturbation_summary`), whose headline replaces the base
task's.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import sys
import threading
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Protocol

import gymnasium as gym
import pandas as pd
from tqdm.auto import tqdm

from timegen import __version__
from timegen import channel as wire
from timegen.agents import load_agent
from timegen.evaluate import AgentError, evaluate
from timegen.files import make_folder, write_atomic
from timegen.isolation import AgentProcess, build, close_shared_processes, shared_process
from timegen.jobs import iter_jobs
from timegen.lifetimes import make_table, read_table, write_table
from timegen.onnx_policy import env_spaces, onnx_agent
from timegen.parallel import available_cores
from timegen.protocol import TaskProtocol
from timegen.submission import Submission, sha256_file
from timegen.summary import summarize, summary_json
from timegen.tasks import get_task, task_protocol
from timegen.text import clean_text

AUTO = "auto"
"""The executor that :func:`choose_executor` picks for the submission."""


@dataclass
class ScoreResult:
    """What scoring produced: the table, the summary and the first error (if any)."""

    table: pd.DataFrame
    summary: dict[str, Any]
    error: str | None = None
    reused: int = 0
    """Runs (checkpoints) read back from a previous, interrupted scoring."""
    runs: int = 0
    """Runs (checkpoints) of the submission."""


def reference_agent(submission: Submission, checkpoint: Path, horizon: int) -> Any:
    """Load the agent of a ``kind = ...`` submission from one checkpoint (an installed agent
    kind, :func:`timegen.agents.load_agent`), or its frozen twin when the submission says
    ``frozen = true``; a suite id scores base-task agents."""
    expect = {key: submission.agent.get(key) for key in ("topology", "neuron")}
    trained_on = get_task(submission.env_id).trained_on
    return load_agent(submission.agent["kind"], checkpoint, trained_on, horizon, expect,
                      frozen=submission.is_frozen)  # fmt: skip


def _agent(submission: Submission, horizon: int, file: Path | None, step_timeout: float,
           log: Path | None = None) -> Any:  # fmt: skip
    """The agent of one checkpoint: a reference agent, or third-party code (an ONNX policy's
    too, :mod:`timegen.onnx_policy`) built in the submission's agent process
    (:func:`agent_process`; its output kept in ``log``, else dropped)."""
    if submission.is_reference:
        return reference_agent(submission, file, horizon)
    if submission.is_onnx:
        return onnx_agent(agent_process(submission), file, submission.env_id, horizon,
                          submission.agent.get("state"), name=submission.name,
                          step_timeout=step_timeout, log=log)  # fmt: skip
    kwargs = {
        "env_id": get_task(submission.env_id).trained_on,  # the task it was trained on
        "horizon": horizon,
        "checkpoint": None if file is None else str(file),
        **submission.agent.get("kwargs", {}),
    }
    return build(
        agent_process(submission, writable=() if log is None else (str(log.parent),)),
        submission.agent["entry_point"],
        kwargs,
        name=submission.name,
        step_timeout=step_timeout,
        action_space=_action_space(submission.env_id),
        log=log,
    )


def agent_process(submission: Submission, writable: Sequence[str] = ()) -> AgentProcess:
    """The process a third-party submission's agents run in: started once per submission
    (in each executor worker and thread) and reused for its checkpoints and horizons
    (:func:`timegen.isolation.shared_process`); ``writable``: the folder of its logs, the
    one it may write besides its scratch folder (:mod:`timegen.sandbox`)."""
    folder = submission.agent.get("path")
    paths = [str(submission.path.parent / folder)] if folder else []
    key = (str(submission.path), *paths, str(threading.get_ident()))
    return shared_process(key, paths, writable)


def choose_executor(submission: Submission, runs: int, cores: int | None = None) -> str:
    """The fastest executor for ``runs`` evaluations of ``submission`` on ``cores`` (default:
    this process's): a reference agent's compiled kernels in the process pool (each run is
    seconds of computing); a third-party agent whose task replays streamed actions
    (:mod:`timegen.replay`) on more than 2 cores in threads of this process, one agent
    process each (the work is in those processes: nothing to start but them); any other
    third-party agent serially (on 2 cores the full CartPole protocol of a plain agent
    scored serially as fast as or faster than in 2 threads, whose agent processes start
    together; stepped one round trip per action, two scorers share two cores no faster
    than one, and a pool worker takes seconds to start)."""
    if submission.is_reference:
        return "process"
    replays = get_task(submission.env_id).replay_entry_point is not None and wire.SPIN
    return "thread" if replays and runs > 1 and (cores or available_cores()) > 2 else "serial"


def _action_space(env_id: str) -> gym.Space:
    return env_spaces(env_id)[1]


@dataclass(frozen=True)
class _Job:
    """One checkpoint's evaluation (a picklable unit for the executors)."""

    submission: Submission
    protocol: TaskProtocol
    horizon: int
    run: int
    file: Path | None
    step_timeout: float
    log: Path | None = None
    """Where a third-party agent's output goes (None: dropped)."""


def _evaluate_job(job: _Job) -> tuple[pd.DataFrame, str | None, bool]:
    """The lifetimes of one checkpoint, the error if there was one, and whether scoring may
    go on with the other checkpoints (an agent that could not be built: yes; one that
    misbehaved while acting: no)."""
    try:
        agent = _agent(job.submission, job.horizon, job.file, job.step_timeout, job.log)
    except Exception as exc:  # a broken checkpoint or factory loses no other run's lifetimes
        what = job.file if job.file is not None else "its factory"
        message = (f"{job.submission.name}, horizon {job.horizon}, run {job.run}: could not "
                   f"build the agent from {what}: {type(exc).__name__}: {exc}")  # fmt: skip
        return make_table([]), clean_text(message), True
    try:
        table = evaluate(
            agent,
            job.submission.env_id,
            job.horizon,
            episodes=job.protocol.episodes,
            seed=job.protocol.seed,
            max_lifetime=job.protocol.max_lifetime,
            name=job.submission.name,
            run=job.run,
        )
        return table, None, True
    except AgentError as exc:
        return exc.table, str(exc), False


RUNS_FOLDER = "runs"
"""``timegen score --out DIR`` keeps each finished run in ``DIR/runs/<run_key>.csv``."""
LOGS_FOLDER = "agent-logs"
"""... and a third-party agent's output in ``DIR/agent-logs/h<H>-run<k>.log``."""


class RunLedger(Protocol):
    """Which saved run files a scoring may read back, told of each one it writes (the
    leaderboard's manifest, :class:`timegen.leaderboard.evidence.Scratch`)."""

    def trusts(self, path: Path) -> bool:
        """True when the run file ``path`` may be read back instead of evaluated."""
        ...

    def saved(self, path: Path) -> None:
        """The run file ``path`` has just been written."""
        ...


def shared_key(submission: Submission) -> str:
    """What every run of ``submission`` depends on: the SHA-256 of the submission file, of
    every file of a third-party agent's folder (code and data) and timegen's version (see
    :func:`run_key`)."""

    files = [submission.path, *submission.code_files()]
    base = submission.path.parent
    digests = [[os.path.relpath(p, base), sha256_file(p)] for p in files]
    return json.dumps([*digests, __version__])


def run_key(job: _Job, shared: str) -> str:
    """One run's key: ``shared`` (:func:`shared_key`), the run's checkpoint, the protocol, the
    horizon and the run, hashed."""
    checkpoint = None if job.file is None else sha256_file(job.file)
    identity = {"shared": shared, "checkpoint": checkpoint, "protocol": asdict(job.protocol),
                "horizon": job.horizon, "run": job.run}  # fmt: skip
    text = json.dumps(identity, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:32]


def run_problem(table: pd.DataFrame, job: _Job) -> str | None:
    """Why ``table`` is not the complete lifetimes of ``job`` (None when it is): one row per
    episode of the protocol, with the job's identity, seeds, cap and no error."""
    protocol = job.protocol
    episodes = list(range(protocol.episodes))
    expected = {
        "episode": episodes,
        "seed": [protocol.seed + e for e in episodes],
        "horizon": [job.horizon] * len(episodes),
        "run": [job.run] * len(episodes),
        "max_lifetime": [protocol.max_lifetime] * len(episodes),
        "error": [""] * len(episodes),
    }
    if len(table) != len(episodes):
        return f"{len(table)} rows, the protocol has {len(episodes)} episodes"
    for column, values in expected.items():
        if table[column].tolist() != values:
            return f"column {column!r} is {table[column].tolist()}, expected {values}"
    if (table["lifespan"] < 0).any() or (table["lifespan"] > protocol.max_lifetime).any():
        return "a lifespan outside [0, max_lifetime]"
    return None


def _saved_run(path: Path, job: _Job) -> tuple[pd.DataFrame, str | None, bool] | None:
    """A run kept by an earlier scoring, or None: none there, or a damaged one (cut short,
    empty, not a table: :func:`run_problem`), which is removed and scored again."""
    if not path.is_file():
        return None
    try:
        table = read_table(path)
        problem = run_problem(table, job)
    except (OSError, ValueError, KeyError) as exc:  # pandas' parse errors are ValueErrors
        problem = f"unreadable: {type(exc).__name__}"
    if problem is None:
        return table, None, True
    print(f"timegen: {path} is damaged ({problem}); its run is scored again", file=sys.stderr)
    with contextlib.suppress(OSError):  # a read-only folder: the new run's write says so
        path.unlink(missing_ok=True)
    return None


def score_submission(
    submission: Submission,
    protocol: TaskProtocol | None = None,
    progress: bool = False,
    step_timeout: float = 10.0,
    executor: str = "serial",
    workers: int | None = None,
    address: str | None = None,
    out: Path | None = None,
    on_run: Callable[[pd.DataFrame], None] | None = None,
    ledger: RunLedger | None = None,
) -> ScoreResult:
    """Evaluate every checkpoint of ``submission`` under ``protocol`` (default: v1's).

    ``progress`` shows an overall bar on stderr (lifetimes scored, and the steps they lived).
    A third-party agent runs isolated, in one process per submission (:func:`agent_process`).
    ``executor`` (``serial``, ``process``, ``ray`` or ``thread``, see :mod:`timegen.jobs`;
    ``auto``: :func:`choose_executor`'s) runs the checkpoints' evaluations; the table is the
    same whichever runs them. Serially, scoring
    stops at the first misbehaving agent; in parallel, every evaluation already started
    completes. Either way the measured lifetimes are kept and the first error is reported
    (``summary["errors"]`` lists them all). A checkpoint or factory that cannot build its
    agent (truncated or corrupt file, wrong kind or task, a factory that raises) is an
    error of that run only: scoring goes on with the others. With ``out`` (the results
    folder), every run that completes is written at once to ``out/runs/<run_key>.csv`` and a
    run already there is read instead of evaluated (an interrupted scoring resumes, losing
    only the runs in flight), and a third-party agent's output goes to ``out/agent-logs/``.
    ``on_run(table)`` is called with each run's lifetimes as it completes (or is read back).
    With a ``ledger``, a saved run is read back only when the ledger trusts it, and the
    ledger is told of each run written.
    """

    protocol = protocol or task_protocol(submission.env_id)
    runs = None if out is None else out / RUNS_FOLDER
    logs = None if out is None or submission.is_reference else out / LOGS_FOLDER
    for folder in (runs, logs):
        if folder is not None:
            make_folder(folder)
    jobs = [
        _Job(
            submission,
            protocol,
            horizon,
            run,
            file,
            step_timeout,
            log=None if logs is None else logs / f"h{horizon}-run{run}.log",
        )
        for horizon in submission.horizons
        for run, file in enumerate(submission.checkpoints[horizon] or (None,))
    ]
    shared = None if runs is None else shared_key(submission)
    saved = [None if runs is None else runs / f"{run_key(job, shared)}.csv" for job in jobs]
    results: list[tuple[pd.DataFrame, str | None, bool] | None] = [
        _saved_run(path, job) if _reusable(path, ledger) else None
        for path, job in zip(saved, jobs, strict=True)
    ]
    reused = sum(r is not None for r in results)
    todo = [i for i, r in enumerate(results) if r is None]
    if executor == AUTO:
        executor = choose_executor(submission, len(todo), workers)

    bar = _Progress(len(jobs) * protocol.episodes, submission.name, progress)

    def counted(table: pd.DataFrame) -> None:
        bar.add(table)
        if on_run is not None:
            on_run(table)

    for result in results:
        if result is not None:
            counted(result[0])

    def finished(index: int, result: tuple[pd.DataFrame, str | None, bool]) -> None:
        results[index] = result
        if saved[index] is not None and result[1] is None:  # a complete run: kept at once
            write_table(result[0], saved[index])
            if ledger is not None:
                ledger.saved(saved[index])
        counted(result[0])

    try:
        if executor == "serial":
            for index in todo:
                finished(index, _evaluate_job(jobs[index]))
                if not results[index][2]:  # type: ignore[index]
                    break
        else:
            pending = [jobs[i] for i in todo]
            for k, result in iter_jobs(executor, _evaluate_job, pending, workers, address):
                finished(todo[k], result)
    finally:
        bar.close()
        close_shared_processes()
    done = [r for r in results if r is not None]
    tables = [table for table, _, _ in done if len(table)]
    errors = [clean_text(e) for _, e, _ in done if e]
    table = pd.concat(tables, ignore_index=True) if tables else make_table([])
    summary = summarize(table, submission.env_id, protocol)
    error = errors[0] if errors else None
    summary.update(submission=submission.name, authors=list(submission.authors), error=error,
                   errors=errors)  # fmt: skip
    return ScoreResult(table, summary, error, reused=reused, runs=len(jobs))


def _reusable(path: Path | None, ledger: RunLedger | None) -> bool:
    """True when the saved run ``path`` exists and may be read back (``ledger`` trusts it)."""
    return path is not None and path.is_file() and (ledger is None or ledger.trusts(path))


class _Progress:
    """The overall bar of a scoring (on stderr): lifetimes done of all, steps they lived."""

    def __init__(self, total: int, name: str, show: bool):
        self.steps = 0
        self.bar = tqdm(total=total, desc=f"scoring {name}", unit="lifetime", file=sys.stderr,
                        disable=not show, dynamic_ncols=True)  # fmt: skip

    def add(self, table: pd.DataFrame) -> None:
        """Count a run's lifetimes (read back or just scored)."""
        self.steps += int(table["lifespan"].sum()) if len(table) else 0
        self.bar.set_postfix_str(f"{self.steps:,} steps", refresh=False)
        self.bar.update(len(table))

    def close(self) -> None:
        self.bar.close()


def write_results(result: ScoreResult, out: Path, figures: bool = True) -> list[Path]:
    """Write ``lifetimes.csv``, ``summary.json`` and the figures into ``out``."""
    make_folder(out)
    write_table(result.table, out / "lifetimes.csv")
    summary_path = out / "summary.json"
    write_atomic(summary_path, summary_json(result.summary))
    written = [out / "lifetimes.csv", summary_path]
    if figures and not result.table.empty:
        from timegen import plots  # deferred: matplotlib, only when figures are drawn

        written += plots.submission_figures(result.table, result.summary["kind"], out)
    return written
