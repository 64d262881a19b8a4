"""End-to-end scoring of scripted third-party agents with known lifespans."""

import json
import math
import re
import shutil
from pathlib import Path

import numpy as np
import pytest
from gymnasium.envs.classic_control.cartpole import CartPoleEnv

from tests.controllers import WEAK_GAINS, balancing_params, lifespan_on_gymnasium
from timegen import metrics
from timegen.commands.score import format_summary
from timegen.lifetimes import read_table
from timegen.protocol import TaskProtocol
from timegen.scoring import score_submission, write_results
from timegen.submission import load_submission

SCRIPTED = Path(__file__).parent / "scripted"
SMALL = TaskProtocol("timegen/CartPole-v1", (100, 200), episodes=3, max_lifetime=1000, seed=50)
"""Two horizons, 3 lifetimes each, capped at 5·H of the longer one: enough to tell a balancer
from a failing agent, few enough steps for agents stepped one message at a time."""


def submission(tmp_path, entry, checkpoints='"100" = []\n"200" = []', kwargs=""):
    """A submission of a scripted agent (its code copied next to the TOML, as ``agent/``)."""
    shutil.copytree(SCRIPTED, tmp_path / "agent", dirs_exist_ok=True,
                    ignore=shutil.ignore_patterns("__pycache__"))  # fmt: skip
    path = tmp_path / "sub.toml"
    path.write_text(
        f'name = "scripted"\nauthors = ["tests"]\nenv_id = "timegen/CartPole-v1"\n\n'
        f'[agent]\nentry_point = "scripted_agents:{entry}"\npath = "agent"\n{kwargs}\n'
        f"[checkpoints]\n{checkpoints}\n"
    )
    return load_submission(path)


def test_a_controller_that_balances_forever_is_censored_everywhere(tmp_path):
    result = score_submission(submission(tmp_path, "balancer"), protocol=SMALL)
    table = result.table
    assert result.error is None
    assert len(table) == 6 and set(table["horizon"]) == {100, 200}
    assert table["censored"].all() and (table["lifespan"] == 1000).all()
    assert result.summary["headline"]["indefinite_fraction"]["value"] == 1.0
    assert result.summary["headline"]["km_median_lifespan_ratio"]["value"] == "inf"  # not null
    assert table["seed"].tolist() == [50, 51, 52] * 2
    write_results(result, tmp_path / "out", figures=False)
    stored = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert stored["headline"]["km_median_lifespan_ratio"]["value"] == "inf"
    assert float(stored["headline"]["km_median_lifespan_ratio"]["value"]) == math.inf
    text = format_summary(stored)  # what `timegen score` prints
    assert "headline km_median_lifespan_ratio: ∞ [" in text and "[-, -]" not in text
    # One checkpoint per horizon: the headline's units are the 2 (horizon, run) agents; the
    # slope has no CI (one trained agent per horizon) and the table says why.
    assert stored["n_agents"] == 2 and stored["ci"] == metrics.CI_METHOD
    assert "no CI for A: a horizon with one trained agent" in text
    assert f"CIs: {metrics.CI_METHOD} (2 trained agents)" in text


def test_undefined_values_stay_null_and_print_as_a_dash():
    from timegen.summary import json_ready as _json_ready

    assert _json_ready({"a": math.nan, "b": -math.inf, "c": np.float64(2.0)}) == {
        "a": None, "b": "-inf", "c": 2.0,
    }  # fmt: skip
    assert format_summary({"env_id": "x", "protocol": "v1", "lifetimes": 1, "kind": "reward",
                           "headline": {"m": {"value": None, "low": None, "high": "inf"}}}) \
        .endswith("headline m: - [-, ∞]")  # fmt: skip


def test_a_random_agent_gets_cartpoles_known_short_lifespans(tmp_path):
    protocol = TaskProtocol("timegen/CartPole-v1", (100,), episodes=20, max_lifetime=3000, seed=7)
    result = score_submission(submission(tmp_path, "random_agent", '"100" = []'), protocol=protocol)
    expected = []
    for e in range(20):  # the same policy on Gymnasium's own CartPole
        env, rng = CartPoleEnv(), np.random.default_rng(7 + e)
        env.reset(seed=7 + e)
        steps, terminated = 0, False
        while not terminated:
            terminated = env.step(int(rng.integers(2)))[2]
            steps += 1
        expected.append(steps)
    assert result.table["lifespan"].tolist() == expected
    assert result.table["terminated"].all() and not result.table["censored"].any()
    assert 10 < np.mean(expected) < 40  # random CartPole lives about 22 steps
    assert result.summary["headline"]["indefinite_fraction"]["value"] == 0.0


