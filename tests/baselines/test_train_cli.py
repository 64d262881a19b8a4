"""``timegen train``: smoke runs for every agent kind, input errors, executors, kill-and-resume.

Behind ``-m slow``: every executor and worker count (Ray included) against serial, a SIGKILL
mid-run then ``--resume``, and the learning test, which trains ``ann-abcd`` and ``snn-stdp``
(ff) on timegen/CartPole-v1 at H=200 to a generation mean fitness >= 195.
"""

from __future__ import annotations

import csv
import os
import signal
import subprocess
import sys
import time
from dataclasses import fields
from pathlib import Path

import numpy as np
import pytest

import timegen.baselines.agent_training as agent_training
from timegen.baselines import AGENTS, load_checkpoint
from timegen.baselines.agent_training import TrainConfig
from timegen.baselines.es import ESHyperParams
from timegen.baselines.training import HISTORY, RECIPE, load_npz
from timegen.cli import main

REPO = Path(__file__).resolve().parents[1]
CARTPOLE = "timegen/CartPole-v1"
SALIMANS = ["--antithetic", "--shaping", "centered_rank", "--optimizer", "adam"]


def _train(out: Path, *extra: str, agent: str = "ann-abcd", horizon: str = "50") -> list[str]:
    return [
        "train", "--agent", agent, "--env", CARTPOLE, "--horizon", horizon, "--out", str(out),
        "--no-progress", *extra,
    ]  # fmt: skip


def _log(out: Path) -> list[dict[str, str]]:
    with open(out / "log.csv") as f:
        return list(csv.DictReader(f))


@pytest.mark.parametrize("kind", list(AGENTS))
def test_smoke_training_run_for_every_agent_kind(kind, tmp_path, capsys):
    args = _train(tmp_path, "--population", "4", "--generations", "2", "--executor", "serial",
                  "--hidden", "4,4", agent=kind, horizon="20")  # fmt: skip
    assert main(args) == 0
    rows = _log(tmp_path)
    assert [int(r["generation"]) for r in rows] == [0, 1]
    for r in rows:
        assert 1 <= float(r["min"]) <= float(r["mean"]) <= float(r["max"]) <= 20
        assert float(r["sigma"]) == 0.1
        assert 0 <= int(r["diverged"]) <= 4
        assert int(r["tied"]) == (r["min"] == r["max"])
    state = load_npz(tmp_path / "es_state.npz")
    mean = load_checkpoint(tmp_path / "agent_mean.npz", kind=kind, horizon=20, env_id=CARTPOLE)
    best = load_checkpoint(tmp_path / "agent_best.npz", kind=kind, es_params="best")
    np.testing.assert_array_equal(mean.params, state["mean"])
    np.testing.assert_array_equal(best.params, state["best"])
    assert best.extra["best_fitness"] == max(float(r["max"]) for r in rows)
    assert mean.extra["es_generation"] == 2
    assert best.make_agent().num_params == mean.params.shape[0]
    assert f"{kind} on {CARTPOLE} at H=20: 2 generations" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--agent", "ann-nope"], "unknown agent kind 'ann-nope'"),
        (["--env", "timegen/CartPol-v1"], "unknown timegen env id"),
        (["--population", "1"], "at least 2"),
        (["--population", "5", "--antithetic"], "even"),
        (["--population", "5"], "pass --no-antithetic for an odd population"),
        (["--address", "auto"], "--address needs --executor ray"),
        (["--sigma", "0"], "sigma"),
        (["--substeps", "8"], "--substeps set the SNN front end; ann-abcd is not an SNN"),
        (["--encoding", "rate", "--tau-m", "4"], "--encoding, --tau-m set the SNN front end"),
    ],
)
def test_bad_input_is_refused_before_any_work(args, message, tmp_path, capsys):
    base = dict(zip(_train(tmp_path)[1::2], _train(tmp_path)[2::2], strict=False))
    argv = ["train", *(x for k, v in base.items() if k not in args for x in (k, v))]
    argv = [a for a in argv if a != "--no-progress"] + args
    assert main(argv) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "run.json").exists()


class _Captured(Exception):
    """Raised by the stand-in trainer with the config ``timegen train`` built."""


def _config_of(monkeypatch, tmp_path, *extra: str, agent: str = "ann-abcd") -> TrainConfig:
    """The :class:`TrainConfig` that ``timegen train ... *extra`` would train."""

    def capture(config, *args, **kwargs):
        raise _Captured(config)

    monkeypatch.setattr(agent_training, "train_agent", capture)
    with pytest.raises(_Captured) as captured:
        main(_train(tmp_path, *extra, agent=agent))
    return captured.value.args[0]


