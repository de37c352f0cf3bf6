"""The output guard: an output never replaces an input, a device or a folder.

Every command names what it will write (``--out``, ``--plot``, the files of an output
folder) and what it reads (the plant file, the logs, ``--join``, ``--reference``,
``--signal``, a jobs file). Before any work, :func:`refuse_outputs_on_inputs` checks each
destination (:func:`flexsense.io.atomic.check_destination`: a regular file or a new path
in a folder that can be written) and compares it with every input and every other output,
as files: by real path (symbolic links resolved) and, for files that exist, by device and
inode (a hard link to an input is the input). Names that are not files (a preset such as
``table1``, a signal kind such as ``multisine``) are no inputs to compare.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Mapping
from pathlib import Path

from ..errors import DataError
from .atomic import check_destination

__all__ = ["refuse_outputs_on_inputs"]

PathLike = str | os.PathLike[str]


def _identity(path: PathLike) -> tuple[str, tuple[int, int] | None]:
    """A file's real path and, when it exists, its device and inode."""
    try:
        st = os.stat(path)
        inode: tuple[int, int] | None = (st.st_dev, st.st_ino)
    except OSError:
        inode = None
    return os.path.realpath(path), inode


def refuse_outputs_on_inputs(outputs: Mapping[str, PathLike | None],
                             inputs: Iterable[PathLike | None], *,
                             check: bool = True) -> None:
    """Refuse, before any work, an output that would replace an input or another output,
    or a destination that cannot take a file.

    Parameters
    ----------
    outputs : mapping of str to path-like or None
        What is written, by the name the user knows it by (``"--out"``, ``"--plot"``,
        ``"summary.json in --out"``); None entries are skipped.
    inputs : iterable of path-like or None
        Every file the command reads; None entries and names that are no existing files
        are skipped.
    check : bool, optional
        Also check each destination with :func:`~flexsense.io.atomic.check_destination`
        (default True; False for the files of an output folder still to be made).

    Raises
    ------
    DataError
        Naming the output and the input (or the two outputs) that are one file, or the
        destination that cannot take a file.
    """
    read = [(p, _identity(p)) for p in inputs if p is not None and Path(p).exists()]
    seen: list[tuple[str, PathLike, tuple[str, tuple[int, int] | None]]] = []
    for label, path in outputs.items():
        if path is None:
            continue
        if check:
            check_destination(path)
        ident = _identity(path)
        for name, other in read:
            if _same(ident, other):
                raise DataError(f"{path}: {label} is one of the command's inputs ({name}); "
                                f"write elsewhere (it would be lost)")
        for first, first_path, other in seen:
            if _same(ident, other):
                raise DataError(f"{path}: {label} and {first} name the same file "
                                f"({first_path}); give each output its own path")
        seen.append((label, path, ident))


def _same(a: tuple[str, tuple[int, int] | None], b: tuple[str, tuple[int, int] | None]) -> bool:
    return a[0] == b[0] or (a[1] is not None and a[1] == b[1])
