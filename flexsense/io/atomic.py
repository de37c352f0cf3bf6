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

A destination that exists must be a regular file: a device, a FIFO or a socket is refused
(a rename over ``/dev/null`` would replace the device). A destination that is a symbolic
link is written where the link points, so the link stays a link. The temporary file is
named ``.NAME.flexsense-XXXXXXXX.part`` and held under an exclusive ``flock`` while it is
written: a process killed with ``kill -9`` leaves it behind, and :func:`remove_stale_parts`
removes exactly such files (that name, no live writer), never a user's own ``.part`` file.
"""

from __future__ import annotations

import os
import stat
import tempfile
from collections.abc import Callable, Iterable
from pathlib import Path
from types import ModuleType

from ..errors import DataError

fcntl: ModuleType | None
try:  # POSIX: a temporary file's writer holds a lock on it
    import fcntl
except ImportError:  # pragma: no cover - Windows: stale parts are left for the user
    fcntl = None

__all__ = ["atomic_write_text", "atomic_write_bytes", "atomic_write_file", "check_destination",
           "current_umask", "remove_stale_parts", "PART_MARK"]

#: What flexsense's temporary files carry in their name (``.NAME.flexsense-XXXXXXXX.part``).
PART_MARK = ".flexsense-"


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
    dest, tmp, fd = _temporary(path)
    try:
        write(tmp)
        os.fsync(fd)  # the writer's data, through the held descriptor of the same file
        os.chmod(tmp, 0o666 & ~current_umask())
        os.replace(tmp, dest)
    except OSError as exc:  # a full or read-only file system, on the way
        _remove(tmp)
        raise DataError(f"{path}: cannot be written ({exc.strerror or exc})") from None
    except BaseException:
        _remove(tmp)
        raise
    finally:
        os.close(fd)  # releases the lock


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
        ``path`` is a folder or another file that is not a regular one (a device, a FIFO,
        a socket), its folder does not exist (or lies below a file), or cannot be written.
    """
    dest = Path(path)
    if dest.is_symlink():  # written where it points
        dest = Path(os.path.realpath(dest))
    if dest.is_dir():
        raise DataError(f"{dest}: is a folder, expected a file name")
    kind = _special_kind(dest)
    if kind:
        raise DataError(f"{dest}: is {kind}, expected a regular file or a new path")
    folder = dest.parent if str(dest.parent) else Path(".")
    if not folder.is_dir():
        above = next((p for p in folder.parents if p.exists()), None)
        if folder.exists() or (above is not None and not above.is_dir()):
            raise DataError(f"{dest}: {str(above if not folder.exists() else folder)!r} is a "
                            f"file, not a folder")
        raise DataError(f"{dest}: the folder {str(folder)!r} does not exist")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise DataError(f"{dest}: the folder {str(folder)!r} cannot be written")


def remove_stale_parts(folder: str | os.PathLike[str],
                       names: Iterable[str] | None = None) -> list[Path]:
    """Remove the temporary files that interrupted flexsense writes left in ``folder``:
    only files of flexsense's naming whose writer is gone (their lock can be taken).

    Parameters
    ----------
    folder : path-like
    names : iterable of str, optional
        Only the temporary files of these destinations (file names in ``folder``); default
        every one.

    Returns
    -------
    list of Path
        The files removed (empty where file locks are not available).
    """
    if fcntl is None:
        return []
    heads = tuple(f".{n}{PART_MARK}" for n in names) if names is not None else None
    try:
        entries = sorted(os.scandir(folder), key=lambda e: e.name)
    except OSError:
        return []
    ours = [Path(e.path) for e in entries
            if e.name.startswith(".") and e.name.endswith(".part") and PART_MARK in e.name
            and (heads is None or e.name.startswith(heads))]
    removed: list[Path] = []
    for part in ours:
        try:
            fd = os.open(part, os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK)
        except OSError:
            continue
        try:
            if not stat.S_ISREG(os.fstat(fd).st_mode):
                continue
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)  # a live writer holds it
            os.unlink(part)
            removed.append(part)
        except OSError:
            continue
        finally:
            os.close(fd)
    return removed


def _special_kind(path: Path) -> str:
    """What an existing file that is not a regular file is ("" for a regular file, a
    folder or a new path); a link is followed."""
    try:
        mode = path.stat().st_mode
    except OSError:
        return ""
    kinds = ((stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
             (stat.S_ISFIFO, "a FIFO"), (stat.S_ISSOCK, "a socket"))
    return next((what for test, what in kinds if test(mode)), "")


def _temporary(path: str | os.PathLike[str]) -> tuple[Path, str, int]:
    """The destination (a link resolved), a new temporary file in its folder and an open
    descriptor of that file holding its lock."""
    check_destination(path)
    dest = Path(os.path.realpath(path))
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{dest.name}{PART_MARK}", suffix=".part",
                                   dir=dest.parent)
    except OSError as exc:
        raise DataError(f"{path}: cannot write here ({exc.strerror})") from None
    if fcntl is not None:
        fcntl.flock(fd, fcntl.LOCK_EX)  # new and private: taken at once
    return dest, tmp, fd


def _remove(tmp: str) -> None:
    try:
        os.unlink(tmp)
    except FileNotFoundError:
        pass