def test_the_recipe_that_learns_is_the_default(monkeypatch, tmp_path):
    issue = ESHyperParams(population=64, sigma=0.1, lr=0.02, antithetic=True,
                          shaping="centered_rank", optimizer="adam")  # fmt: skip
    assert issue == RECIPE
    assert TrainConfig(agent="ann-abcd").es == RECIPE
    config = _config_of(monkeypatch, tmp_path)
    assert config.es == RECIPE
    assert (config.generations, config.seed) == (100, 0)


def test_the_papers_plain_update_and_every_option_still_apply(monkeypatch, tmp_path):
    config = _config_of(monkeypatch, tmp_path, "--no-antithetic", "--shaping", "none",
                        "--optimizer", "sgd", "--population", "5", "--lr", "0.001",
                        "--generations", "7", "--seed", "3", "--sigma-decay", "0.99")  # fmt: skip
    assert config.es == ESHyperParams(population=5, sigma=0.1, lr=0.001, sigma_decay=0.99)
    assert (config.generations, config.seed) == (7, 3)
    assert _config_of(monkeypatch, tmp_path, "--antithetic").es == RECIPE


def test_the_snn_front_end_options_reach_the_agent(monkeypatch, tmp_path):
    config = _config_of(monkeypatch, tmp_path, "--encoding", "direct", "--substeps", "8",
                        "--tau-m", "2", "--input-gain", "5", agent="snn-static")  # fmt: skip
    snn = config.fitness().agent.snn
    assert (snn.encoding, snn.substeps, snn.tau_m, snn.input_gain) == ("direct", 8, 2.0, 5.0)
    default = _config_of(monkeypatch, tmp_path, agent="snn-static").fitness().agent.snn
    assert (default.encoding, default.substeps, default.tau_m, default.input_gain) == (
        "direct",
        4,
        2.0,
        5.0 / 3.0,  # the reference SNN, the screen's choice
    )


def test_help_shows_the_recipes_numbers(capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["train", "--help"])
    assert exit_info.value.code == 0
    text = " ".join(capsys.readouterr().out.split())
    for shown in ("antithetic sampling (default: 64)", "generations in total (default: 100)",
                  "learning rate α (default: 0.02)", "std σ (default: 0.1)", "(default: True)",
                  "(default: centered_rank)", "(default: adam)", "--no-antithetic"):  # fmt: skip
        assert shown in text, shown


