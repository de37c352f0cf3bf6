"""A time window of a log (``--window T0:T1``): the rows whose time lies in [T0, T1], in the
log's own time (the time column as written, which need not start at 0)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import overload

from ..errors import ConfigError, DataError
from .log import Log
from .sampling import MIN_SAMPLES
from .spooled import LogSource

__all__ = ["Window", "windowed"]


@dataclass(frozen=True)
class Window:
    """Seconds ``start`` to ``end`` of a log's time column.

    Parameters
    ----------
    start, end : float
        [s], ``start < end``.

    Raises
    ------
    ConfigError
        Non-finite bounds, or ``start >= end``.

    Examples
    --------
    >>> from flexsense.io.window import Window
    >>> Window.parse("2.5:10")
    Window(start=2.5, end=10.0)
    """

    start: float
    end: float

    def __post_init__(self) -> None:
        if not (math.isfinite(self.start) and math.isfinite(self.end) and self.start < self.end):
            raise ConfigError(f"window: expected T0:T1 with T0 < T1 [s], found "
                              f"{self.start!r}:{self.end!r}")

    @classmethod
    def parse(cls, text: str) -> Window:
        """``"T0:T1"`` [s].

        Parameters
        ----------
        text : str

        Returns
        -------
        Window

        Raises
        ------
        ConfigError
            Not two numbers separated by ``:``, or T0 >= T1.
        """
        lo, sep, hi = text.partition(":")
        try:
            start, end = float(lo), float(hi)
        except ValueError:
            start = end = math.nan
        if not sep or math.isnan(start) or math.isnan(end):
            raise ConfigError(f"window: expected T0:T1 in seconds, found {text!r}")
        return cls(start, end)


@overload
def windowed(log: Log, window: Window | None) -> Log: ...
@overload
def windowed(log: LogSource, window: Window) -> Log: ...
@overload
def windowed(log: LogSource, window: None) -> LogSource: ...
def windowed(log: LogSource, window: Window | None) -> LogSource:
    """The rows of ``log`` inside ``window`` (the log itself for None).

    Parameters
    ----------
    log : Log or SpooledLog
    window : Window or None

    Returns
    -------
    Log or SpooledLog
        A :class:`.Log` in memory for a window (of a spooled log too).

    Raises
    ------
    DataError
        A window outside the log, or holding fewer than ``MIN_SAMPLES`` rows.
    """
    if window is None:
        return log
    t0 = float(log[0:2].time[0])
    dt = log.dt
    first = max(0, math.ceil((window.start - t0) / dt - 1e-9))
    last = min(log.n_samples, math.floor((window.end - t0) / dt + 1e-9) + 1)
    span = f"{t0:.6g}..{t0 + (log.n_samples - 1) * dt:.6g} s"
    if last - first < MIN_SAMPLES:
        where = "outside" if last <= first else "too short for"
        raise DataError(f"{log.source}: --window {window.start:g}:{window.end:g} is {where} "
                        f"the log ({span}); expected at least {MIN_SAMPLES} samples in it")
    return log[first:last]
