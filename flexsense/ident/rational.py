"""A rational model of a measured motor response, and the chain's natural frequencies it
shows: the resonances and anti-resonances of :mod:`flexsense.plant.inverse_modes`, heavily
damped modes included (a peak-picker misses those).

The motor's response of an N-mass chain, ``H(s) = k_t X/T``, times ``s²/k_t``, is
``G(s) = N(s)/D(s)`` with numerator and denominator of degree ``2n`` (n = N − 1 springs):
``1/J_total`` far below the modes, ``1/J_m`` far above them, the roots of D the free
chain's poles, those of N the chain's with the motor clamped. The coefficients are fitted
by the Sanathanan–Koerner iteration: the linear least squares ``Σ w |N(jω) − G D(jω)|² /
|D_prev(jω)|²``, each bin relative to ``|G|`` (so that a resonance and an anti-resonance
count alike) and weighted by its coherence, repeated with the last denominator until it
settles; ``s`` is scaled by the band's top so that the powers stay in range. A root pair's
natural frequency is the square root of the product of its two roots (a complex pair's
modulus; two real roots where a mode is overdamped).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import IdentificationError
from ..records import Record

__all__ = ["RationalFit", "fit_rational", "natural_frequencies", "SK_ITERATIONS"]

#: Sanathanan–Koerner iterations (the denominator settles in a few).
SK_ITERATIONS = 12


@dataclass(frozen=True)
class RationalFit(Record):
    """``G(s) = N(s)/D(s)`` fitted to a response.

    Attributes
    ----------
    springs : int
        n: both polynomials of degree 2n.
    resonances, anti_resonances : tuple of float
        The natural frequencies of D's and N's root pairs [rad/s], ascending.
    damping_ratios : tuple of float
        Of D's root pairs, in the same order.
    low_gain, high_gain : float
        ``G`` far below and far above the modes: ``1/J_total`` and ``1/J_m`` of a chain.
    cost : float
        The weighted sum of squared relative residuals at the last iteration.
    n_bins : int
    """

    springs: int
    resonances: tuple[float, ...]
    anti_resonances: tuple[float, ...]
    damping_ratios: tuple[float, ...]
    low_gain: float
    high_gain: float
    cost: float
    n_bins: int

    @property
    def bic(self) -> float:
        """The Bayesian information criterion (the residuals taken as Gaussian with one
        unknown variance): ``n ln(cost/n) + p ln n`` over the 2F real residuals and the
        4n + 1 coefficients."""
        n = 2 * self.n_bins
        return n * math.log(max(self.cost, 1e-300) / n) + (4 * self.springs + 1) * math.log(n)


def natural_frequencies(roots: np.ndarray) -> tuple[list[float], list[float]]:
    """The natural frequencies and damping ratios of a polynomial's roots taken in pairs:
    each complex pair, and the real roots in ascending pairs (an overdamped mode).

    Parameters
    ----------
    roots : ndarray of complex, shape (2n,)

    Returns
    -------
    frequencies, damping_ratios : list of float
        Ascending by frequency; NaN for a real root left without a partner.
    """
    complex_ = [r for r in roots if r.imag > 1e-9 * max(abs(r), 1.0)]
    real = sorted(abs(r.real) for r in roots if abs(r.imag) <= 1e-9 * max(abs(r), 1.0))
    pairs = [(abs(r), -r.real / abs(r)) for r in complex_]
    for a, b in zip(real[0::2], real[1::2]):
        pairs.append((math.sqrt(a * b), 0.5 * (a + b) / math.sqrt(a * b)))
    if len(real) % 2:
        pairs.append((math.nan, math.nan))
    pairs.sort(key=lambda p: (math.isnan(p[0]), p[0]))
    return [p[0] for p in pairs], [p[1] for p in pairs]


def fit_rational(frequency: np.ndarray, g: np.ndarray, weight: np.ndarray, springs: int
                 ) -> RationalFit:
    """``N/D`` of degree ``2 springs`` fitted to ``g`` at ``frequency`` (module notes).

    Parameters
    ----------
    frequency : ndarray, shape (F,)
        [rad/s], positive.
    g : ndarray of complex, shape (F,)
        The response times ``s²/k_t`` [1/(kg·m²)].
    weight : ndarray, shape (F,)
        Each bin's weight (>= 0).
    springs : int
        n >= 1.

    Returns
    -------
    RationalFit

    Raises
    ------
    IdentificationError
        Fewer bins than twice the coefficients, or a least squares that is singular.
    """
    w = np.asarray(frequency, dtype=float)
    g = np.asarray(g, dtype=complex)
    degree = 2 * springs
    if w.size < 2 * (2 * degree + 1):
        raise IdentificationError(f"rational fit: {w.size} bins for {2 * degree + 1} "
                                  f"coefficients; record a longer or broader log")
    scale = float(w.max())
    powers = (1j * w[:, None] / scale) ** np.arange(degree + 1)[None, :]
    relative = np.sqrt(np.maximum(weight, 0.0)) / np.maximum(np.abs(g), 1e-300)
    previous = np.ones(w.size, dtype=complex)
    b = np.zeros(degree + 1)
    for _ in range(SK_ITERATIONS):
        rows = (relative / np.abs(previous))[:, None]
        # unknowns: a_0..a_2n, b_1..b_2n (b_0 = 1): N − G (D − 1) = G
        lhs = np.hstack([powers, -g[:, None] * powers[:, 1:]]) * rows
        rhs = g * rows[:, 0]
        a_b, *_ = np.linalg.lstsq(np.vstack([lhs.real, lhs.imag]),
                                  np.concatenate([rhs.real, rhs.imag]), rcond=None)
        a, b = a_b[:degree + 1], np.concatenate([[1.0], a_b[degree + 1:]])
        previous = powers @ b
    if not np.all(np.isfinite(a_b)):
        raise IdentificationError("rational fit: the least squares is singular")
    residual = (powers @ a - g * previous) * relative / np.abs(previous)
    poles = np.roots(b[::-1]) * scale
    zeros = np.roots(a[::-1]) * scale
    fp, zp = natural_frequencies(poles)
    fz, _ = natural_frequencies(zeros)
    return RationalFit(springs, tuple(fp), tuple(fz), tuple(zp), float(a[0] / b[0]),
                       float(a[-1] / b[-1]), float(np.sum(np.abs(residual) ** 2)), int(w.size))
