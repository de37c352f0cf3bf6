"""Atomic file output: a reader never sees a partial file.

Everything flexsense writes goes to a temporary file in the destination folder first and
is renamed over the destination only once complete (``os.replace`` is atomic on POSIX and
Windows). If writing fails or is interrupted, the temporary file is removed and the
destination is left as it was.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import IO, Callable

from ..errors import DataError

__all__ = ["atomic_write_text", "atomic_write_bytes"]


def atomic_write_text(path: str | os.PathLike, write: Callable[[IO[str]], object]) -> None:
    """Call ``write(f)`` on a temporary text file, then rename it to ``path``.

    Raises
    ------
    DataError
        If the destination folder does not exist or cannot be written.
    """
    _atomic(path, write, binary=False)


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (temporary file + rename)."""
    _atomic(path, lambda f: f.write(data), binary=True)


def _atomic(path: str | os.PathLike, write: Callable[[IO], object], binary: bool) -> None:
    dest = Path(path)
    folder = dest.parent if str(dest.parent) else Path(".")
    if not folder.is_dir():
        raise DataError(f"{dest}: the folder {str(folder)!r} does not exist")
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{dest.name}.", suffix=".part", dir=folder)
    except OSError as exc:
        raise DataError(f"{dest}: cannot write here ({exc.strerror})") from None
    try:
        mode = {"mode": "wb"} if binary else {"mode": "w", "encoding": "utf-8", "newline": "\n"}
        with os.fdopen(fd, **mode) as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, dest)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
