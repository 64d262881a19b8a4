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


def submission_file(tmp_path: Path, entry: str, kwargs: str = "", name: str = "hostile",
                    checkpoints: str = '"100" = []') -> Path:  # fmt: skip
    """A submission of ``tmp_path/agent`` (:func:`agent_folder`) named ``name``."""
    path = tmp_path / f"{name}.toml"
    path.write_text(
        f'name = "{name}"\nauthors = ["a stranger"]\nenv_id = "{CARTPOLE}"\n\n'
        f'[agent]\nentry_point = "{entry}"\npath = "agent"\n{kwargs}\n'
        f"[checkpoints]\n{checkpoints}\n"
    )
    return path
