"""An encoder's quantum from its log: the smallest position step, or the smallest
difference between two step sizes (a quantized encoder's steps are multiples of its
quantum, also when the motor never creeps by one count).

A log whose top octave is far quieter than such a quantum would make it (``q²/12`` of
white noise per sample) is taken as exact: its smallest step is motion, not quantization
(an exact or a resampled position), and the quantum is reported as 0 — as it is for steps
that are no multiples of one quantum (a filtered or resampled position, such as EMPS's).
:func:`noise_floor` then gives the position's white noise from its top octave.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.signal

__all__ = ["encoder_quantum", "noise_floor", "position_spectrum", "MIN_ROWS"]

#: Fewest rows from which a quantum is read.
MIN_ROWS = 1024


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


def encoder_quantum(position: np.ndarray, dt: float, *,
                    spectrum: tuple[np.ndarray, np.ndarray] | None = None) -> float:
    """The encoder's quantum of a log (module notes).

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
    x = np.asarray(position, dtype=float)
    tol = 1e-12 * max(float(np.abs(x).max()) if x.size else 0.0, 1e-300)  # below: rounding
    steps = np.abs(np.diff(x))
    steps = steps[steps > tol]
    if steps.size < 16 or x.size < MIN_ROWS:
        return 0.0
    levels = np.unique(steps)
    ratio = steps / levels[0]
    if np.max(np.abs(ratio - np.round(ratio))) < 0.01:
        quantum = float(levels[0])  # every step a multiple of the smallest (to its rounding)
    else:  # the motor never creeps by one count: the smallest difference of two step sizes
        gaps = np.diff(levels)
        gaps = gaps[gaps > tol]
        quantum = float(min(levels[0], gaps.min())) if gaps.size else float(levels[0])
        ratio = steps / quantum
        if np.quantile(np.abs(ratio - np.round(ratio)), 0.99) > 0.05:
            return 0.0  # the steps are no multiples of one quantum: filtered or resampled
    f, s_pos = position_spectrum(x, dt) if spectrum is None else spectrum
    floor = 2.0 * dt * quantum**2 / 12.0  # one-sided density of q²/12 white per sample
    if np.median(s_pos[f.size // 2:]) < 0.1 * floor:
        return 0.0
    return quantum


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
