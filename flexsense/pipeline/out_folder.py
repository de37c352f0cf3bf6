"""A batch run's output folder: kept off the run's inputs and locked for one run at a
time (the temporary files a killed run left behind are cleared under the lock with
:func:`flexsense.io.atomic.remove_stale_parts`).
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator, Sequence
from pathlib import Path
from types import ModuleType

from ..errors import ConfigError
from ..io.atomic import current_umask
from ..io.guard import refuse_outputs_on_inputs as guard_outputs
from ..plant import PRESETS
from .jobs import Job

fcntl: ModuleType | None
try:  # POSIX: the output folder's lock
    import fcntl
except ImportError:  # pragma: no cover - Windows
    fcntl = None

__all__ = ["refuse_outputs_on_inputs", "locked", "LOCK_NAME"]


#: Outputs a job may write, by suffix (:func:`flexsense.pipeline.jobs.run_job`), and the
#: run's own files.
_JOB_SUFFIXES = ("json", "estimate.csv", "plant.toml")
_RUN_FILES = ("summary.csv", "summary.json")
LOCK_NAME = ".flexsense-batch.lock"


def refuse_outputs_on_inputs(jobs: list[Job], folder: Path,
                             inputs: Sequence[str] = ()) -> None:
    """No output may land on an input (a log called ``a.estimate.csv`` in ``--out`` would
    be overwritten by job ``a``; a jobs file kept as ``summary.json`` by the run):
    :func:`flexsense.io.guard.refuse_outputs_on_inputs` before any work.

    Parameters
    ----------
    jobs : list of Job
    folder : Path
        The run's ``--out``.
    inputs : sequence of str, optional
        Files the run reads besides the jobs' logs, plants and joins (the jobs file).

    Raises
    ------
    DataError
        Naming the input and the output, or an output that cannot take a file.
    """
    read = [p for j in jobs for p in (j.log, j.plant, j.join.path if j.join else None)
            if p is not None and p not in PRESETS]
    outputs: dict[str, Path | None] = {
        f"{name} in --out": folder / name
        for name in [f"{j.name}.{sfx}" for j in jobs for sfx in _JOB_SUFFIXES] + list(_RUN_FILES)}
    guard_outputs(outputs, [*read, *inputs], check=folder.is_dir())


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


