"""Reading ``.npz`` files whose sizes are checked before anything is decompressed.

``np.load`` decompresses an array whole before the caller sees its shape, so a 2 MB
*zip bomb* (an array of zeros that deflates a thousandfold) takes gigabytes of memory before
any check can refuse it. :class:`BoundedNpz` reads the sizes first: each member's
uncompressed size from the zip's directory, each array's dtype and shape from its ``.npy``
header (the first bytes of the member), and refuses what exceeds its bound with a clear
error (:class:`NpzError`); reading an array then allocates only what its header declared
(``zipfile`` never returns more bytes than the directory declares). No pickle is ever read.
"""

from __future__ import annotations

import math
import zipfile
from collections.abc import Callable
from pathlib import Path
from typing import IO, Any

import numpy as np
from numpy.lib import format as npy

MAX_ARRAY_BYTES = 256 << 20
"""The largest array read (a reference checkpoint's θ is a few hundred kB)."""
_HEADERS: dict[tuple[int, int], Callable[[IO[bytes]], tuple[Any, bool, np.dtype]]] = {
    (1, 0): npy.read_array_header_1_0,
    (2, 0): npy.read_array_header_2_0,
}


class NpzError(ValueError):
    """An ``.npz`` file is malformed, or an array in it exceeds its bound."""


class BoundedNpz:
    """An ``.npz`` file opened with every array's ``(shape, dtype)`` read from its header
    (:attr:`headers`, by name without ``.npy``); :meth:`read` reads one array within a bound.

    Raises :class:`NpzError` (naming the file) when the file is not a zip of ``.npy`` arrays,
    an array holds objects, or a member is larger than ``max_bytes`` uncompressed.
    """

    def __init__(self, path: str | Path, max_bytes: int = MAX_ARRAY_BYTES) -> None:
        self.path = Path(path)
        try:
            self._zip = zipfile.ZipFile(self.path)
        except (zipfile.BadZipFile, OSError) as exc:
            raise NpzError(f"{self.path}: not a readable .npz file: {exc}") from None
        try:
            self.headers = {name: self._header(info, max_bytes) for name, info in self._members()}
        except BaseException:
            self._zip.close()
            raise

    def _members(self) -> list[tuple[str, zipfile.ZipInfo]]:
        return [(i.filename.removesuffix(".npy"), i) for i in self._zip.infolist()]

    def _header(self, info: zipfile.ZipInfo, max_bytes: int) -> tuple[tuple[int, ...], np.dtype]:
        if info.file_size > max_bytes + 4096:  # an .npy header is at most a few kB
            raise NpzError(f"{self.path}: {info.filename} is {info.file_size:,} bytes "
                           f"uncompressed; at most {max_bytes:,} are read")  # fmt: skip
        try:
            with self._zip.open(info) as member:
                version = npy.read_magic(member)
                if version not in _HEADERS:
                    raise NpzError(f"{self.path}: {info.filename}: .npy version {version}")
                shape, _, dtype = _HEADERS[version](member)
        except (ValueError, EOFError, zipfile.BadZipFile, OSError) as exc:
            if isinstance(exc, NpzError):
                raise
            raise NpzError(f"{self.path}: {info.filename} is not an .npy array: {exc}") from None
        if dtype.hasobject:
            raise NpzError(f"{self.path}: {info.filename} holds Python objects (pickle)")
        nbytes = math.prod(shape) * dtype.itemsize
        if nbytes > max_bytes or nbytes > info.file_size:
            raise NpzError(f"{self.path}: {info.filename} declares {dtype} {shape} "
                           f"({nbytes:,} bytes) in {info.file_size:,} bytes; at most "
                           f"{max_bytes:,} are read")  # fmt: skip
        return tuple(shape), dtype

    def read(self, name: str, max_bytes: int = MAX_ARRAY_BYTES) -> np.ndarray:
        """The array ``name``, when its header declares at most ``max_bytes``."""
        shape, dtype = self.headers[name]
        nbytes = math.prod(shape) * dtype.itemsize
        if nbytes > max_bytes:
            raise NpzError(f"{self.path}: {name} is {dtype} {shape} ({nbytes:,} bytes); at most "
                           f"{max_bytes:,} are read")  # fmt: skip
        info = dict(self._members())[name]
        try:
            with self._zip.open(info) as member:
                return npy.read_array(member, allow_pickle=False)
        except (ValueError, EOFError, zipfile.BadZipFile, OSError) as exc:
            raise NpzError(f"{self.path}: {name} cannot be read (truncated?): {exc}") from None

    def close(self) -> None:
        """Close the file."""
        self._zip.close()

    def __enter__(self) -> BoundedNpz:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


__all__ = ["MAX_ARRAY_BYTES", "BoundedNpz", "NpzError"]
