"""Atomic file output: a reader never sees a partial file.

Everything flexsense writes goes to a temporary file in the destination folder first and
is renamed over the destination only once complete (``os.replace`` is atomic on POSIX and
Windows). If writing fails or is interrupted, the temporary file is removed and the
destination is left as it was.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import IO, Any

from ..errors import DataError

__all__ = ["atomic_write_text", "atomic_write_bytes"]


def atomic_write_text(path: str | os.PathLike[str], text: str) -> None:
    """Write ``text`` (UTF-8, ``\\n`` line ends) to ``path`` atomically: a temporary file
    in the same folder, renamed over ``path`` once complete.

    Parameters
    ----------
    path : path-like
    text : str

    Raises
    ------
    DataError
        If the destination folder does not exist or cannot be written.
    """
    _atomic(path, lambda f: f.write(text), binary=False)


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (temporary file + rename).

    Parameters
    ----------
    path : path-like
    data : bytes

    Raises
    ------
    DataError
        If the destination folder does not exist or cannot be written.
    """
    _atomic(path, lambda f: f.write(data), binary=True)


def _atomic(path: str | os.PathLike[str], write: Callable[[IO[Any]], object], binary: bool) -> None:
    dest = Path(path)
    folder = dest.parent if str(dest.parent) else Path(".")
    if not folder.is_dir():
        raise DataError(f"{dest}: the folder {str(folder)!r} does not exist")
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{dest.name}.", suffix=".part", dir=folder)
    except OSError as exc:
        raise DataError(f"{dest}: cannot write here ({exc.strerror})") from None
    try:
        with (os.fdopen(fd, "wb") if binary
              else os.fdopen(fd, "w", encoding="utf-8", newline="\n")) as f:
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
