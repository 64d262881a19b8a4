"""``timegen evaluate CHECKPOINT``: shipped checkpoints with known lifetimes, and the errors.

The known lifespans are the committed leaderboard's (``leaderboard/results/*/lifetimes.csv``,
protocol seeds 1,000,000 + e, cap 10⁶): ann-abcd-ff-h100-s0 lives 279, 127, 110, 374, 234
steps on CartPole; ant-ann-abcd-ff-h250-s0 lives 45 and 11 steps on Ant (returns 22.6,
5.6). A small ``--max-lifetime`` keeps each run under a few seconds.
"""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from tests.tables import lifetime_row
from timegen.baselines.agents import make_agent
from timegen.baselines.checkpoint import load_checkpoint, save_checkpoint
from timegen.baselines.commands.evaluate import format_report
from timegen.cli import build_parser, main
from timegen.lifetimes import make_table
from timegen.tasks import get_task

SHIPPED = Path(__file__).resolve().parents[2] / "baselines" / "checkpoints"
CARTPOLE_H100 = SHIPPED / "ann-abcd-ff-h100-s0.npz"
ROW = re.compile(r"^\s*(\d+)\s+(\d+)\s+([\d,]+)\s+(.*)\s{2}(\S.*)$")


def evaluate(capsys, *args: str) -> tuple[int, list[list[str]], str]:
    """``timegen evaluate ARGS``: exit code, the lifetimes' rows (split) and stdout."""
    code = main(["evaluate", *map(str, args)])
    out = capsys.readouterr().out
    rows = []
    for line in out.splitlines():
        match = ROW.match(line)
        if match:
            episode, seed, lifespan, values, ended = match.groups()
            rows.append([episode, seed, lifespan.replace(",", ""), *values.split(), ended])
    return code, rows, out


def test_lifetimes_and_headline_of_a_cartpole_checkpoint(capsys):
    code, rows, out = evaluate(capsys, CARTPOLE_H100, "--episodes", 3, "--max-lifetime", 200)
    assert code == 0
    assert rows == [
        ["0", "1000000", "200", "2.00", "max_lifetime (censored)"],  # 279 > cap
        ["1", "1000001", "127", "1.27", "pole_angle"],
        ["2", "1000002", "110", "1.10", "pole_angle"],
    ]
    assert "ends: pole_angle 2, max_lifetime 1" in out.splitlines()
    assert "trained on timegen/CartPole-v1 at H = 100" in out
    # 1 of 3 censored; Kaplan–Meier: S = 2/3 after 1.10, 1/3 after 1.27, so the median is
    # 1.27. One checkpoint is one trained agent, the CIs' unit: no interval, and it says so.
    assert "\nIndefinite fraction: 0.333\n" in out
    assert "\nKM median L/H: 1.270\n" in out
    assert "no CI: 1 trained agent (checkpoint)" in out
    assert re.search(r"^wall time \d+\.\d s$", out, re.MULTILINE)


def test_the_defaults_are_the_protocol_and_seed_moves_the_episodes(capsys):
    code, rows, _ = evaluate(capsys, CARTPOLE_H100, "--max-lifetime", 300)
    assert code == 0  # CartPole's protocol: 5 episodes from seed 1,000,000
    assert [(r[1], r[2]) for r in rows] == [
        ("1000000", "279"), ("1000001", "127"), ("1000002", "110"), ("1000003", "300"),
        ("1000004", "234"),
    ]  # fmt: skip
    _, rows, _ = evaluate(capsys, CARTPOLE_H100, "--seed", 1000002, "--episodes", 2,
                          "--max-lifetime", 300)  # fmt: skip
    assert [(r[0], r[1], r[2]) for r in rows] == [("0", "1000002", "110"), ("1", "1000003", "300")]


