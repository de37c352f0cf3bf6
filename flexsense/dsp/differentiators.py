"""Proper differentiation of sampled positions (the paper's ref. [10]).

Causal (real time)
    :func:`proper_derivative` designs ``s^m · (ω_f / (s + ω_f))^r`` with ``r >= m``, a
    derivative of order m seen through a binomial low-pass of order r and bandwidth ω_f
    [rad/s], discretised with a first-order hold. Its phase lag at ω is about ``r·atan(ω/ω_f)``;
    that lag is what costs the paper's causal chain observer accuracy.

Zero phase (offline logs)
    :func:`zero_phase_lowpass` runs a Butterworth low-pass forward and backward
    (``sosfiltfilt``): no lag, gain ``1/(1 + (ω/ω_f)^{2p})``. :func:`central_derivatives`
    then takes exact central differences. The second central difference of positions
    sampled at the sample edges equals the mean of the two held accelerations around the
    sample, so it belongs to the mean of currents k−1 and k (:func:`align_current`).
"""

from __future__ import annotations

import math

import numpy as np
import scipy.signal

from ..errors import DataError, ObserverDesignError
from .filters import DiscreteFilter, check_gain

__all__ = [
    "proper_derivative",
    "zero_phase_lowpass",
    "lowpass_design",
    "zero_phase_highpass",
    "central_derivatives",
    "align_current",
    "held_from_sampled",
]


def proper_derivative(m: int, bandwidth: float, order: int, dt: float) -> DiscreteFilter:
    """Causal filter ``s^m (ω_f/(s+ω_f))^order`` (first-order hold), m = 0, 1, 2, ….

    Parameters
    ----------
    m : int
        Derivative order.
    bandwidth : float
        ω_f [rad/s].
    order : int
        Low-pass order r >= m (the filter must be proper).
    dt : float
        Sample interval [s].

    Returns
    -------
    DiscreteFilter
        Streaming ``step()`` and batch ``run()`` of the same recursion.

    Raises
    ------
    ObserverDesignError
        A negative or non-integer ``m``, an ``order`` below ``max(m, 1)``, or a bandwidth
        that is not positive or too fast for ``dt`` (``bandwidth·dt > 1``).
    """
    if isinstance(m, bool) or not isinstance(m, int) or m < 0:
        raise ObserverDesignError(f"m: expected an integer >= 0, found {m!r}")
    if isinstance(order, bool) or not isinstance(order, int) or order < max(m, 1):
        raise ObserverDesignError(
            f"order: a derivative of order {m} needs a low-pass order >= {max(m, 1)}, found {order!r}"
        )
    w = check_gain("bandwidth", bandwidth, dt, limit=1.0)
    num = np.zeros(m + 1)
    num[0] = w**order
    den = np.poly(np.full(order, -w))
    return DiscreteFilter.from_tf(num, den, dt, "foh")


def zero_phase_lowpass(x: np.ndarray, cutoff: float, dt: float, *, order: int) -> np.ndarray:
    """Butterworth low-pass of ``order`` at ``cutoff`` [rad/s], run forward and backward.

    Parameters
    ----------
    x : ndarray, shape (N,) or (N, k)
        Signals, time on axis 0; N >= 8.
    cutoff : float
        Corner frequency ω_f [rad/s], at most 0.9 π/dt.
    dt : float
        Sample interval [s].
    order : int
        Butterworth order p >= 1 (the zero-phase gain is ``1/(1 + (ω/ω_f)^{2p})``).

    Returns
    -------
    ndarray, same shape as ``x``

    Raises
    ------
    ObserverDesignError
        A cut-off that is not positive or too fast for ``dt``, or a bad order.
    DataError
        Fewer than 8 samples.

    Examples
    --------
    >>> import numpy as np
    >>> from flexsense.dsp import zero_phase_lowpass
    >>> y = zero_phase_lowpass(np.ones(100), 50.0, 1e-3, order=4)
    >>> bool(np.allclose(y, 1.0))
    True
    """
    x = np.asarray(x, dtype=float)
    sos, pad = lowpass_design(cutoff, dt, order=order, n_samples=x.shape[0])
    return np.asarray(scipy.signal.sosfiltfilt(sos, x, axis=0, padtype="odd", padlen=pad))


