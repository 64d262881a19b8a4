"""The executor options shared by ``timegen train``, ``score`` and ``reproduce``: the same
checks, before any work starts."""

from __future__ import annotations

from pathlib import Path

import pytest

from timegen.baselines.executors import EXECUTORS
from timegen.cli import main
from timegen.commands.options import EXECUTOR_CHOICES


def _command(name: str, out: Path) -> list[str]:
    return {
        "train": ["train", "--agent", "ann-abcd", "--env", "timegen/CartPole-v1",
                  "--horizon", "10", "--out", str(out), "--no-progress"],
        "score": ["score", str(out / "absent.toml"), "--out", str(out)],
        "reproduce": ["reproduce", "cartpole", "--shipped", "--out", str(out), "--no-progress"],
    }[name]  # fmt: skip


COMMANDS = ["train", "score", "reproduce"]


@pytest.mark.parametrize("command", COMMANDS)
@pytest.mark.parametrize("workers", ["0", "-1", "two"])
def test_workers_must_be_a_positive_int(command, workers, tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main([*_command(command, tmp_path / "out"), "--workers", workers])
    assert exit_info.value.code == 2
    assert f"--workers: must be a positive int, got '{workers}'" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("command", COMMANDS)
def test_address_needs_the_ray_executor(command, tmp_path, capsys):
    assert main([*_command(command, tmp_path / "out"), "--address", "auto"]) == 2
    assert "--address needs --executor ray" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("command", COMMANDS)
def test_unknown_executor_is_refused(command, tmp_path, capsys):
    with pytest.raises(SystemExit):
        main([*_command(command, tmp_path / "out"), "--executor", "slurm"])
    assert "invalid choice: 'slurm'" in capsys.readouterr().err


def test_the_cli_offers_every_executor():
    assert EXECUTOR_CHOICES == EXECUTORS
