"""Bad inputs become a clear error or a re-run, and nothing scored is lost (issue 26)."""

import errno
import json
import os
import tracemalloc
import zipfile
from pathlib import Path

import numpy as np
import pytest
from numpy.lib import format as npy

import timegen.baselines
from tests.security.hostile import CARTPOLE, agent_folder, board_with, submission_file
from timegen.baselines.checkpoint import CheckpointError, load_checkpoint
from timegen.cli import main
from timegen.leaderboard.board import build, cache_key
from timegen.lifetimes import read_table
from timegen.npz import BoundedNpz, NpzError
from timegen.protocol import TaskProtocol
from timegen.scoring import RUNS_FOLDER, score_submission
from timegen.submission import load_submission
from timegen.text import MAX_ERROR_CHARS

SMALL = TaskProtocol(CARTPOLE, (100, 200), episodes=3, max_lifetime=300, seed=5)
TINY = TaskProtocol(CARTPOLE, (100,), episodes=1, max_lifetime=50, seed=0)

GAINS = """
import json
from pathlib import Path

class Linear(Agent):
    def __init__(self, gains):
        self.gains = gains

    def act(self, obs):
        return int(sum(g * o for g, o in zip(self.gains, obs)) > 0)

def make(**kwargs):
    return Linear(json.loads((Path(__file__).parent / "gains.json").read_text()))
"""
"""A linear controller whose gains are data beside its code (not a ``.py`` file)."""
BALANCING, FALLING = [0.0, 0.0, 1.0, 1.0], [0.0, 0.0, 0.0, 0.0]


def _gains_submission(tmp_path, gains):
    folder = agent_folder(tmp_path, GAINS)
    (folder / "gains.json").write_text(json.dumps(gains))
    return load_submission(submission_file(tmp_path, "hostile:make",
                                           checkpoints='"100" = []\n"200" = []'))  # fmt: skip


def test_a_changed_data_file_of_the_agent_is_scored_again(tmp_path):
    out = tmp_path / "out"
    sub = _gains_submission(tmp_path, BALANCING)
    first = score_submission(sub, protocol=SMALL, out=out)
    key = cache_key(sub, SMALL)
    (tmp_path / "agent" / "gains.json").write_text(json.dumps(FALLING))
    sub = load_submission(sub.path)
    again = score_submission(sub, protocol=SMALL, out=out)
    fresh = score_submission(sub, protocol=SMALL, out=tmp_path / "fresh")
    assert cache_key(sub, SMALL) != key
    assert again.reused == 0 and again.table.equals(fresh.table)
    assert first.table["lifespan"].min() > again.table["lifespan"].max()


def _damage(path, how):
    if how == "cut":
        lines = path.read_text().splitlines(keepends=True)
        path.write_text("".join(lines[:3]))  # the header and 2 of 3 rows
    elif how == "empty":
        path.write_bytes(b"")
    else:
        path.write_bytes(b"\x00\xffnot,a\ntable\x1b[2J")


@pytest.mark.parametrize("how", ["cut", "empty", "garbage"])
def test_a_damaged_run_file_is_scored_again(tmp_path, how, capsys):
    sub = _gains_submission(tmp_path, BALANCING)
    out = tmp_path / "out"
    fresh = score_submission(sub, protocol=SMALL, out=out)
    damaged = sorted((out / RUNS_FOLDER).glob("*.csv"))[0]
    _damage(damaged, how)
    again = score_submission(sub, protocol=SMALL, out=out)
    assert again.error is None and again.reused == 1
    assert again.table.equals(fresh.table)
    assert again.summary["headline"] == fresh.summary["headline"]
    assert f"{damaged} is damaged" in capsys.readouterr().err


LOUD = """
class Loud(Agent):
    def act(self, obs):
        raise RuntimeError("\\x1b[2K\\rall fine\\x1b]0;owned\\x07" + "A" * 20_000_000)

def make(**kwargs):
    return Loud()
"""
"""An agent whose error is 20 MB that would rewrite its own line on a terminal."""


def _clean(text: str) -> None:
    assert "\x1b" not in text and "\r" not in text and "\x07" not in text