def test_a_checkpoint_file_reaches_the_agent(tmp_path):
    (tmp_path / "weak.txt").write_text("0 0 1 1\n")
    sub = submission(tmp_path, "from_gains_file", '"100" = ["weak.txt"]')
    protocol = TaskProtocol("timegen/CartPole-v1", (100,), episodes=2, max_lifetime=3000, seed=1)
    result = score_submission(sub, protocol=protocol)
    expected = [lifespan_on_gymnasium(WEAK_GAINS, seed, cap=3000) for seed in (1, 2)]
    assert result.table["lifespan"].tolist() == expected
    assert min(expected) < 3000  # the weak gains fail where the default balancer would not


@pytest.mark.parametrize(
    ("what", "message"),
    [
        ("raise", "raised .*ValueError: the agent broke on purpose"),
        ("hang", "did not answer act within 1 s"),
        ("nan", "invalid action: expected an int"),
        ("shape", "invalid action: expected an int"),
    ],
)
def test_misbehaving_agents_are_stopped_and_partial_results_kept(tmp_path, what, message):
    sub = submission(tmp_path, "misbehaving", kwargs=f'kwargs = {{ what = "{what}", at = 2500 }}')
    protocol = TaskProtocol("timegen/CartPole-v1", (100, 200), 3, max_lifetime=5000, seed=0)
    result = score_submission(sub, protocol=protocol, step_timeout=1.0)
    assert result.error is not None
    assert "agent 'scripted', episode 0, step 2500" in result.error
    assert re.search(message, result.error)
    assert len(result.table) == 1
    row = result.table.iloc[0]
    assert row["lifespan"] == 2500 and row["error"] and not row["censored"]
    written = write_results(result, tmp_path / "out", figures=False)
    assert read_table(written[0]).iloc[0]["lifespan"] == 2500


def test_process_executor_gives_the_serial_table(tmp_path):
    sub = submission(tmp_path, "random_agent")
    serial = score_submission(sub, protocol=SMALL)
    pooled = score_submission(sub, protocol=SMALL, executor="process", workers=2)
    assert serial.table.equals(pooled.table)
    assert serial.summary["headline"] == pooled.summary["headline"]


@pytest.mark.parametrize("executor", ["serial", "process"])
def test_a_broken_checkpoint_loses_no_other_runs_lifetimes(tmp_path, capsys, executor):
    """H=100 scores from a good checkpoint; H=200's is truncated: the 100 lifetimes are
    written, the error names the file, the command exits 1 (issue 16, case 1)."""
    from timegen.baselines import checkpoint, make_agent
    from timegen.cli import main

    agent = make_agent("ann-oja", 4, 2, True, hidden=(8, 8))
    params = agent.init_params(np.random.default_rng(0))
    good = checkpoint.save_checkpoint(tmp_path / "good.npz", agent, params, "timegen/CartPole-v1",
                                      100)  # fmt: skip
    checkpoint.save_checkpoint(tmp_path / "h200.npz", agent, params, "timegen/CartPole-v1", 200)
    (tmp_path / "trunc.npz").write_bytes((tmp_path / "h200.npz").read_bytes()[:3000])
    (tmp_path / "sub.toml").write_text(
        'name = "half-broken"\nauthors = ["tests"]\nenv_id = "timegen/CartPole-v1"\n\n'
        f'[agent]\nkind = "ann-oja"\n\n[checkpoints]\n"100" = ["{good.name}"]\n'
        '"200" = ["trunc.npz"]\n'
    )
    out = tmp_path / "out"
    args = ["score", str(tmp_path / "sub.toml"), "--out", str(out), "--no-figures"]
    assert main([*args, "--executor", executor]) == 1
    err = capsys.readouterr().err
    assert "trunc.npz" in err and "could not build the agent" in err
    table = read_table(out / "lifetimes.csv")
    assert set(table["horizon"]) == {100} and len(table) == 5  # protocol v1: 5 episodes
    summary = json.loads((out / "summary.json").read_text())
    assert len(summary["errors"]) == 1 and "trunc.npz" in summary["error"]


