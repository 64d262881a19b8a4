"""Hostile third-party agents, written as a submitter would: a folder with one module."""

import textwrap
from pathlib import Path

import numpy as np

OBS = np.zeros(4, np.float32)
CARTPOLE = "timegen/CartPole-v1"

AGENT = """
class Agent:
    def reset(self, seed):
        pass

    def act(self, obs):
        return 0
"""
"""A plain agent that always pushes left; modules add ``make`` and what it does first."""


def agent_folder(tmp_path: Path, code: str, name: str = "hostile") -> Path:
    """``tmp_path/agent/<name>.py`` holding ``code`` (dedented) after :data:`AGENT`."""
    folder = tmp_path / "agent"
    folder.mkdir(exist_ok=True)
    (folder / f"{name}.py").write_text(AGENT + textwrap.dedent(code))
    return folder


def submission_file(folder: Path, entry: str, kwargs: str = "", name: str = "hostile",
                    checkpoints: str = '"100" = []', path: str = "agent",
                    file: str | None = None) -> Path:  # fmt: skip
    """``folder/<file or name>.toml``: a submission named ``name`` of the agent folder
    ``path`` (relative to it; :func:`agent_folder` makes ``agent``)."""
    toml = folder / f"{file or name}.toml"
    toml.write_text(
        f'name = "{name}"\nauthors = ["a stranger"]\nenv_id = "{CARTPOLE}"\n\n'
        f'[agent]\nentry_point = "{entry}"\npath = "{path}"\n{kwargs}\n'
        f"[checkpoints]\n{checkpoints}\n"
    )
    return toml


def board_with(tmp_path: Path, code: str, **options: str) -> Path:
    """A board folder whose one submission (``submissions/hostile.toml``) runs ``code``."""
    root = tmp_path / "board"
    (root / "submissions").mkdir(parents=True)
    agent_folder(root, code)
    submission_file(root / "submissions", "hostile:make", path="../agent", **options)
    return root