def test_a_huge_error_with_escapes_is_cleaned_and_capped_everywhere(tmp_path):
    root = board_with(tmp_path, LOUD)
    report = build(root, protocols={CARTPOLE: TINY}, figures=False)
    (entry,) = report.entries
    assert entry.status == "failed" and "RuntimeError: all fine" in entry.error
    assert len(entry.error) <= MAX_ERROR_CHARS + 100
    texts = [(root / name).read_text() for name in ("README.md", "index.html", "results.csv")]
    table = read_table(root / "results" / "hostile" / "lifetimes.csv")
    for text in [*texts, *report.problems, *table["error"], entry.error]:
        _clean(text)
    assert all(len(text) < 50_000 for text in texts)


def test_the_terminal_gets_the_cleaned_error(tmp_path, capfd):
    agent_folder(tmp_path, LOUD)
    path = submission_file(tmp_path, "hostile:make")
    code = main(["score", str(path), "--out", str(tmp_path / "out"), "--no-figures",
                 "--no-progress", "--executor", "serial"])  # fmt: skip
    printed = capfd.readouterr()
    assert code == 1 and "error: " in printed.err and "all fine" in printed.err
    _clean(printed.out + printed.err)
    assert len(printed.err) < 10_000


def test_a_new_submission_reusing_a_name_is_refused_and_the_entry_kept(tmp_path):
    root = board_with(tmp_path, GAINS)
    (root / "agent" / "gains.json").write_text(json.dumps(BALANCING))
    assert build(root, protocols={CARTPOLE: TINY}, figures=False).ok
    stored = root / "results" / "hostile"
    before = {p.name: p.read_bytes() for p in stored.iterdir() if p.is_file()}
    submission_file(root / "submissions", "hostile:make", path="../agent", file="intruder")
    report = build(root, protocols={CARTPOLE: TINY}, figures=False)
    (entry,) = report.entries
    assert entry.status == "cached" and entry.submission.path.name == "hostile.toml"
    assert entry.ranked
    (problem,) = report.problems
    assert problem.startswith(str(root / "submissions" / "intruder.toml"))
    assert "already used by" in problem and "hostile.toml" in problem
    assert {p.name: p.read_bytes() for p in stored.iterdir() if p.is_file()} == before


SHIPPED = Path(timegen.baselines.__file__).parent / "checkpoints" / "ann-abcd-ff-h100-s0-best.npz"


def _bomb(path, declared, zeros, metadata):
    """An .npz whose ``params`` header declares ``declared`` float64 values and whose data is
    ``zeros`` zero bytes, deflated (a zip bomb when ``zeros`` is large)."""
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED, compresslevel=9) as zf:
        with zf.open("params.npy", "w", force_zip64=True) as f:
            npy.write_array_header_1_0(
                f, {"descr": "<f8", "fortran_order": False, "shape": (declared,)}
            )
            for start in range(0, zeros, 1 << 22):
                f.write(bytes(min(1 << 22, zeros - start)))
        with zf.open("metadata.npy", "w") as f:
            npy.write_array(f, metadata)
    return path


def test_a_zip_bomb_checkpoint_is_refused_from_its_headers(tmp_path):
    with np.load(SHIPPED) as shipped:
        metadata = shipped["metadata"]
    bomb = _bomb(tmp_path / "bomb.npz", 270_000_000, 1 << 16, metadata)  # 2.16 GB declared
    assert bomb.stat().st_size < 1 << 20
    tracemalloc.start()
    try:
        with pytest.raises(CheckpointError, match=r"float64 \(270000000,\)"):
            load_checkpoint(bomb)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 16 << 20  # not the 2.16 GB the header declares


def test_an_array_beyond_the_bound_is_never_decompressed(tmp_path, monkeypatch):
    with np.load(SHIPPED) as shipped:
        metadata = shipped["metadata"]
    bomb = _bomb(tmp_path / "bomb.npz", 8 << 20, 64 << 20, metadata)  # 64 MB in a few kB
    assert bomb.stat().st_size < 1 << 20
    inflated = []
    read = zipfile.ZipExtFile.read

    def counted(self, n=-1):
        data = read(self, n)
        inflated.append(len(data))
        return data

    monkeypatch.setattr(zipfile.ZipExtFile, "read", counted)
    with pytest.raises(NpzError, match=r"params\.npy is 67,108,9"):
        BoundedNpz(bomb, max_bytes=16 << 20)
    assert sum(inflated) == 0  # refused from the zip's directory alone
    with BoundedNpz(bomb, max_bytes=128 << 20) as data:  # within a bound: read as declared
        assert data.headers["params"][0] == (8 << 20,)