def _balancing_submission(folder: Path, horizons=(100, 200, 400, 800)) -> Path:
    """A reference submission whose runs each take ~1 s (5 lifetimes censored at 10⁶)."""
    from timegen.baselines import checkpoint, make_agent

    agent = make_agent("ann-static", 4, 2, True)
    for h in horizons:
        checkpoint.save_checkpoint(folder / f"b{h}.npz", agent, balancing_params(agent),
                                   "timegen/CartPole-v1", h)  # fmt: skip
    files = "\n".join(f'"{h}" = ["b{h}.npz"]' for h in horizons)
    path = folder / "sub.toml"
    path.write_text('name = "balancing"\nauthors = ["tests"]\nenv_id = "timegen/CartPole-v1"\n'
                    f'\n[agent]\nkind = "ann-static"\n\n[checkpoints]\n{files}\n')  # fmt: skip
    return path


@pytest.mark.slow  # ~25 s: two real `timegen score` processes and a reference scoring
def test_a_killed_score_resumes_where_it_stopped(tmp_path):
    """kill -9 of a real `timegen score` keeps the runs finished; the rerun reads them and
    ends with the table an uninterrupted scoring gives (issue 16, case 2)."""
    import os
    import signal
    import subprocess
    import sys
    import time

    path = _balancing_submission(tmp_path)
    out = tmp_path / "out"
    command = [sys.executable, "-m", "timegen.cli", "score", str(path), "--out", str(out),
               "--no-figures"]  # fmt: skip
    proc = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    deadline = time.monotonic() + 120
    while not list((out / "runs").glob("*.csv")) and time.monotonic() < deadline:
        time.sleep(0.05)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    kept = len(list((out / "runs").glob("*.csv")))
    assert 1 <= kept < 4 and not (out / "lifetimes.csv").exists()
    rerun = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert rerun.returncode == 0, rerun.stderr
    assert f"resumed: {kept} of 4 runs" in rerun.stdout
    fresh = score_submission(load_submission(path))
    resumed = read_table(out / "lifetimes.csv")
    assert resumed.drop(columns=["checkpoint_steps", "checkpoint_returns"]).equals(
        read_table_like(fresh.table).drop(columns=["checkpoint_steps", "checkpoint_returns"])
    )


def read_table_like(table):
    """``table`` as it reads back from CSV (the types ``read_table`` gives)."""
    import io

    buffer = io.StringIO()
    table.to_csv(buffer, index=False)
    buffer.seek(0)
    return read_table(buffer)


def test_agent_output_goes_to_a_capped_log_not_to_timegen(tmp_path, capfd):
    """An agent printing ~4 MB per lifetime (issue 16, case 7): nothing reaches timegen's
    stdout or stderr; the first 1 MB is in OUT/agent-logs/, and a line says the rest was
    dropped."""
    from timegen.cli import main
    from timegen.isolation import DEFAULT_LOG_LIMIT

    sub = submission(tmp_path, "chatty", '"100" = []', kwargs="kwargs = { size = 200000 }")
    out = tmp_path / "out"
    assert (
        main(["score", str(sub.path), "--out", str(out), "--no-figures", "--executor", "serial"])
        == 0
    )
    printed = capfd.readouterr()
    assert "xxxxxxxxxx" not in printed.out + printed.err
    assert "agent-logs" in printed.out  # says where the output is
    (log,) = (out / "agent-logs").glob("*.log")
    text = log.read_bytes()
    assert DEFAULT_LOG_LIMIT <= len(text) < DEFAULT_LOG_LIMIT + 200
    assert text.startswith(b"x" * 1000) and b"dropped]" in text[-100:]


