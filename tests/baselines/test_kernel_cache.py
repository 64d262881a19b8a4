"""The kernels' numba cache is dropped when any kernel source changes."""

from pathlib import Path

from timegen.baselines.kernels.cache import STAMP, drop_stale_cache, source_hash


def _package(tmp_path: Path) -> Path:
    (tmp_path / "a.py").write_text("x = 1\n")
    (tmp_path / "b.py").write_text("y = 2\n")
    cache = tmp_path / "__pycache__"
    cache.mkdir()
    for name in ("b._f-3.py311.nbi", "b._f-3.py311.1.nbc", "a.cpython-311.pyc"):
        (cache / name).write_text("cached")
    return tmp_path


def _numba_files(folder: Path) -> list[str]:
    return sorted(p.name for p in (folder / "__pycache__").glob("*.nb?"))


def test_a_cache_without_stamp_is_dropped_once(tmp_path, monkeypatch):
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    folder = _package(tmp_path)
    assert drop_stale_cache(folder)
    assert _numba_files(folder) == []
    assert (folder / "__pycache__" / "a.cpython-311.pyc").exists()  # not numba's
    assert (folder / "__pycache__" / STAMP).read_text() == source_hash(folder)
    (folder / "__pycache__" / "b._f-3.py311.nbi").write_text("rebuilt")
    assert not drop_stale_cache(folder)
    assert _numba_files(folder) == ["b._f-3.py311.nbi"]


def test_editing_another_module_drops_every_cached_kernel(tmp_path, monkeypatch):
    """The case numba misses: b's kernels inline a's code, and only a.py changed."""
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    folder = _package(tmp_path)
    drop_stale_cache(folder)
    (folder / "__pycache__" / "b._f-3.py311.nbi").write_text("rebuilt")
    (folder / "a.py").write_text("x = 3\n")
    assert drop_stale_cache(folder)
    assert _numba_files(folder) == []


def test_a_cache_elsewhere_is_left_alone(tmp_path, monkeypatch):
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "elsewhere"))
    folder = _package(tmp_path)
    assert not drop_stale_cache(folder)
    assert len(_numba_files(folder)) == 2
