"""Discrete LTI building blocks with two faces: streaming ``step`` and batch ``run``.

Every causal observer in flexsense is built from :class:`DiscreteFilter` objects: a SISO
filter ``b(z⁻¹)/a(z⁻¹)`` and its state. ``run`` hands whole arrays to
:func:`scipy.signal.lfilter` (C code); ``step`` runs the same transposed direct-form-II
recursion in Python for one sample. Both use the same coefficients, in the same order, on
the same state, so they agree to rounding and can be mixed freely: a ``run`` over the
first half of a log followed by ``step`` over the rest gives the same numbers as either
alone. The observers' filters are of order four at most, where the polynomial form is
well conditioned (a cascade of sections is not needed, and ``tf2sos`` would drop the
one-sample delay of a ZOH path).

Continuous designs are discretised path by path (:func:`discretize_tf`): ``"zoh"`` for the
motor current, which the drive holds over each sample interval (exact), and
``"foh"`` (first-order hold: exact when the signal is linear between its samples) for
sampled signals such as velocities, positions and torque estimates.
"""

from __future__ import annotations

import math
import warnings
from typing import Literal

import numpy as np
import scipy.signal
from numpy.typing import ArrayLike

from ..errors import DataError, ObserverDesignError

__all__ = ["DiscreteFilter", "discretize_tf", "check_gain", "check_sample"]

Method = Literal["zoh", "foh"]


def check_sample(**values: float | np.ndarray) -> None:
    """Refuse a sample that is not finite before it reaches an estimator's state (one NaN
    would stay in it for good); the state is left as it was.

    Parameters
    ----------
    **values : float or ndarray
        The sample's inputs by name.

    Raises
    ------
    DataError
        Naming the first input that is not finite.

    Examples
    --------
    >>> from flexsense.dsp.filters import check_sample
    >>> check_sample(current=0.1, position=2.0)
    """
    for name, value in values.items():
        if not np.all(np.isfinite(np.asarray(value, dtype=float))):
            raise DataError(f"{name}: expected a finite sample, found "
                            f"{np.asarray(value).tolist()!r}; the estimator's state is "
                            f"unchanged")


def check_gain(name: str, value: float, dt: float, *, limit: float = 0.5) -> float:
    """Validate an observer cut-off [rad/s] against the sample interval.

    Parameters
    ----------
    name : str
        The option's name, for the message.
    value : float
        The cut-off [rad/s].
    dt : float
        Sample interval [s].
    limit : float, optional
        Largest admissible ``value·dt`` (default 0.5).

    Returns
    -------
    float
        ``value`` as a float.

    Raises
    ------
    ObserverDesignError
        If ``dt`` is not a positive number, the cut-off not a finite number > 0, or
        ``value·dt`` exceeds ``limit``
        (the discrete filter would no longer approximate the continuous observer; at
        ``value·dt`` above π it aliases).
    """
    if isinstance(dt, bool) or not isinstance(dt, (int, float, np.integer, np.floating)) \
            or not (math.isfinite(dt) and dt > 0):
        raise ObserverDesignError(f"dt: expected a sample interval > 0 s, found {dt!r}")
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) \
            or not math.isfinite(value):
        raise ObserverDesignError(f"{name}: expected a finite number in rad/s, found {value!r}")
    if value <= 0:
        raise ObserverDesignError(f"{name}: must be > 0 rad/s, found {value!r}")
    if value * dt > limit:
        raise ObserverDesignError(
            f"{name}: {value:g} rad/s is too fast for the sample interval {dt:g} s "
            f"({name}·dt = {value * dt:.3g}, expected at most {limit:g}); lower {name} to at "
            f"most {limit / dt:.4g} rad/s or sample faster"
        )
    return float(value)


