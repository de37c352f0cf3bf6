"""The time base of a log: enough samples, increasing, uniform to 1 %.

:func:`sampling_report` checks a whole time column; :func:`check_sample_count` and
:func:`check_jitter` are its two refusals, shared with the streaming reader of long logs
(:mod:`.spooled`), which judges the jitter once it has seen the whole column.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import DataError
from ..records import Record
from .merge import check_increasing

__all__ = ["MIN_SAMPLES", "MAX_JITTER", "SLOWEST_RATE", "SamplingReport", "sampling_report",
           "check_jitter", "check_sample_count", "check_drive_rate"]

MIN_SAMPLES = 100
#: The slowest sampling a drive's log is taken to have [Hz]: slower, its time column is
#: read as in another unit (ms or µs as seconds), said with the option that reads it.
SLOWEST_RATE = 10.0
MAX_JITTER = 0.01


@dataclass(frozen=True)
class SamplingReport(Record):
    """What :func:`sampling_report` found about a time column.

    Attributes
    ----------
    n_samples : int
    fs : float
        Sampling rate [Hz].
    duration : float
        [s].
    jitter : float
        Largest deviation of an interval from the mean, relative to it.
    worst_row : int
        The file row where it occurs.
    """

    n_samples: int
    fs: float
    duration: float
    jitter: float
    worst_row: int


def sampling_report(time: np.ndarray, *, source: str = "<memory>", first_row: int = 2,
                    jitter_advice: str = "") -> SamplingReport:
    """Check that ``time`` is a usable uniform time base and describe it.

    Parameters
    ----------
    time : ndarray, shape (N,)
    source : str
        Name used in messages.
    first_row : int
        File row of ``time[0]`` (2 for a file with one header row), for messages.
    jitter_advice : str, optional
        Appended to the jitter refusal (what fixes it, such as ``--resample``).

    Returns
    -------
    SamplingReport

    Raises
    ------
    DataError
        Fewer than :data:`MIN_SAMPLES` samples, time not increasing, a duplicated time
        stamp, or a sampling jitter above :data:`MAX_JITTER` (relative to the mean
        interval; the worst row is named).
    """
    n = time.size
    check_sample_count(n, source)
    check_increasing(time, source, first_row)
    d = np.diff(time)
    med = float((time[-1] - time[0]) / (n - 1))
    dev = np.abs(d - med) / med
    worst = int(np.argmax(dev))
    return check_jitter(source, n, float(time[0]), float(time[-1]), float(dev[worst]),
                        worst + 1 + first_row, jitter_advice)


def check_sample_count(n: int, source: str) -> None:
    """Refuse fewer than :data:`MIN_SAMPLES` samples.

    Parameters
    ----------
    n : int
    source : str

    Raises
    ------
    DataError
        When there are too few.
    """
    if n < MIN_SAMPLES:
        raise DataError(f"{source}: expected at least {MIN_SAMPLES} samples, found {n}")


def check_drive_rate(fs: float, source: str) -> None:
    """Refuse a log sampled slower than :data:`SLOWEST_RATE`: a drive's log is not, and a
    time column in ms read as seconds is (the commands and the batch jobs check it; a
    :class:`Log` built in the API is not held to it).

    Parameters
    ----------
    fs : float
        The log's sampling rate [Hz].
    source : str

    Raises
    ------
    DataError
        When it is slower, naming ``--units time=ms``.
    """
    if fs < SLOWEST_RATE:
        raise DataError(f"{source}: time: sampled every {1 / fs:g} s ({fs:g} Hz), expected a "
                        f"drive's log at {SLOWEST_RATE:g} Hz or faster; is the time column in "
                        f"ms or us? (--units time=ms)")


def check_jitter(source: str, n: int, start: float, end: float, jitter: float, row: int,
                 advice: str = "") -> SamplingReport:
    """Refuse a sampling jitter above :data:`MAX_JITTER`, or describe the time base.

    Parameters
    ----------
    source : str
    n : int
        Samples.
    start, end : float
        First and last time [s].
    jitter : float
        Largest deviation of an interval from the mean one, relative to it.
    row : int
        File row where it occurs.
    advice : str, optional
        Appended to the refusal.

    Returns
    -------
    SamplingReport

    Raises
    ------
    DataError
        A jitter above :data:`MAX_JITTER`, naming the row.
    """
    duration = end - start
    if jitter > MAX_JITTER:
        raise DataError(
            f"{source}: row {row}, column 'time': sampling jitter "
            f"{100 * jitter:.3g} % of the {duration / (n - 1):.6g} s interval, expected at most "
            f"{100 * MAX_JITTER:g} % (uniform sampling){advice}"
        )
    return SamplingReport(n, (n - 1) / duration, duration, jitter, row)