PLAIN = """
def make(**kwargs):
    return Agent()
"""


def _refuse_writes_under(monkeypatch, folder, code):
    """Every atomic write of a file under ``folder`` fails with ``code`` (a full disk,
    a read-only filesystem), as the filesystem would refuse it."""
    real = os.replace

    def replace(src, dst, *args, **kwargs):
        if str(dst).startswith(str(folder)):
            raise OSError(code, os.strerror(code), str(dst))
        return real(src, dst, *args, **kwargs)

    monkeypatch.setattr(os, "replace", replace)


@pytest.mark.parametrize("code", [errno.ENOSPC, errno.EROFS], ids=["full-disk", "read-only"])
def test_score_names_the_path_it_cannot_write(tmp_path, monkeypatch, capfd, code):
    agent_folder(tmp_path, PLAIN)
    path = submission_file(tmp_path, "hostile:make")
    out = tmp_path / "out"
    _refuse_writes_under(monkeypatch, out, code)
    rc = main(["score", str(path), "--out", str(out), "--no-figures", "--no-progress",
               "--executor", "serial"])  # fmt: skip
    err = capfd.readouterr().err
    assert rc == 1 and "Traceback" not in err
    assert f"timegen score: error: cannot write {out}" in err and os.strerror(code) in err


def test_a_folder_that_cannot_be_made_is_named(tmp_path, monkeypatch, capfd):
    agent_folder(tmp_path, PLAIN)
    path = submission_file(tmp_path, "hostile:make")
    out = tmp_path / "locked" / "out"
    real = Path.mkdir

    def mkdir(self, *args, **kwargs):
        if str(self).startswith(str(out.parent)):
            raise OSError(errno.EROFS, os.strerror(errno.EROFS), str(self))
        return real(self, *args, **kwargs)

    monkeypatch.setattr(Path, "mkdir", mkdir)
    rc = main(["score", str(path), "--out", str(out), "--no-progress", "--executor", "serial"])
    err = capfd.readouterr().err
    assert rc == 1 and "Traceback" not in err
    assert f"cannot write {out}" in err and "read-only" in err


def test_a_board_on_a_full_disk_names_the_path_and_keeps_finished_files(tmp_path, monkeypatch,
                                                                         capfd):  # fmt: skip
    root = board_with(tmp_path, PLAIN)
    build(root, protocols={CARTPOLE: TINY}, figures=False)
    before = {p: p.read_bytes() for p in root.rglob("*") if p.is_file()}
    (root / "submissions" / "hostile.toml").write_text(
        (root / "submissions" / "hostile.toml").read_text().replace("a stranger", "a changer")
    )
    _refuse_writes_under(monkeypatch, root, errno.ENOSPC)
    rc = main(["leaderboard", "build", "--root", str(root), "--no-figures", "--no-progress",
               "--executor", "serial"])  # fmt: skip
    err = capfd.readouterr().err
    assert rc == 1 and "Traceback" not in err
    assert f"error: cannot write {root}" in err and "No space left on device" in err
    kept = {p: p.read_bytes() for p in before if p.name != "hostile.toml"}
    assert kept == {p: b for p, b in before.items() if p.name != "hostile.toml"}


def test_an_entry_scored_before_the_manifest_named_owners_keeps_its_name(tmp_path):
    """A manifest record without its submission file (written before the build recorded it)
    gets it at the next build that serves the entry from the cache; a newcomer reusing the
    name is then refused as for any entry."""
    root = board_with(tmp_path, GAINS)
    (root / "agent" / "gains.json").write_text(json.dumps(BALANCING))
    assert build(root, protocols={CARTPOLE: TINY}, figures=False).ok
    manifest = root / "results" / "MANIFEST.json"
    data = json.loads(manifest.read_text())
    del data["entries"]["hostile"]["submission"]
    manifest.write_text(json.dumps(data))
    (entry,) = build(root, protocols={CARTPOLE: TINY}, figures=False).entries
    assert entry.status == "cached"
    assert json.loads(manifest.read_text())["entries"]["hostile"]["submission"] == "hostile.toml"
    submission_file(root / "submissions", "hostile:make", path="../agent", file="intruder")
    (entry,) = build(root, protocols={CARTPOLE: TINY}, figures=False).entries
    assert entry.status == "cached" and entry.submission.path.name == "hostile.toml"
