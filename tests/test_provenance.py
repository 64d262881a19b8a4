"""The source commit a long run records: the checkout's HEAD, marked when its code differs."""

from __future__ import annotations

import subprocess

import pytest

from timegen import provenance


def _git(*args: str) -> str:
    return subprocess.run(["git", "-C", str(provenance.SOURCE), *args], capture_output=True,
                          text=True, check=True).stdout.strip()  # fmt: skip


@pytest.fixture
def checkout():
    if not (provenance.SOURCE / ".git").exists():
        pytest.skip("timegen is not installed from a git checkout")


def test_the_commit_is_head_and_marked_only_when_the_code_differs(checkout):
    head = _git("rev-parse", "HEAD")
    code_changed = bool(_git("status", "--porcelain", "--untracked-files=no", "--",
                             *provenance.CODE))  # fmt: skip
    assert provenance.source_commit() == head + ("+modified" if code_changed else "")


def test_without_git_the_commit_is_unknown(monkeypatch):
    monkeypatch.setattr(provenance, "_git", lambda *args: None)
    assert provenance.source_commit() == "unknown"


def test_a_modified_code_file_marks_the_commit(monkeypatch):
    answers = {"rev-parse": "abc123", "status": " M timegen/metrics.py"}
    monkeypatch.setattr(provenance, "_git", lambda *args: answers[args[0]])
    assert provenance.source_commit() == "abc123+modified"
