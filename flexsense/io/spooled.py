"""Logs longer than memory: a log file streamed once onto a temporary row store.

:func:`open_log` is :func:`.read_log` for logs of any length. A file of about
:data:`flexsense.dsp.SPILL_ROWS` rows (2^20) or less, and any joined or resampled log, is
read whole by :func:`.read_log` (a :class:`.Log` in memory). A longer file is parsed block
by block (pyarrow's streaming CSV reader, or Parquet row batches), validated on the way
with the checks and messages of :func:`.read_log` (finite numbers, increasing time, and —
once the whole time column has been seen — the sample count and the 1 % jitter bound) and
stored as float64 rows on an anonymous temporary file (:class:`flexsense.dsp.RowStore`):
a :class:`SpooledLog`. Slicing it (``spooled[a:b]``) gives :class:`.Log` chunks, which is
all the long-log paths (identification of the actuator, the Kalman filter and the smoother,
the estimate writer) need; their memory is that of a chunk, whatever the log's length.

Joining and resampling stay whole-file operations (their interpolation sees both files
at once): a joined or resampled day-long log needs its columns in memory.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType, TracebackType
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from ..dsp import DEFAULT_CHUNK, RowStore, chunked
from .log import JITTER_ADVICE, MISSING_ADVICE, SENSOR_COLUMN, ColumnPlan, CurrentTiming, Log, read_log
from .merge import JoinSpec, ResampleSpec, check_increasing
from .sampling import check_jitter, check_sample_count
from .tables import file_format, iter_columns

__all__ = ["SpooledLog", "LogSource", "open_log", "BYTES_PER_ROW"]

#: Text bytes per row below which a file counts as short (read whole): a short log has at
#: most about :data:`flexsense.dsp.SPILL_ROWS` rows. Gzip text counts a quarter of this.
BYTES_PER_ROW = 64
_FIRST_ROW = 2  # file row of the first data row (one header row)


@dataclass(frozen=True)
class SpooledLog:
    """A log on a temporary row store, read by row ranges (see the module notes).

    Slicing gives a :class:`.Log` in memory: ``spooled[a:b]``. The attributes are those of
    a :class:`.Log` that do not hold samples.

    Attributes
    ----------
    store : RowStore
        Rows of ``names``.
    names : tuple of str
        The store's columns: time, current, position, velocity (when logged), sensors,
        truth.
    source : str
    columns : tuple of str
        Every column of the file, in file order.
    start, end : float
        First and last time [s].
    current_timing : {"held", "sampled"}
    added_inertia : float
    preparation : mapping
        Always empty (a joined or resampled log is read whole).
    """

    store: RowStore = field(repr=False)
    names: tuple[str, ...]
    source: str
    columns: tuple[str, ...]
    start: float
    end: float
    current_timing: CurrentTiming = "held"
    added_inertia: float = 0.0
    preparation: Mapping[str, Any] = field(default_factory=lambda: MappingProxyType({}),
                                           compare=False)

    @property
    def n_samples(self) -> int:
        """Number of samples N (the store's rows)."""
        return self.store.n_rows

    @property
    def dt(self) -> float:
        """Mean sample interval [s] over the whole log, as :attr:`.Log.dt`."""
        return (self.end - self.start) / (self.n_samples - 1)

    @property
    def input(self) -> str:
        """As :attr:`.Log.input`: the store's second column, ``current`` or ``torque``."""
        return self.names[1]

    @property
    def fs(self) -> float:
        """Sampling rate [Hz]: (N − 1) / duration, as :attr:`.Log.fs`."""
        return (self.n_samples - 1) / (self.end - self.start)

    @property
    def has_velocity(self) -> bool:
        """Whether the log has a velocity column."""
        return "velocity" in self.names

    @property
    def has_motor_encoder(self) -> bool:
        """Whether the log has a ``position`` column (an encoder on the motor)."""
        return "position" in self.names

    @property
    def truth_names(self) -> tuple[str, ...]:
        """The ``true_*`` columns stored."""
        return tuple(nm for nm in self.names if nm.startswith("true_"))

    @property
    def sensor_names(self) -> tuple[str, ...]:
        """The sensor columns stored (``shaft_torque_i``, ``position_i``, ``load_torque_i``)."""
        return tuple(nm for nm in self.names if SENSOR_COLUMN.match(nm))

    def __getitem__(self, rows: slice) -> Log:
        """Rows ``[a, b)`` as a :class:`.Log` in memory (``spooled[a:b]``, truth included)."""
        if not isinstance(rows, slice) or rows.step not in (None, 1):
            raise TypeError(f"a log is indexed by a contiguous slice of rows, found {rows!r}")
        a, b, _ = rows.indices(self.n_samples)
        return _log_of(self.store.read(a, b), self.names, source=self.source,
                       columns=self.columns, current_timing=self.current_timing,
                       added_inertia=self.added_inertia)

    def close(self) -> None:
        """Remove the temporary file."""
        self.store.close()

    def __enter__(self) -> SpooledLog:
        return self

    def __exit__(self, kind: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()


def _log_of(rows: np.ndarray, names: tuple[str, ...], **meta: Any) -> Log:
    """A :class:`.Log` of stored rows whose columns are ``names`` (the input second)."""
    col = {nm: np.ascontiguousarray(rows[:, j]) for j, nm in enumerate(names)}
    return Log(time=col["time"], current=col[names[1]], position=col.get("position"),
               velocity=col.get("velocity"), input=names[1],
               truth=MappingProxyType({nm: v for nm, v in col.items() if nm.startswith("true_")}),
               sensors=MappingProxyType({nm: v for nm, v in col.items()
                                         if SENSOR_COLUMN.match(nm)}), **meta)


#: What the long-log paths accept: a log in memory or spooled to disk.
LogSource = Log | SpooledLog


def _short(path: Path) -> bool:
    """Whether the file holds about :data:`flexsense.dsp.SPILL_ROWS` rows or fewer (then it
    is read whole)."""
    limit = chunked.SPILL_ROWS
    try:
        if file_format(path) == "parquet":
            return bool(pq.ParquetFile(path).metadata.num_rows <= limit)
        per_row = BYTES_PER_ROW // 4 if file_format(path) == "csv.gz" else BYTES_PER_ROW
        return os.path.getsize(path) <= limit * per_row
    except (OSError, pa.ArrowException):
        return True  # read_log names what is wrong with the file


def open_log(path: str | os.PathLike[str], *, columns: Mapping[str, str] | None = None,
             units: Mapping[str, str] | None = None, truth: bool = False,
             join: JoinSpec | None = None, resample: ResampleSpec | None = None) -> LogSource:
    """Read a log of any length: whole when short, else spooled to a temporary file.

    Parameters
    ----------
    path : path-like
    columns, units, truth, join, resample
        As :func:`.read_log`.

    Returns
    -------
    Log or SpooledLog
        A :class:`.Log` for a short, joined or resampled file; a :class:`SpooledLog`
        (close it, or use it as a context manager) for a long one.

    Raises
    ------
    DataError
        As :func:`.read_log`: one line naming the file, the row or column, what was
        expected and found.

    Examples
    --------
    >>> import os, tempfile
    >>> import numpy as np
    >>> from flexsense.io import Log, open_log, write_log
    >>> tmp = tempfile.TemporaryDirectory()
    >>> path = os.path.join(tmp.name, "run.csv")
    >>> t = np.arange(5000) * 1e-3
    >>> write_log(path, Log(t, np.zeros_like(t), np.sin(t)))
    >>> log = open_log(path)  # short: read whole, as read_log does
    >>> log.n_samples, type(log).__name__, log[1000:1003].n_samples
    (5000, 'Log', 3)
    >>> tmp.cleanup()
    """
    path = Path(path)
    if join is not None or resample is not None or _short(path):
        return read_log(path, columns=columns, units=units, truth=truth, join=join,
                        resample=resample)
    return _spool(path, ColumnPlan.of(columns, units, truth))


def _spool(path: Path, plan: ColumnPlan) -> LogSource:
    source = str(path)
    names, blocks = iter_columns(path, plan.required, plan.wanted, rows=DEFAULT_CHUNK,
                                 missing_hint=MISSING_ADVICE)
    order: list[str] | None = None
    held: list[np.ndarray] = []
    store: RowStore | None = None
    n = 0
    first = last = math.nan
    lo = (math.inf, 0)   # smallest and largest interval, with the file row where they end
    hi = (-math.inf, 0)
    try:
        for data in blocks:
            cols = plan.canonical(data)
            plan.check_encoders(cols, source, _FIRST_ROW + n)
            if order is None:
                plan.check_encoder(source, list(cols), names, MISSING_ADVICE)
                kind = "current" if "current" in cols else "torque"
                order = [c for c in ("time", kind, "position", "velocity") if c in cols]
                order += sorted(nm for nm in cols if SENSOR_COLUMN.match(nm))
                order += sorted(nm for nm in cols if nm.startswith("true_"))
                first = float(cols["time"][0])
            t = cols["time"]
            joined = t if n == 0 else np.concatenate(([last], t))
            row0 = _FIRST_ROW + n - (n > 0)
            check_increasing(joined, source, row0)
            if joined.size > 1:
                d = np.diff(joined)
                k_lo, k_hi = int(np.argmin(d)), int(np.argmax(d))
                if d[k_lo] < lo[0]:
                    lo = (float(d[k_lo]), row0 + k_lo + 1)
                if d[k_hi] > hi[0]:
                    hi = (float(d[k_hi]), row0 + k_hi + 1)
            last = float(t[-1])
            rows = np.column_stack([cols[nm] for nm in order])
            if store is None and n + rows.shape[0] > chunked.SPILL_ROWS:
                store = RowStore(0, len(order), on_disk=True)
                for h in held:
                    store.append(h)
                held = []
            if store is None:
                held.append(rows)
            else:
                store.append(rows)
            n += rows.shape[0]
        check_sample_count(n, source)
        mean = (last - first) / (n - 1)
        dev_lo, dev_hi = abs(lo[0] - mean) / mean, abs(hi[0] - mean) / mean
        worst = lo if (dev_lo, -lo[1]) > (dev_hi, -hi[1]) else hi
        check_jitter(source, n, first, last, max(dev_lo, dev_hi), worst[1], JITTER_ADVICE)
    except BaseException:
        if store is not None:
            store.close()
        raise
    if store is None:  # shorter than its size suggested: a log in memory after all
        return _log_of(np.concatenate(held), tuple(order or ()), source=source,
                       columns=tuple(names))
    return SpooledLog(store=store, names=tuple(order or ()), source=source,
                      columns=tuple(names), start=first, end=last)