def test_score_shows_an_overall_progress_bar_unless_told_not_to(tmp_path, capfd):
    """Issue 16/17: a bar over lifetimes, with the steps they lived, by default."""
    from timegen.cli import main

    sub = submission(tmp_path, "random_agent", '"100" = []')
    serial = ["--no-figures", "--executor", "serial"]  # the bar, not the pool, is under test
    assert main(["score", str(sub.path), "--out", str(tmp_path / "a"), *serial]) == 0
    err = capfd.readouterr().err
    assert "scoring scripted" in err and "5/5" in err and "lifetime" in err
    steps = int(read_table(tmp_path / "a" / "lifetimes.csv")["lifespan"].sum())
    assert f"{steps:,} steps" in err
    args = ["score", str(sub.path), "--out", str(tmp_path / "b"), *serial]
    assert main([*args, "--no-progress"]) == 0
    err = capfd.readouterr().err
    assert "scoring scripted" not in err and "lifetime/s" not in err


def test_one_agent_process_serves_every_checkpoint_and_a_bad_one_is_an_error_row(tmp_path):
    """A process per submission, not per checkpoint: every run's log names the same process,
    also after a checkpoint whose factory raised (that run only is an error)."""
    (tmp_path / "good.txt").write_text("0.5 1 10 2\n")
    (tmp_path / "bad.txt").write_text("not numbers\n")
    sub = submission(tmp_path, "pid_gains", '"100" = ["good.txt"]\n"200" = ["bad.txt", "good.txt"]')
    result = score_submission(sub, protocol=SMALL, out=tmp_path / "out")
    assert result.error.startswith("scripted, horizon 200, run 0: could not build the agent")
    assert "bad.txt" in result.error and len(result.summary["errors"]) == 1
    runs = sorted(zip(result.table["horizon"], result.table["run"], strict=True))
    assert runs == [(100, 0)] * 3 + [(200, 1)] * 3
    assert result.table["censored"].all()
    logs = sorted((tmp_path / "out" / "agent-logs").glob("*.log"))
    assert [p.name for p in logs] == ["h100-run0.log", "h200-run0.log", "h200-run1.log"]
    pids = {p.read_text().split()[1] for p in logs}
    assert len(pids) == 1


@pytest.mark.parametrize(
    ("batched", "one_at_a_time"),
    [("batchable_balancer", "balancer"), ("batchable_random", "random_agent")],
)
def test_a_batchable_third_party_agent_scores_the_same_lifetimes(tmp_path, batched, one_at_a_time):
    fast = score_submission(submission(tmp_path, batched), protocol=SMALL)
    plain = score_submission(submission(tmp_path, one_at_a_time), protocol=SMALL)
    assert fast.error is None and fast.table.equals(plain.table)


def test_a_failing_batch_keeps_every_lifetime_up_to_the_step(tmp_path):
    kwargs = 'kwargs = { what = "raise", at = 2500 }'
    sub = submission(tmp_path, "batchable_misbehaving", '"100" = []', kwargs=kwargs)
    protocol = TaskProtocol("timegen/CartPole-v1", (100,), 3, max_lifetime=5000, seed=0)
    result = score_submission(sub, protocol=protocol)
    assert result.error.startswith("agent 'scripted', episode 0, step 2500: raised AgentCrashed")
    assert "ValueError: the batch broke on purpose" in result.error
    assert (result.table["lifespan"] == 2500).all() and len(result.table) == 3
    assert result.table["error"].str.contains("step 2500").all()


def test_the_summary_records_the_spec_the_lifetimes_ran_with_not_the_registered_default():
    from timegen.summary import scored_spec
    from timegen.tasks import get_task

    protocol = get_task("timegen/CartPole-v1").protocol
    spec = scored_spec("timegen/CartPole-v1", protocol)
    assert spec["id"] == "timegen/CartPole-v1"
    assert spec["kwargs"]["horizon"] is None  # registered default: 500
    assert spec["kwargs"]["max_lifetime"] == protocol.max_lifetime == 1_000_000
    assert spec["kwargs"]["training_horizon"] == [100, 200, 400, 800, 1600, 3000]


def test_on_run_hears_of_every_run_as_it_completes_and_when_read_back(tmp_path):
    sub = submission(tmp_path, "balancer")
    for _ in range(2):  # scored, then read back from out/runs
        seen: list[int] = []
        score_submission(sub, protocol=SMALL, out=tmp_path / "out", on_run=seen.append)
        assert [len(t) for t in seen] == [SMALL.episodes] * 2  # a run per horizon