def lowpass_design(cutoff: float, dt: float, *, order: int, n_samples: int
                   ) -> tuple[np.ndarray, int]:
    """The Butterworth sections and the odd-extension length of :func:`zero_phase_lowpass`
    (shared with its chunked form, :func:`flexsense.dsp.zero_phase_lowpass_chunks`).

    Parameters
    ----------
    cutoff : float
        Corner frequency [rad/s], at most 0.9 π/dt.
    dt : float
        Sample interval [s].
    order : int
        Butterworth order >= 1.
    n_samples : int
        Length of the signal to filter (>= 8).

    Returns
    -------
    sos : ndarray, shape (n_sections, 6)
    padlen : int
        Samples of odd extension at each end: three periods of the cut-off, at most N − 1.

    Raises
    ------
    ObserverDesignError
        A cut-off that is not positive or too fast for ``dt``, or a bad order.
    DataError
        Fewer than 8 samples.
    """
    w = check_gain("cutoff", cutoff, dt, limit=0.9 * math.pi)
    if isinstance(order, bool) or not isinstance(order, int) or order < 1:
        raise ObserverDesignError(f"order: expected an integer >= 1, found {order!r}")
    if n_samples < 8:
        raise DataError(f"expected at least 8 samples to filter, found {n_samples}")
    sos = scipy.signal.butter(order, w / math.pi / (1.0 / dt), output="sos")
    return sos, min(n_samples - 1, 3 * int(math.ceil(2 * math.pi / (w * dt))))


def zero_phase_highpass(x: np.ndarray, cutoff: float, dt: float, *, order: int = 2) -> np.ndarray:
    """Butterworth high-pass of ``order`` at ``cutoff`` [rad/s], run forward and backward.

    Parameters
    ----------
    x : ndarray, shape (N,) or (N, k)
        Signals, time on axis 0.
    cutoff : float
        Corner frequency [rad/s], at most 0.9 π/dt.
    dt : float
        Sample interval [s].
    order : int, optional
        Butterworth order (default 2).

    Returns
    -------
    ndarray, same shape as ``x``

    Raises
    ------
    ObserverDesignError
        A cut-off that is not positive or too fast for ``dt``.
    """
    w = check_gain("cutoff", cutoff, dt, limit=0.9 * math.pi)
    sos = scipy.signal.butter(order, w * dt / math.pi, btype="high", output="sos")
    return np.asarray(scipy.signal.sosfiltfilt(sos, np.asarray(x, dtype=float), axis=0))


def central_derivatives(x: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """First and second central differences along axis 0 (one-sided at the two ends).

    Parameters
    ----------
    x : ndarray, shape (N,) or (N, k)
        Samples, time on axis 0 (N >= 2).
    dt : float
        Sample interval [s].

    Returns
    -------
    velocity, acceleration : ndarray, same shape as ``x``
    """
    x = np.asarray(x, dtype=float)
    v = np.empty_like(x)
    a = np.empty_like(x)
    v[1:-1] = (x[2:] - x[:-2]) / (2 * dt)
    a[1:-1] = (x[2:] - 2 * x[1:-1] + x[:-2]) / dt**2
    v[0], v[-1] = (x[1] - x[0]) / dt, (x[-1] - x[-2]) / dt
    a[0], a[-1] = a[1], a[-2]
    return v, a


def align_current(current: np.ndarray) -> np.ndarray:
    """Mean of currents k−1 and k: the current that belongs to a central difference at k.

    Parameters
    ----------
    current : ndarray, shape (N,)
        Currents held over ``[t_k, t_k+1)``.

    Returns
    -------
    ndarray, shape (N,)
        ``(i[k−1] + i[k]) / 2``, and ``i[0]`` at k = 0.
    """
    i = np.asarray(current, dtype=float)
    out = np.empty_like(i)
    out[1:] = 0.5 * (i[1:] + i[:-1])
    out[0] = i[0]
    return out


def held_from_sampled(current: np.ndarray) -> np.ndarray:
    """The current held over each interval [t_k, t_k+1) from currents sampled at the
    instants (mean of samples k and k+1): the input of the zero-order-hold models when a
    log's current is ``sampled`` (a joined or resampled current, a data logger's).

    Parameters
    ----------
    current : ndarray, shape (N,)
        Currents sampled at t_k.

    Returns
    -------
    ndarray, shape (N,)
        ``(i[k] + i[k+1]) / 2``, and ``i[N−1]`` for the last interval.
    """
    i = np.asarray(current, dtype=float)
    out = i.copy()
    out[:-1] = 0.5 * (i[:-1] + i[1:])
    return out
