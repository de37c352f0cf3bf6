"""A batch run's output folder: kept off the run's inputs, locked for one run at a time,
and cleared of the temporary files a killed run left behind (issue 17).
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator
from pathlib import Path
from types import ModuleType

from ..errors import ConfigError
from ..io.atomic import current_umask
from ..plant import PRESETS
from .jobs import Job

fcntl: ModuleType | None
try:  # POSIX: the output folder's lock
    import fcntl
except ImportError:  # pragma: no cover - Windows
    fcntl = None

__all__ = ["refuse_outputs_on_inputs", "locked", "remove_stale_parts", "LOCK_NAME"]


#: Outputs a job may write, by suffix (:func:`flexsense.pipeline.jobs.run_job`), and the
#: run's own files.
_JOB_SUFFIXES = ("json", "estimate.csv", "plant.toml")
_RUN_FILES = ("summary.csv", "summary.json")
LOCK_NAME = ".flexsense-batch.lock"


def refuse_outputs_on_inputs(jobs: list[Job], folder: Path) -> None:
    """No output may land on an input (a log called ``a.estimate.csv`` in ``--out`` would
    be overwritten by job ``a``): checked by real path before any work.

    Parameters
    ----------
    jobs : list of Job
    folder : Path
        The run's ``--out``.

    Raises
    ------
    ConfigError
        Naming the input and the output.
    """
    inputs = {os.path.realpath(p): p for j in jobs for p in (j.log, j.plant)
              if p not in PRESETS}
    outputs = [folder / f"{j.name}.{sfx}" for j in jobs for sfx in _JOB_SUFFIXES]
    for path in outputs + [folder / nm for nm in _RUN_FILES]:
        hit = inputs.get(os.path.realpath(path))
        if hit is not None:
            raise ConfigError(f"{hit}: an input of the batch is also one of its outputs "
                              f"({path}); write to another --out or rename the input")


@contextlib.contextmanager
def locked(folder: Path) -> Iterator[None]:
    """An exclusive lock on ``folder`` for the run: a second run on it refuses at once.

    Parameters
    ----------
    folder : Path

    Yields
    ------
    None

    Raises
    ------
    ConfigError
        Another process holds it (its pid said).
    """
    if fcntl is None:  # not POSIX: no lock (said in the docs)
        yield
        return
    fd = os.open(folder / LOCK_NAME, os.O_RDWR | os.O_CREAT, 0o666 & ~current_umask())
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            holder = os.pread(fd, 32, 0).decode(errors="replace").strip() or "another process"
            raise ConfigError(f"--out {folder}: another flexsense batch (pid {holder}) is "
                              f"writing there; wait for it to finish or choose another "
                              f"folder") from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, str(os.getpid()).encode(), 0)
        try:
            yield
        finally:  # removed while still held: a run that finished leaves no lock file
            with contextlib.suppress(OSError):
                os.unlink(folder / LOCK_NAME)
    finally:
        os.close(fd)  # releases the lock


def remove_stale_parts(folder: Path) -> None:
    """Temporary files of an earlier run that was killed (kill -9) before it renamed
    them: under the lock no one else is writing them.

    Parameters
    ----------
    folder : Path
    """
    for part in folder.glob(".*.part"):
        try:
            part.unlink()
        except OSError:
            pass