def test_a_reward_task_prints_returns_and_retention(capsys):
    checkpoint = SHIPPED / "ant-ann-abcd-ff-h250-s0.npz"
    code, rows, out = evaluate(capsys, checkpoint, "--episodes", 2, "--max-lifetime", 300)
    assert code == 0
    # both died before H = 250, so no reward after H: retention 0 exactly
    assert rows == [
        ["0", "1000000", "45", "22.6", "0.000", "unhealthy"],
        ["1", "1000001", "11", "5.6", "0.000", "unhealthy"],
    ]
    assert "ends: unhealthy 2" in out.splitlines()
    assert "\nRetention at 10·H: 0.000\n" in out and "no CI: 1 trained agent" in out


def test_a_suite_id_of_the_trained_task_gives_the_suite_headline(capsys):
    code, rows, out = evaluate(capsys, CARTPOLE_H100, "--env", "timegen/CartPole-HeavyPole-v1",
                               "--episodes", 2, "--max-lifetime", 1000)  # fmt: skip
    assert code == 0 and len(rows) == 2
    for _, _, lifespan, ratio, post, _ in rows:  # perturbed at T = 2·H = 200
        assert float(ratio) == pytest.approx(int(lifespan) / 100, abs=0.005)
        assert float(post) == pytest.approx(max(int(lifespan) - 200, 0) / 100, abs=0.005)
    assert "KM median (L−T)/H: " in out and "KM median L/H" not in out


def test_unusable_files_and_ids_are_clear_errors(capsys, tmp_path):
    assert main(["evaluate", str(tmp_path / "absent.npz")]) == 2
    assert f"{tmp_path / 'absent.npz'}: no such checkpoint file" in capsys.readouterr().err
    truncated = tmp_path / "truncated.npz"
    truncated.write_bytes(CARTPOLE_H100.read_bytes()[:3000])
    assert main(["evaluate", str(truncated)]) == 2
    assert "truncated.npz: not a readable .npz checkpoint (truncated or corrupt?)" in (
        capsys.readouterr().err
    )
    copy = shutil.copy(CARTPOLE_H100, tmp_path / "cartpole.npz")
    assert main(["evaluate", str(copy), "--env", "timegen/Ant-v5"]) == 2
    err = capsys.readouterr().err
    assert "was trained on timegen/CartPole-v1, but agents for timegen/Ant-v5" in err
    assert main(["evaluate", str(copy), "--env", "timegen/CartPol-v1"]) == 2
    assert "Did you mean timegen/CartPole-v1" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["evaluate", str(copy), "--episodes", "0"])
    assert "--episodes: must be a positive int, got '0'" in capsys.readouterr().err


def test_evaluate_is_a_timegen_command():
    assert "evaluate" in build_parser().format_help()


def test_the_report_shows_each_lifetimes_end_and_counts_them():
    """Constructed rows, one per kind of end: the end column and the counts line say so."""
    rows = [
        lifetime_row(lifespan=120, end="pole_angle"),
        lifetime_row(lifespan=90, end="cart_position", episode=1),
        lifetime_row(lifespan=1000, censored=True, end="max_lifetime", episode=2),
        lifetime_row(lifespan=40, end="diverged", diverged=True, diverged_at=40, episode=3),
        lifetime_row(lifespan=7, end="error", error="agent 'a' raised", episode=4),
        lifetime_row(lifespan=50, episode=5),  # a table written before the end column
    ]
    task = get_task("timegen/CartPole-v1")
    out = format_report(make_table(rows), task, task.protocol).splitlines()
    assert [line.split("  ")[-1] for line in out[1:7]] == [
        "pole_angle", "cart_position", "max_lifetime (censored)", "diverged at step 40",
        "error: agent 'a' raised", "unknown",
    ]  # fmt: skip
    assert out[0].split()[-1] == "end"
    assert out[7] == (
        "ends: cart_position 1, diverged 1, error 1, max_lifetime 1, pole_angle 1, unknown 1"
    )


