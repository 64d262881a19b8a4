"""The ``envs`` command: the table, what each id needs, and ``--check``."""

from __future__ import annotations

import importlib.util

import pytest

from timegen.cli import main
from timegen.commands import envs
from timegen.tasks import TASKS, get_task


def test_the_table_lists_every_id_in_under_100_columns():
    table = envs.format_table()
    assert all(f"\n{task_id} " in f"\n{table}" for task_id in TASKS)
    assert max(len(line) for line in table.splitlines()) < 100


def test_an_id_shows_its_real_requirement():
    assert envs.needs(get_task("timegen/CartPole-v1")) == "-"
    assert envs.needs(get_task("timegen/Ant-v5")) == "mujoco"
    assert envs.needs(get_task("timegen/PointMaze_UMaze-v3")) == "timegen[robotics]"


def test_a_missing_module_is_shown_as_not_installed_with_the_fix(monkeypatch):
    real = importlib.util.find_spec
    monkeypatch.setattr(
        importlib.util, "find_spec",
        lambda name, *a: None if name == "gymnasium_robotics" else real(name, *a),
    )  # fmt: skip
    assert envs.missing_modules(get_task("timegen/AntMaze_UMaze-v5")) == ["gymnasium_robotics"]
    assert envs.missing_modules(get_task("timegen/Ant-v5")) == []
    table = envs.format_table()
    row = next(line for line in table.splitlines() if line.startswith("timegen/AntMaze"))
    assert row.split()[-1] == "no"
    assert 'pip install "timegen[robotics]"' in table


def test_check_fails_when_an_id_without_an_extra_is_not_installed(monkeypatch, capsys):
    real = importlib.util.find_spec
    monkeypatch.setattr(
        importlib.util, "find_spec", lambda name, *a: None if name == "mujoco" else real(name, *a)
    )
    problems = envs.check_all()
    assert "timegen/Ant-v5: not installed (missing mujoco)" in problems
    assert not any(p.startswith("timegen/CartPole-v1") for p in problems)


def test_check_task_reports_why_an_id_cannot_be_stepped(monkeypatch):
    import gymnasium as gym

    def broken(*args, **kwargs):
        raise ImportError("No module named 'imageio'")

    monkeypatch.setattr(gym, "make", broken)
    assert envs.check_task(get_task("timegen/Hopper-v5")) == (
        "ImportError: No module named 'imageio'"
    )


@pytest.mark.parametrize("task_id", ["timegen/CartPole-v1", "timegen/CartPole-LongPole-v1"])
def test_check_task_makes_and_steps_an_id(task_id):
    assert envs.check_task(get_task(task_id)) is None


def test_envs_check_exits_0_on_this_installation(capsys):
    assert main(["envs", "--check"]) == 0
    assert f"checked {len(TASKS)} installed ids: 0 problem(s)" in capsys.readouterr().out
