"""Atomic file output: a reader never sees a partial file.

Everything flexsense writes goes to a temporary file in the destination folder first and
is renamed over the destination only once complete (``os.replace`` is atomic on POSIX and
Windows). If writing fails or is interrupted, the temporary file is removed and the
destination is left as it was. Files get the mode the umask allows (``0666 & ~umask``), as
``open()`` would give them, not the temporary file's private 0600. The commands check
every destination before they start (:func:`check_destination`): a folder named as the
file, a missing folder, a folder below a file or one that cannot be written is said in one
line before any work, and a write that fails on the way (a full or read-only file system)
is a :class:`flexsense.errors.DataError` naming the destination.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable
from pathlib import Path

from ..errors import DataError

__all__ = ["atomic_write_text", "atomic_write_bytes", "atomic_write_file", "check_destination",
           "current_umask"]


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
        os.chmod(tmp, 0o666 & ~current_umask())
        os.replace(tmp, dest)
    except OSError as exc:  # a full or read-only file system, on the way
        _remove(tmp)
        raise DataError(f"{dest}: cannot be written ({exc.strerror or exc})") from None
    except BaseException:
        _remove(tmp)
        raise


def current_umask() -> int:
    """The process's umask (reading it means setting it: it is put back at once).

    Returns
    -------
    int
    """
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def check_destination(path: str | os.PathLike[str]) -> None:
    """Refuse a destination that cannot take a file, before any work is done.

    Parameters
    ----------
    path : path-like

    Raises
    ------
    DataError
        ``path`` is a folder, its folder does not exist (or lies below a file), or cannot
        be written.
    """
    dest = Path(path)
    if dest.is_dir():
        raise DataError(f"{dest}: is a folder, expected a file name")
    folder = dest.parent if str(dest.parent) else Path(".")
    if not folder.is_dir():
        above = next((p for p in folder.parents if p.exists()), None)
        if folder.exists() or (above is not None and not above.is_dir()):
            raise DataError(f"{dest}: {str(above if not folder.exists() else folder)!r} is a "
                            f"file, not a folder")
        raise DataError(f"{dest}: the folder {str(folder)!r} does not exist")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise DataError(f"{dest}: the folder {str(folder)!r} cannot be written")


def _temporary(path: str | os.PathLike[str]) -> tuple[Path, str]:
    """The destination and a new, closed temporary file in its folder."""
    dest = Path(path)
    check_destination(dest)
    folder = dest.parent if str(dest.parent) else Path(".")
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