def test_frozen_evaluates_the_twin_and_says_so(capsys):
    """ann-oja-ff-h800-s0 falls after 18,698 and 18,085 steps plastic; its frozen twin
    balances past 30,000 on the same seeds."""
    checkpoint = SHIPPED / "ann-oja-ff-h800-s0.npz"
    args = (checkpoint, "--episodes", 2, "--max-lifetime", 30_000)
    code, rows, out = evaluate(capsys, *args)
    assert code == 0 and "(frozen)" not in out
    assert [(r[1], r[2]) for r in rows] == [("1000000", "18698"), ("1000001", "18085")]
    assert all(r[-1] in ("pole_angle", "cart_position") for r in rows)
    code, rows, out = evaluate(capsys, *args, "--frozen")
    assert code == 0
    assert "ann-oja-ff (frozen) trained on timegen/CartPole-v1 at H = 800" in out
    assert "its 1,216 plasticity rates of 2,432 parameters set to 0" in out  # Oja: one α each
    assert [(r[1], r[2]) for r in rows] == [("1000000", "30000"), ("1000001", "30000")]
    assert all(r[-1] == "max_lifetime (censored)" for r in rows)


def test_frozen_on_a_static_kind_says_it_is_the_same_agent(tmp_path, capsys):
    spec = load_checkpoint(CARTPOLE_H100).spec
    static = make_agent("ann-static", spec.obs_dim, spec.action_dim, True)
    path = save_checkpoint(tmp_path / "static.npz", static, np.zeros(static.num_params),
                           "timegen/CartPole-v1", 100)  # fmt: skip
    code, rows, out = evaluate(capsys, path, "--episodes", 1, "--max-lifetime", 50, "--frozen")
    assert code == 0 and len(rows) == 1
    assert "ann-static is static: no rates, the same agent" in out


@pytest.mark.parametrize("value", [np.nan, 1e300])
def test_parameters_that_diverge_at_once_are_diverged_lifetimes_not_a_crash(
    tmp_path, capsys, value
):
    """NaN or huge θ make the network non-finite before its first action: each lifetime is
    recorded as diverged at step 0 (it crashed with an OverflowError from log10(0))."""
    spec = load_checkpoint(CARTPOLE_H100).spec
    params = np.full(make_agent(**spec.to_dict()).num_params, value)
    path = save_checkpoint(tmp_path / "bad.npz", spec, params, "timegen/CartPole-v1", 100)
    code, rows, out = evaluate(capsys, path, "--episodes", 2, "--max-lifetime", 500)
    assert code == 0
    assert [(r[2], r[-1]) for r in rows] == [("0", "diverged at step 0")] * 2
    assert "ends: diverged 2" in out.splitlines()


def test_an_onnx_policy_is_evaluated_with_the_lifespans_of_gymnasium(tmp_path, capsys):
    from tests import onnx_models
    from tests.controllers import WEAK_GAINS, lifespan_on_gymnasium

    model = onnx_models.linear_logits(tmp_path / "lin.onnx", WEAK_GAINS)
    options = ["--horizon", "100", "--episodes", "2", "--max-lifetime", "3000", "--seed", "1"]
    code, rows, out = evaluate(capsys, model, "--env", "timegen/CartPole-v1", *options)
    assert code == 0 and "ONNX policy at H = 100" in out
    expected = [lifespan_on_gymnasium(WEAK_GAINS, seed, cap=3000) for seed in (1, 2)]
    assert [int(row[2]) for row in rows] == expected


def test_an_onnx_policy_needs_its_task_and_horizon(tmp_path, capsys):
    from tests import onnx_models

    model = onnx_models.unknown_op(tmp_path / "op.onnx")
    assert main(["evaluate", str(model), "--env", "timegen/CartPole-v1"]) == 2
    assert "give --env ID and --horizon H" in capsys.readouterr().err
    assert main(["evaluate", str(model), "--env", "timegen/CartPole-v1", "--horizon", "100"]) == 2
    assert "op.onnx: onnxruntime cannot load this model" in capsys.readouterr().err
    assert main(["evaluate", str(CARTPOLE_H100), "--horizon", "100"]) == 2
    assert "--horizon and --state are for an ONNX policy" in capsys.readouterr().err
