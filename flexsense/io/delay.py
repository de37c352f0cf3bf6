"""A delay between a log's input column and its encoder (``--delay SECONDS``): the input
taken that much later, so that it lines up with the positions it drove.

Drives often log the current and the encoder from different tasks; a current column that
is ``d`` seconds late is ``i_logged(t) = i(t − d)``, and ``i(t) = i_logged(t + d)`` is
read off it by linear interpolation between samples (its last value held over the final
``d``). The estimators apply the same shift chunk by chunk (and can find ``d``:
``estimate --delay auto``); this is the in-memory form the identifications use.
"""

from __future__ import annotations

import dataclasses
import math
from typing import overload

import numpy as np

from ..errors import ConfigError
from .log import Log
from .spooled import LogSource, SpooledLog

__all__ = ["delayed", "shifted"]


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
    return np.interp(k + samples, k, x)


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
