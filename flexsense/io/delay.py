"""A delay between a log's input column and its encoder (``--delay SECONDS``): the input
taken that much later, so that it lines up with the positions it drove.

Drives often log the current and the encoder from different tasks; a current column that
is ``d`` seconds late is ``i_logged(t) = i(t − d)``, and ``i(t) = i_logged(t + d)`` is
read off it by linear interpolation between samples (its last value held over the final
``d``). The estimators apply the same shift chunk by chunk; this is the in-memory form
the identifications use. :func:`tune_delay` finds ``d`` as the minimum of a cost over the
shifts (``estimate --delay auto``: the Kalman filter's innovations' negative
log-likelihood; ``identify actuator --delay auto``: the regression's residual).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import overload

import numpy as np
import scipy.optimize

from ..errors import ConfigError
from ..records import Record
from .log import Log
from .spooled import LogSource, SpooledLog

__all__ = ["delayed", "shifted", "shifted_rows", "shift_window", "DelayTuning", "tune_delay", "MAX_DELAY"]

#: The delays searched: ±this [s].
MAX_DELAY = 0.02


def shifted(values: np.ndarray, samples: float) -> np.ndarray:
    """``values`` taken ``samples`` later (a fraction interpolated linearly, the ends held).

    Parameters
    ----------
    values : ndarray, shape (N,)
    samples : float
        The shift [samples]; negative: earlier.

    Returns
    -------
    ndarray, shape (N,)

    Examples
    --------
    >>> import numpy as np
    >>> from flexsense.io.delay import shifted
    >>> shifted(np.array([0.0, 1.0, 2.0, 3.0]), 1.5).tolist()
    [1.5, 2.5, 3.0, 3.0]
    """
    x = np.asarray(values, dtype=float)
    k = np.arange(x.size, dtype=float)
    return np.asarray(np.interp(k + samples, k, x))


def shifted_rows(column: Callable[[int, int], np.ndarray], n: int, a: int, b: int,
                 samples: float) -> np.ndarray:
    """Rows [a, b) of a column of ``n`` rows taken ``samples`` later, as :func:`shifted`
    gives them on the whole column, read with the few rows around them that the
    interpolation needs (a log read in chunks).

    Parameters
    ----------
    column : callable
        ``column(lo, hi)``: the column's rows [lo, hi).
    n : int
        The column's length.
    a, b : int
        The rows wanted.
    samples : float
        The shift [samples].

    Returns
    -------
    ndarray, shape (b - a,)

    Examples
    --------
    >>> import numpy as np
    >>> from flexsense.io.delay import shifted, shifted_rows
    >>> x = np.arange(10.0) ** 2
    >>> bool(np.array_equal(shifted_rows(lambda lo, hi: x[lo:hi], 10, 3, 7, 1.5),
    ...                     shifted(x, 1.5)[3:7]))
    True
    """
    if samples == 0.0:
        return column(a, b)
    lo, hi = shift_window(n, a, b, samples)
    return shifted(column(lo, hi), samples)[a - lo:b - lo]


def shift_window(n: int, a: int, b: int, samples: float) -> tuple[int, int]:
    """The rows [lo, hi) of a column of ``n`` rows that rows [a, b) taken ``samples``
    later are interpolated from (:func:`shifted_rows`; for a caller that reads the other
    columns of those rows in the same read).

    Parameters
    ----------
    n : int
    a, b : int
    samples : float

    Returns
    -------
    tuple of int

    Examples
    --------
    >>> from flexsense.io.delay import shift_window
    >>> shift_window(100, 10, 20, 1.5), shift_window(100, 10, 20, 0.0)
    ((9, 24), (10, 20))
    """
    if samples == 0.0:
        return a, b
    return (max(0, a + min(0, math.floor(samples)) - 1),
            min(n, b + max(0, math.ceil(samples)) + 2))


@overload
def delayed(log: Log, seconds: float | None) -> Log: ...
@overload
def delayed(log: LogSource, seconds: float | None) -> LogSource: ...
def delayed(log: LogSource, seconds: float | None) -> LogSource:
    """The log with its input column's delay undone (module notes).

    Parameters
    ----------
    log : Log or SpooledLog
    seconds : float or None
        How much later the input was logged than the encoder [s] (None or 0: the log).

    Returns
    -------
    Log or SpooledLog

    Raises
    ------
    ConfigError
        A delay that is not finite or not within ±1 s, or a spooled (long) log.
    """
    if not seconds:
        return log
    if not (math.isfinite(seconds) and abs(seconds) < 1.0):
        raise ConfigError(f"delay: expected seconds within ±1 s, found {seconds!r}")
    if isinstance(log, SpooledLog):
        raise ConfigError(f"{log.source}: --delay for an identification needs the log in "
                          f"memory; this one has {log.n_samples} rows (cut it with --window)")
    return dataclasses.replace(log, current=shifted(log.current, seconds / log.dt))


@dataclass(frozen=True)
class DelayTuning(Record):
    """The delay of the input column behind the encoder, at the minimum of a cost (a
    negative log-likelihood per sample).

    Attributes
    ----------
    delay : float
        [s]: the input was logged this much later than the encoder (negative: earlier).
    log_likelihood : float
        Per sample, at the maximum (minus the cost).
    gain : float
        The log-likelihood per sample gained over no shift (0 when none is best).
    at_bound : bool
        The maximum lies at ±``max_delay``.
    evaluations : int
    """

    delay: float
    log_likelihood: float
    gain: float
    at_bound: bool
    evaluations: int


def tune_delay(cost: Callable[[float], float], dt: float, max_delay: float = MAX_DELAY
               ) -> DelayTuning:
    """The delay that minimises ``cost`` (e.g. the innovations' negative log-likelihood
    with the input shifted by that many samples): every whole sample within ±``max_delay``, then a
    bounded scalar search between the best one's neighbours (the input interpolated
    linearly between its samples).

    Parameters
    ----------
    cost : callable
        ``cost(shift)`` for a shift in samples (float).
    dt : float
        Sample interval [s].
    max_delay : float, optional
        [s] (default :data:`MAX_DELAY`).

    Returns
    -------
    DelayTuning
    """
    reach = max(1, int(round(max_delay / dt)))
    shifts = np.arange(-reach, reach + 1, dtype=float)
    values = [cost(float(k)) for k in shifts]
    best = int(np.argmin(values))
    lo, hi = shifts[max(best - 1, 0)], shifts[min(best + 1, shifts.size - 1)]
    found = scipy.optimize.minimize_scalar(cost, bounds=(lo, hi), method="bounded",
                                           options={"xatol": 1e-3})
    shift = float(found.x) if found.fun <= values[best] else float(shifts[best])
    least = min(float(found.fun), values[best])
    return DelayTuning(delay=shift * dt, log_likelihood=-least,
                       gain=max(values[reach] - least, 0.0),
                       at_bound=bool(best in (0, shifts.size - 1)),
                       evaluations=len(values) + int(found.nfev))
