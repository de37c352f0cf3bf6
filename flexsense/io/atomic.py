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

from ..errors import DataError

__all__ = ["atomic_write_text", "atomic_write_bytes", "atomic_write_file"]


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
    atomic_write_bytes(path, text.encode("utf-8"))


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
    atomic_write_file(path, lambda tmp: Path(tmp).write_bytes(data))


def atomic_write_file(path: str | os.PathLike[str], write: Callable[[str], object]) -> None:
    """Call ``write(tmp)`` with the path of a new temporary file beside ``path`` (a writer
    that opens files itself, such as pyarrow's), flush it to disk, rename it to ``path``.

    Parameters
    ----------
    path : path-like
    write : callable
        Writes the whole file at the path it is given.

    Raises
    ------
    DataError
        If the destination folder does not exist or cannot be written.
    """
    dest, tmp = _temporary(path)
    try:
        write(tmp)
        fd = os.open(tmp, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, dest)
    except BaseException:
        _remove(tmp)
        raise


def _temporary(path: str | os.PathLike[str]) -> tuple[Path, str]:
    """The destination and a new, closed temporary file in its folder."""
    dest = Path(path)
    folder = dest.parent if str(dest.parent) else Path(".")
    if not folder.is_dir():
        raise DataError(f"{dest}: the folder {str(folder)!r} does not exist")
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{dest.name}.", suffix=".part", dir=folder)
    except OSError as exc:
        raise DataError(f"{dest}: cannot write here ({exc.strerror})") from None
    os.close(fd)
    return dest, tmp


def _remove(tmp: str) -> None:
    try:
        os.unlink(tmp)
    except FileNotFoundError:
        pass
