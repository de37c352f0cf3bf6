"""Files as real benches write them: a second file on the same clock (``--join``) and a
jittering time base made uniform (``--resample``).

Choices, stated once (docs/logs.md):

- **Join.** ``OTHER[:OFFSET_S]``: the other file's time plus ``OFFSET_S`` is the log's
  time. Its columns are interpolated linearly onto the log's time base; the log is cut to
  the span both files cover (the rows dropped are reported). Its time may jitter.
- **Resample.** ``HZ``: a uniform grid at HZ over the log's span (or the joint span). A
  column is first put on a uniform grid at its own file's mean rate (linear
  interpolation); where HZ is below that rate, a zero-phase Butterworth low-pass of order
  8 at 0.4·HZ removes what would alias; then it is interpolated linearly onto the grid.
  A rate above the slowest input's own rate would invent content that no file holds:
  refused unless asked for with ``HZ:upsample``.
- Every column is interpolated linearly, the current too, so a current that was joined
  or resampled is a *sampled* one (its value at t_k, not the value held over
  [t_k, t_k+1)): :func:`flexsense.read_log` marks such a log ``current_timing="sampled"``,
  and the identifications and estimators align it as such. (Tried: next-sample
  interpolation of a held current, which kept the smoother's error at the single-file
  log's but biased the identified friction by 4–9 %.)
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..dsp import zero_phase_lowpass
from ..errors import ConfigError, DataError

__all__ = ["JoinSpec", "ResampleSpec", "Table", "check_increasing", "prepare"]

#: Anti-alias corner as a fraction of the target rate, and the filter's order.
ANTI_ALIAS_FRACTION = 0.4
ANTI_ALIAS_ORDER = 8


def _is_float(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _number(text: str) -> float | None:
    try:
        value = float(text)
    except ValueError:
        return None
    return value if math.isfinite(value) else None


@dataclass(frozen=True)
class JoinSpec:
    """A second file on the log's clock.

    Parameters
    ----------
    path : str
        The other file (CSV, gzip CSV or Parquet).
    offset : float, optional
        Seconds added to its time to put it on the log's clock (default 0).

    Examples
    --------
    >>> from flexsense.io.merge import JoinSpec
    >>> JoinSpec.parse("drive.csv:0.3")
    JoinSpec(path='drive.csv', offset=0.3)
    """

    path: str
    offset: float = 0.0

    @classmethod
    def parse(cls, text: str) -> JoinSpec:
        """``OTHER[:OFFSET_S]`` (a path that itself holds ``:`` keeps it).

        Parameters
        ----------
        text : str

        Returns
        -------
        JoinSpec

        Raises
        ------
        ConfigError
            An empty path, or an offset that is not finite.
        """
        path, sep, tail = str(text).rpartition(":")
        offset = _number(tail) if sep else None
        if sep and offset is None and _is_float(tail):
            raise ConfigError(f"--join: the offset after ':' must be a finite number of "
                              f"seconds, found {tail!r} in {text!r}")
        if offset is None:
            path, offset = str(text), 0.0
        if not path:
            raise ConfigError(f"--join: expected OTHER[:OFFSET_S], found {text!r}")
        return cls(path, offset)


@dataclass(frozen=True)
class ResampleSpec:
    """A uniform rate to put the log on.

    Parameters
    ----------
    fs : float
        [Hz], > 0.
    upsample : bool, optional
        Allow a rate above the slowest input's own rate (default False: refused).

    Raises
    ------
    ConfigError
        A rate that is not a finite number > 0.

    Examples
    --------
    >>> from flexsense.io.merge import ResampleSpec
    >>> ResampleSpec.parse("2000:upsample")
    ResampleSpec(fs=2000.0, upsample=True)
    """

    fs: float
    upsample: bool = False

    def __post_init__(self) -> None:
        if not (isinstance(self.fs, (int, float)) and math.isfinite(self.fs) and self.fs > 0):
            raise ConfigError(f"--resample: expected a rate > 0 Hz, found {self.fs!r}")

    @classmethod
    def parse(cls, text: str) -> ResampleSpec:
        """``HZ`` or ``HZ:upsample``.

        Parameters
        ----------
        text : str

        Returns
        -------
        ResampleSpec

        Raises
        ------
        ConfigError
            Any other text.
        """
        rate, sep, flag = str(text).partition(":")
        fs = _number(rate)
        if fs is None or fs <= 0 or (sep and flag != "upsample"):
            raise ConfigError(f"--resample: expected HZ or HZ:upsample, found {text!r}")
        return cls(fs, bool(sep))


@dataclass(frozen=True)
class Table:
    """The parsed columns of one input file: its time and its other columns.

    Parameters
    ----------
    source : str
        The file, for messages.
    time : ndarray, shape (N,)
        [s], increasing.
    columns : mapping of str to ndarray
        Canonical or truth name → values, each shape (N,).
    """

    source: str
    time: np.ndarray
    columns: Mapping[str, np.ndarray]

    @property
    def rate(self) -> float:
        """Mean sampling rate [Hz]."""
        return (self.time.size - 1) / float(self.time[-1] - self.time[0])


def check_increasing(time: np.ndarray, source: str, first_row: int = 2) -> None:
    """Refuse a time column that does not increase strictly (jitter is allowed here).

    Parameters
    ----------
    time : ndarray, shape (N,)
    source : str
        The file, for messages.
    first_row : int, optional
        File row of ``time[0]`` (default 2).

    Raises
    ------
    DataError
        Naming the first row that does not increase.
    """
    bad = np.flatnonzero(np.diff(time) <= 0)
    if bad.size:
        r = int(bad[0]) + 1
        kind = "duplicated time stamp" if time[r] == time[r - 1] else "time not increasing"
        raise DataError(f"{source}: row {r + first_row}, column 'time': {kind}: expected a "
                        f"value > {float(time[r - 1])!r}, found {float(time[r])!r}")


def _onto(table: Table, name: str, grid: np.ndarray, fs: float | None
          ) -> tuple[np.ndarray, float | None]:
    """Column ``name`` of ``table`` on ``grid`` (linear interpolation), anti-aliased when
    ``fs`` is below the table's own rate; returns the values and the low-pass corner used
    [Hz] (or None)."""
    t, v = table.time, table.columns[name]
    corner = None
    if fs is not None and table.rate > fs:
        uniform = np.linspace(t[0], t[-1], t.size)
        on_uniform = np.interp(uniform, t, v)
        corner = ANTI_ALIAS_FRACTION * fs
        dt = float(uniform[1] - uniform[0])
        smoothed = zero_phase_lowpass(on_uniform, 2 * math.pi * corner, dt,
                                      order=ANTI_ALIAS_ORDER)
        return np.interp(grid, uniform, smoothed), corner
    return np.interp(grid, t, v), corner


def prepare(main: Table, other: Table | None, join: JoinSpec | None,
            resample: ResampleSpec | None) -> tuple[np.ndarray, dict[str, np.ndarray],
                                                     dict[str, Any]]:
    """The log's time base and columns after the join and the resampling.

    Parameters
    ----------
    main : Table
        The log file.
    other : Table or None
        The joined file, its time already shifted by the offset.
    join : JoinSpec or None
    resample : ResampleSpec or None

    Returns
    -------
    time : ndarray, shape (M,)
    columns : dict of str to ndarray, each shape (M,)
        The main file's columns, then the other's.
    report : dict
        What was done, JSON-ready (``join``, ``resample``).

    Raises
    ------
    DataError
        No overlap in time, a column in both files, or a rate above the slowest input's
        without ``upsample``.
    """
    report: dict[str, Any] = {}
    t0, t1 = float(main.time[0]), float(main.time[-1])
    if other is not None and join is not None:
        both = sorted(set(main.columns) & set(other.columns))
        if both:
            raise DataError(f"{other.source}: column {both[0]!r} is in {main.source} too; "
                            "rename it in one file (--columns maps both)")
        lo, hi = max(t0, float(other.time[0])), min(t1, float(other.time[-1]))
        if not hi > lo:
            raise DataError(
                f"{other.source}: no overlap in time with {main.source}: it spans "
                f"{float(other.time[0]):.6g} to {float(other.time[-1]):.6g} s on the log's "
                f"clock (offset {join.offset:+g} s), the log {t0:.6g} to {t1:.6g} s")
        t0, t1 = lo, hi
    if resample is not None:
        slowest = min([main] + ([other] if other is not None else []), key=lambda tb: tb.rate)
        if resample.fs > slowest.rate * (1 + 1e-9) and not resample.upsample:
            raise DataError(
                f"--resample: {resample.fs:g} Hz is above the {slowest.rate:.6g} Hz of "
                f"{slowest.source} (the slowest input), whose content ends at "
                f"{slowest.rate / 2:.6g} Hz; resample at most at {slowest.rate:.6g} Hz, or say "
                f"--resample {resample.fs:g}:upsample")
        grid = t0 + np.arange(int(math.floor((t1 - t0) * resample.fs + 1e-9)) + 1) / resample.fs
    else:  # the log's own samples within the span: a slice, so its columns are views
        keep = slice(int(np.searchsorted(main.time, t0, side="left")),
                     int(np.searchsorted(main.time, t1, side="right")))
        grid = main.time[keep]
    if grid.size < 2:
        raise DataError(f"{main.source}: fewer than 2 samples remain after the join/resample")
    columns: dict[str, np.ndarray] = {}
    main_corner = None
    for name in main.columns:
        if resample is None:
            columns[name] = main.columns[name][keep]
        else:
            columns[name], main_corner = _onto(main, name, grid, resample.fs)
    if resample is not None:
        report["resample"] = {"fs": resample.fs, "from_fs": main.rate,
                              "anti_alias_hz": main_corner, "upsample": resample.upsample,
                              "interpolation": "linear"}
    if other is not None and join is not None:
        fs = resample.fs if resample is not None else main.rate
        other_corner = None
        for name in other.columns:
            columns[name], other_corner = _onto(other, name, grid, fs)
        report["join"] = {"file": other.source, "offset_s": join.offset,
                          "overlap_s": [float(grid[0]), float(grid[-1])],
                          "log_rows_dropped": int(main.time.size - grid.size)
                          if resample is None else None,
                          "columns": sorted(other.columns), "from_fs": other.rate,
                          "anti_alias_hz": other_corner, "interpolation": "linear"}
    return grid, columns, report
