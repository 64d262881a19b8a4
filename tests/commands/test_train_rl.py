"""``timegen train-rl`` without the extra: a clear error naming it (exit 2), nothing written."""

import sys

from timegen.cli import main


def test_without_stable_baselines3_train_rl_names_the_extra(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "stable_baselines3", None)  # as if not installed
    args = ["train-rl", "--algo", "ppo", "--env", "timegen/CartPole-v1", "--horizon", "100",
            "--out", str(tmp_path / "rl")]  # fmt: skip
    assert main(args) == 2
    assert 'needs Stable-Baselines3: pip install "timegen[sb3]"' in capsys.readouterr().err
    assert not (tmp_path / "rl").exists()


def test_an_unknown_task_is_refused_before_training(tmp_path, capsys):
    args = ["train-rl", "--algo", "ppo", "--env", "timegen/NoSuch-v0", "--horizon", "100",
            "--out", str(tmp_path)]  # fmt: skip
    assert main(args) == 2
    assert "timegen/NoSuch-v0" in capsys.readouterr().err