def discretize_tf(num: ArrayLike, den: ArrayLike, dt: float, method: Method
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Discrete ``(b, a)`` in powers of z⁻¹ of the continuous ``num(s)/den(s)``.

    Parameters
    ----------
    num, den : sequence of float
        Polynomial coefficients in s, highest power first; ``len(num) <= len(den)``.
    dt : float
        Sample interval [s].
    method : {"zoh", "foh"}

    Returns
    -------
    b, a : ndarray, same length, ``a[0] = 1``
        A one-sample delay (ZOH of a strictly proper filter) is a leading zero of ``b``.
    """
    n_s = np.trim_zeros(np.atleast_1d(np.asarray(num, dtype=float)), "f")
    d_s = np.atleast_1d(np.asarray(den, dtype=float))
    if not np.any(n_s):
        return np.zeros(1), np.ones(1)
    if d_s.size == 1:
        return n_s / d_s, np.ones(1)
    with warnings.catch_warnings():
        # ZOH leaves a round-off leading numerator term where the exact one is zero;
        # scipy warns about it, and it is cleaned just below.
        warnings.simplefilter("ignore", scipy.signal.BadCoefficients)
        numd, dend, _ = scipy.signal.cont2discrete((n_s, d_s), dt, method=method)
    numd = np.atleast_1d(np.squeeze(numd)).astype(float)
    numd[np.abs(numd) < 1e-13 * np.abs(numd).max()] = 0.0
    dend = np.atleast_1d(np.squeeze(dend)).astype(float)
    numd = np.concatenate([np.zeros(dend.size - numd.size), numd])
    return numd / dend[0], dend / dend[0]


class DiscreteFilter:
    """A SISO discrete filter ``b(z⁻¹)/a(z⁻¹)`` and its state.

    ``run`` is :func:`scipy.signal.lfilter` (transposed direct form II, in C); ``step``
    is the same recursion for one sample, so the two agree to rounding.

    Parameters
    ----------
    b, a : array_like
        Coefficients in powers of z⁻¹; ``a[0]`` must be non-zero.

    Raises
    ------
    ObserverDesignError
        Coefficients that are not 1-D, or ``a[0] = 0``.
    """

    def __init__(self, b: ArrayLike, a: ArrayLike) -> None:
        bb = np.atleast_1d(np.asarray(b, dtype=float))
        aa = np.atleast_1d(np.asarray(a, dtype=float))
        if bb.ndim != 1 or aa.ndim != 1 or aa[0] == 0:
            raise ObserverDesignError("filter: expected 1-D b and a with a[0] != 0")
        size = max(bb.size, aa.size)
        self.b = np.concatenate([bb, np.zeros(size - bb.size)]) / aa[0]
        self.a = np.concatenate([aa, np.zeros(size - aa.size)]) / aa[0]
        self._b = [float(v) for v in self.b]
        self._a = [float(v) for v in self.a]
        self.state = np.zeros(size - 1)

    @classmethod
    def from_tf(cls, num: ArrayLike, den: ArrayLike, dt: float,
                method: Method) -> DiscreteFilter:
        """Discretise a continuous transfer function (see :func:`discretize_tf`)."""
        return cls(*discretize_tf(num, den, dt, method))

    @property
    def order(self) -> int:
        return self.state.size

    def reset(self) -> None:
        """Return to rest (zero state)."""
        self.state = np.zeros_like(self.state)

    def step(self, x: float) -> float:
        """Filter one sample; updates the state.

        Parameters
        ----------
        x : float
            The input sample.

        Returns
        -------
        float
            The output sample.
        """
        check_sample(x=x)
        b, a, z = self._b, self._a, self.state
        v = float(x)
        if z.size == 0:
            return b[0] * v
        y = b[0] * v + z[0]
        last = z.size - 1
        for i in range(last):
            z[i] = z[i + 1] + b[i + 1] * v - a[i + 1] * y
        z[last] = b[last + 1] * v - a[last + 1] * y
        return float(y)

    def run(self, x: np.ndarray) -> np.ndarray:
        """Filter an array (time on axis 0) from the current state; updates the state.

        Parameters
        ----------
        x : ndarray, shape (N,)
            Input samples.

        Returns
        -------
        ndarray, shape (N,)
            Output samples; equal to :meth:`step` over the same samples to rounding.
        """
        x = np.asarray(x, dtype=float)
        if self.state.size == 0:
            return np.asarray(self._b[0] * x)
        y, self.state = scipy.signal.lfilter(self.b, self.a, x, zi=self.state)
        return np.asarray(y)