def test_every_config_field_is_an_option_with_its_default_and_docstring(capsys):
    with pytest.raises(SystemExit):
        main(["train", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    for f in [*fields(TrainConfig), *fields(ESHyperParams)]:
        if f.name != "es":
            assert f"--{f.name.replace('_', '-')}" in text, f.name
    assert "--beta2 BETA2 second-moment decay β₂ of Adam (default: 0.999)" in text
    assert "--hidden N,N hidden layer sizes (default: 32,32)" in text
    assert "--topology {ff,rnn}" in text and "--neuron {lif,if}" in text


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--encoding", "latency"], "--encoding: invalid choice: 'latency'"),
        (["--substeps", "0"], "--substeps: must be a positive int, got '0'"),
        (["--tau-m", "-1"], "--tau-m: must be a finite number > 0, got '-1'"),
        (["--input-gain", "nan"], "--input-gain: must be a finite number > 0, got 'nan'"),
    ],
)
def test_bad_snn_front_end_values_are_refused(args, message, tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(_train(tmp_path, *args, agent="snn-static"))
    assert exit_info.value.code == 2
    assert message in capsys.readouterr().err


@pytest.mark.parametrize("horizon", ["0", "-3", "2.5", "abc"])
def test_horizon_must_be_a_positive_int(horizon, tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(_train(tmp_path, horizon=horizon))
    assert exit_info.value.code == 2
    assert "--horizon: must be a positive int" in capsys.readouterr().err


def test_out_dir_with_a_run_needs_resume_and_the_same_settings(tmp_path, capsys):
    tiny = ["--population", "4", "--generations", "1", "--executor", "serial", "--hidden", "4,4"]
    assert main(_train(tmp_path, *tiny)) == 0
    state = (tmp_path / "es_state.npz").read_bytes()
    assert main(_train(tmp_path, *tiny)) == 2
    assert "pass --resume" in capsys.readouterr().err
    assert main(_train(tmp_path, *tiny, "--seed", "1", "--resume")) == 2
    assert "holds a different run (seed: stored 0, now 1)" in capsys.readouterr().err
    assert (tmp_path / "es_state.npz").read_bytes() == state  # nothing was touched
    tiny[3] = "2"  # more generations: the same run, extended
    assert main(_train(tmp_path, *tiny, "--resume")) == 0
    assert len(_log(tmp_path)) == 2


def _arrays(out: Path) -> dict[str, np.ndarray]:
    state = load_npz(out / "es_state.npz")
    return {
        "mean": load_checkpoint(out / "agent_mean.npz").params,
        "best": load_checkpoint(out / "agent_best.npz").params,
        "best_fitness": state["best_fitness"],
        **{k: state[k] for k in ("adam_m", "adam_v", "sigma", "lr", "generation")},
        **{f"history_{k}": state[f"history_{k}"] for k in HISTORY if k != "seconds"},
    }


def _assert_same(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> None:
    assert a.keys() == b.keys()
    for key in a:
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)


def test_a_process_pool_gives_the_serial_checkpoints(tmp_path):
    common = ["--population", "8", "--generations", "2", "--hidden", "4,4", "--lr", "0.05"]
    runs = {
        "serial": ["--executor", "serial"],
        "process": ["--executor", "process", "--workers", "2"],
    }
    for name, extra in runs.items():
        assert main(_train(tmp_path / name, *common, *extra)) == 0
    _assert_same(_arrays(tmp_path / "serial"), _arrays(tmp_path / "process"))


@pytest.mark.slow
def test_executors_and_worker_counts_give_bit_identical_checkpoints(tmp_path):
    pytest.importorskip("ray", reason='Ray is not installed (pip install "timegen[ray]")')
    common = ["--population", "16", "--generations", "3", "--hidden", "8,8", "--lr", "0.05",
              *SALIMANS]  # fmt: skip
    runs = {
        "serial": ["--executor", "serial"],
        "process1": ["--executor", "process", "--workers", "1"],
        "process2": ["--executor", "process", "--workers", "2"],
        "ray2": ["--executor", "ray", "--workers", "2"],
    }
    for name, extra in runs.items():
        assert main(_train(tmp_path / name, *common, *extra, horizon="100")) == 0
    reference = _arrays(tmp_path / "serial")
    assert reference["history_max"].max() > reference["history_min"].min()  # not degenerate
    for name in runs:
        _assert_same(reference, _arrays(tmp_path / name))


def _generation_on_disk(out: Path) -> int:
    try:
        return int(load_npz(out / "es_state.npz")["generation"])
    except (OSError, KeyError, ValueError):
        return -1


@pytest.mark.slow  # test_es.py's test_sigkill_and_resume_equals_an_uninterrupted_run is fast
def test_sigkill_then_resume_equals_an_uninterrupted_cli_run(tmp_path):
    generations = 150
    args = _train(tmp_path / "killed", "--population", "32", "--generations", str(generations),
                  "--executor", "process", "--workers", "2", "--lr", "0.03", *SALIMANS,
                  horizon="200")  # fmt: skip
    command = [sys.executable, "-m", "timegen.cli", *args]
    proc = subprocess.Popen(command, cwd=REPO, stderr=subprocess.DEVNULL, start_new_session=True)
    deadline = time.monotonic() + 120
    while _generation_on_disk(tmp_path / "killed") < 5 and time.monotonic() < deadline:
        time.sleep(0.002)
    os.killpg(proc.pid, signal.SIGKILL)  # the trainer and its workers, with no warning
    proc.wait()
    killed_at = _generation_on_disk(tmp_path / "killed")
    assert proc.returncode == -signal.SIGKILL
    assert 5 <= killed_at < generations, "the run was not interrupted mid-way"
    subprocess.run([*command, "--resume"], cwd=REPO, check=True, stderr=subprocess.DEVNULL)
    full = [a.replace("killed", "full") for a in args]
    assert main(full) == 0
    _assert_same(_arrays(tmp_path / "full"), _arrays(tmp_path / "killed"))
    assert len(_log(tmp_path / "killed")) == generations


# --------------------------------------------------------------------------------------
# the learning test (slow): documented budget in BENCHMARKS.md ("ES trainer")

LEARNING_BUDGET = {"ann-abcd": 150, "snn-stdp": 300}
"""Generations allowed to reach a generation mean fitness >= 195 at H=200 (P=64)."""


@pytest.mark.slow
@pytest.mark.parametrize("kind", list(LEARNING_BUDGET))
def test_learns_cartpole_to_the_training_horizon(kind, tmp_path):
    budget = LEARNING_BUDGET[kind]
    args = _train(tmp_path, "--generations", str(budget), agent=kind, horizon="200")  # the recipe
    assert main(args) == 0
    means = [float(r["mean"]) for r in _log(tmp_path)]
    first = next((g for g, m in enumerate(means) if m >= 195), None)
    print(f"{kind}: first generation with mean fitness >= 195: {first}; best mean {max(means)}")
    assert first is not None, f"{kind} never reached mean fitness 195 in {budget} generations"
