"""An encoder's quantum from its log: the step size of which every position step is a
whole multiple, read from the steps' histogram and tolerant of the rounding of a file
written with few significant digits.

The steps (``|Δθ|`` above the values' own float rounding) are compared with each
candidate quantum ``s₀/m`` (first as exact multiples, then within the file's
rounding), ``s₀`` from the smallest steps and ``m`` = 1 … 8 (a motor that never creeps
by one count steps by multiples only), then the smallest difference of two step sizes
(a motor that moves many counts in every sample): the first, largest, candidate
of which at least :data:`EXPLAINED` of the steps are whole multiples, to the float's
error and within the file's rounding (each value's unit from the digits it was written
with, half of it either way, and :data:`STEP_TOLERANCE` of that to spare), is taken, as
it is or refined by least squares over the steps nearest a multiple (the rounding
averages out). Tolerances are the data's, not a fraction of the candidate: a candidate
of many counts would otherwise explain steps that all lie within a few counts of it. A log whose rounding is as coarse
as :data:`ROUNDING_SHARE` of the candidate cannot show its quantum (every small candidate
would pass): none is reported, with the rounding, and the caller falls back on the
position's noise floor, which holds the rounding's noise too.

A log whose top octave is far quieter than such a quantum would make it (``q²/12`` of
white noise per sample) is taken as exact: its smallest step is motion, not quantization
(an exact or a resampled position), and the quantum is reported as 0 — as it is for steps
that are no multiples of one quantum (a filtered or resampled position, such as EMPS's).
:func:`noise_floor` then gives the position's white noise from its top octave.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.signal

from ..records import Record

__all__ = ["QuantumReading", "read_quantum", "encoder_quantum", "decimal_resolution",
           "rounding_units", "noise_floor", "position_spectrum", "MIN_ROWS"]

#: Fewest rows from which a quantum is read.
MIN_ROWS = 1024
#: Share of the steps a quantum must explain as whole multiples of itself.
EXPLAINED = 0.98
#: How far beyond the file's rounding a step may miss a whole multiple, as a fraction of
#: that rounding (the least-squares quantum's own error, times the multiple).
STEP_TOLERANCE = 0.5
#: The largest divisor ``m`` of the smallest steps tried (their multiple of the quantum).
MAX_DIVISOR = 8
#: The coarsest rounding, as a share of a candidate quantum, at which the multiples test
#: still tells quanta apart (beyond it every small candidate passes).
ROUNDING_SHARE = 0.25


@dataclass(frozen=True)
class QuantumReading(Record):
    """What :func:`read_quantum` found in a log's position.

    Attributes
    ----------
    value : float
        The quantum [rad or m]; 0 when the log shows none.
    rounding : float
        The median decimal resolution of the values as written (0 for full precision).
    why : str
        How the value was found, or why none was.
    """

    value: float
    rounding: float
    why: str


def position_spectrum(position: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """The one-sided Welch density of a position (segments of at most 4096 samples, linear
    trend removed): what :func:`encoder_quantum`, :func:`noise_floor` and the actuator's
    band read, computed once.

    Parameters
    ----------
    position : ndarray, shape (N,), N ≥ :data:`MIN_ROWS`
    dt : float
        Sample interval [s].

    Returns
    -------
    f : ndarray
        [Hz].
    density : ndarray
        [unit² / Hz].
    """
    x = np.asarray(position, dtype=float)
    seg = min(4096, 1 << int(math.log2(x.size // 4)))
    f, density = scipy.signal.welch(x, fs=1.0 / dt, nperseg=seg, detrend="linear")
    return f, density


def decimal_resolution(values: np.ndarray) -> np.ndarray:
    """Each value's decimal resolution: the largest power of ten of which it is a whole
    multiple (to its float's precision), the last digit a file wrote it with; 0 for a zero
    and for a value written with 15 or more significant digits (a binary float's own).

    Parameters
    ----------
    values : ndarray, shape (N,)

    Returns
    -------
    ndarray, shape (N,)

    Examples
    --------
    >>> import numpy as np
    >>> from flexsense.dsp.quantum import decimal_resolution
    >>> decimal_resolution(np.array([100.1235, 0.5, 2.0 / 3.0, 0.0])).tolist()
    [0.0001, 0.1, 0.0, 0.0]
    """
    x = np.abs(np.asarray(values, dtype=float))
    out = np.zeros_like(x)
    left = x > 0
    top = int(math.floor(math.log10(x.max()))) if left.any() else 0
    for e in range(top, top - 16, -1):
        k = x / 10.0**e
        slack = np.maximum(1e-6, 8.0 * np.finfo(float).eps * k)  # the float's own error
        whole = left & (np.round(k) >= 1) & (np.abs(k - np.round(k)) <= slack) & (k < 1e14)
        out[whole] = 10.0**e
        left &= ~whole
    return np.asarray(out)


def rounding_units(values: np.ndarray) -> np.ndarray:
    """The unit each value was rounded to as written: the last digit of the file's
    precision at that value's magnitude (its significant digits, the most any value
    shows), and never finer than the finest resolution of any value (a fixed number of
    decimals); trailing zeros do not make a value coarser than the file.

    Parameters
    ----------
    values : ndarray, shape (N,)

    Returns
    -------
    ndarray, shape (N,)
        0 throughout for values at full precision.
    """
    x = np.abs(np.asarray(values, dtype=float))
    res = decimal_resolution(x)
    written = (res > 0) & (x > 0)
    if not written.any() or np.count_nonzero((res == 0) & (x > 0)) > 0.01 * x.size:
        return np.zeros(np.shape(x))  # full precision (a binary float's digits)
    digits = float(np.max(np.floor(np.log10(x[written])) - np.log10(res[written])))
    with np.errstate(divide="ignore"):
        unit = 10.0 ** (np.floor(np.log10(np.where(x > 0, x, 1.0))) - digits)
    return np.maximum(unit, float(res[written].min()))


def _candidates(steps: np.ndarray, slack: np.ndarray, finest: float) -> list[float]:
    """The quanta :func:`_multiples` tries, largest first: ``s₀/m`` for ``m`` = 1 …
    :data:`MAX_DIVISOR` (``s₀`` the smallest step size: the smallest steps' median where
    they are exact, their mean where rounded, a few discrete values around it),
    then the spacing of the step sizes told apart beyond the rounding (the slope of their
    line over the counts between them, each difference of neighbouring sizes counted in
    multiples of the smallest: a motor that moves many counts per sample and never by
    one); none finer than ``finest`` (the
    floats' own rounding, and the last digit most values were written with: every step is
    a whole multiple of any finer digit)."""
    exact = not slack.any()
    # the smallest step size: the smallest step and its rounded variants
    low = steps <= steps.min() * (1.0 + 1e-9) + 2.0 * float(slack.max(initial=0.0))
    base = float(np.median(steps[low]) if exact else np.mean(steps[low]))
    out = [base / m for m in range(1, MAX_DIVISOR + 1) if base / m > finest]
    # the step sizes: the sorted steps split where they jump by more than the rounding;
    # their span over the counts between them, each difference of neighbouring sizes
    # counted in multiples of the smallest one
    ordered = np.sort(steps)
    cut = np.flatnonzero(np.diff(ordered) > max(2.0 * float(slack.max(initial=0.0)), finest))
    sizes = np.array([part.mean() for part in np.split(ordered, cut + 1)])
    if sizes.size > 1:
        apart = np.diff(sizes)
        counted = np.concatenate([[0.0], np.cumsum(np.round(apart / apart.min()))])
        spacing = float(np.polyfit(counted, sizes, 1)[0])  # the sizes' line over the counts
        if not out or spacing < out[-1]:
            out.append(spacing)
    return out


def _multiples(steps: np.ndarray, slack: np.ndarray, error: float, finest: float
               ) -> tuple[float, float] | None:
    """The first of :func:`_candidates` of which at least :data:`EXPLAINED` of ``steps``
    are whole multiples within ``slack`` (with :data:`STEP_TOLERANCE` of it to spare) and
    ``error`` (the values' float error), as it is or refined once or twice by least squares
    over the steps nearest a multiple (a rounded file's smallest steps are a few discrete
    values, so their mean is only near the quantum), and the median slack's share of it;
    None when none is."""
    allowed = (1.0 + STEP_TOLERANCE) * slack + error
    for q in _candidates(steps, slack, finest):
        for _ in range(3):
            n = np.maximum(np.round(steps / q), 1.0)
            miss = np.abs(steps - n * q)
            if np.mean(miss <= allowed) >= EXPLAINED:
                return q, float(np.median(slack)) / q
            near = miss <= 0.25 * q
            if not near.any():
                break
            q = float(np.sum(n[near] * steps[near]) / np.sum(n[near] ** 2))
    return None


def read_quantum(position: np.ndarray, dt: float, *,
                 spectrum: tuple[np.ndarray, np.ndarray] | None = None) -> QuantumReading:
    """The encoder's quantum of a log, its rounding, and how they were read (module
    notes).

    Parameters
    ----------
    position : ndarray, shape (N,)
        The encoder [rad or m].
    dt : float
        Sample interval [s].
    spectrum : (ndarray, ndarray), optional
        Its :func:`position_spectrum`, when the caller has it.

    Returns
    -------
    QuantumReading
    """
    x = np.asarray(position, dtype=float)
    top = float(np.abs(x).max()) if x.size else 0.0
    tol = 1e-12 * max(top, 1e-300)  # a step below it is the float's rounding, not motion
    step = np.abs(np.diff(x))
    moved = step > tol
    if np.count_nonzero(moved) < 16 or x.size < MIN_ROWS:
        return QuantumReading(0.0, 0.0, f"{x.size} rows and {np.count_nonzero(moved)} "
                              f"steps, fewer than {MIN_ROWS} and 16 to read a quantum from")
    resolution = rounding_units(x)
    rounding = float(np.median(resolution))
    slack = 0.5 * (resolution[1:] + resolution[:-1])[moved]
    # whole multiples without the rounding's slack first: a quantum that is itself the
    # last digit written (a 1 µm scale logged in µm) leaves no rounding error
    finest = max(tol, 0.99 * rounding)
    error = 32.0 * np.finfo(float).eps * top  # a difference of two floats near the top
    found = _multiples(step[moved], np.zeros_like(slack), error, finest)
    if rounding > 0 and (found is None or found[0] < rounding / ROUNDING_SHARE):
        # none, or the last digit itself: a coarser quantum within the rounding wins
        rounded = _multiples(step[moved], slack, error, finest)
        if rounded is not None and (found is None or (rounded[0] > found[0]
                                                      and rounded[1] < ROUNDING_SHARE)):
            found = rounded
    if found is None:
        return QuantumReading(0.0, rounding, "the steps are no multiples of one quantum (a "
                              "filtered or resampled position)")
    quantum, share = found
    if share >= ROUNDING_SHARE:
        return QuantumReading(0.0, rounding, f"the file's rounding ({rounding:.3g}) is as "
                              f"coarse as {ROUNDING_SHARE:g} of the steps' quantum: it cannot "
                              f"be read (write the log with more digits)")
    f, s_pos = position_spectrum(x, dt) if spectrum is None else spectrum
    floor = 2.0 * dt * quantum**2 / 12.0  # one-sided density of q²/12 white per sample
    if np.median(s_pos[f.size // 2:]) < 0.1 * floor:
        return QuantumReading(0.0, rounding, "the top octave is quieter than the smallest "
                              "step's quantization would make it: an exact position")
    if rounding and abs(quantum / rounding - 1) < 0.01:
        return QuantumReading(quantum, rounding, "every step a whole multiple of the last "
                              "digit written (a coarser encoder rounded to it would read "
                              "the same: write the log with more digits to tell)")
    written = f", written to {rounding:.3g}" if rounding else ""
    return QuantumReading(quantum, rounding, f"every step a whole multiple of it{written}")


def encoder_quantum(position: np.ndarray, dt: float, *,
                    spectrum: tuple[np.ndarray, np.ndarray] | None = None) -> float:
    """The encoder's quantum of a log: :func:`read_quantum`'s value.

    Parameters
    ----------
    position : ndarray, shape (N,)
        The encoder [rad or m].
    dt : float
        Sample interval [s].
    spectrum : (ndarray, ndarray), optional
        Its :func:`position_spectrum`, when the caller has it.

    Returns
    -------
    float
        The quantum; 0 when none is found (an exact position, a log of fewer than
        :data:`MIN_ROWS` rows or 16 steps).

    Examples
    --------
    >>> import numpy as np
    >>> from flexsense.dsp.quantum import encoder_quantum
    >>> q = 2 * np.pi / 4096
    >>> rng = np.random.default_rng(0)
    >>> motion = 3.0 * np.arange(5000) * 1e-3 + np.cumsum(rng.normal(0.0, 1e-3, 5000))
    >>> bool(abs(encoder_quantum(q * np.round(motion / q), 1e-3) / q - 1) < 1e-9)
    True
    >>> encoder_quantum(motion, 1e-3)  # exact: no quantum
    0.0
    """
    return read_quantum(position, dt, spectrum=spectrum).value


def noise_floor(position: np.ndarray, dt: float, *,
                spectrum: tuple[np.ndarray, np.ndarray] | None = None) -> float:
    """The white noise σ of a position from its spectrum's top octave (the median of the
    Welch density over fs/4..fs/2, linear trend removed): the measurement noise of an
    encoder whose log shows no quantum.

    Parameters
    ----------
    position : ndarray, shape (N,)
    dt : float
        Sample interval [s].
    spectrum : (ndarray, ndarray), optional
        Its :func:`position_spectrum`, when the caller has it.

    Returns
    -------
    float
        σ [rad or m]; 0 for fewer than :data:`MIN_ROWS` rows.
    """
    x = np.asarray(position, dtype=float)
    if x.size < MIN_ROWS:
        return 0.0
    f, s_pos = position_spectrum(x, dt) if spectrum is None else spectrum
    return math.sqrt(float(np.median(s_pos[f.size // 2:])) / (2.0 * dt))
