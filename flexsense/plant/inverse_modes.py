"""The chain that has given resonances and anti-resonances at the motor: the inverse
eigenvalue problem of a spring–mass chain (Gladwell, *Inverse Problems in Vibration*,
ch. 4).

The motor's driving-point receptance of a free chain of N masses, undamped, is
``X/T = Σ_p φ_1p² / (λ_p − ω²)`` over its modes (``λ_0 = 0``, the rigid one), with
``φ`` normalised by the mass matrix. Its poles are the free chain's resonances ``λ_p``,
its zeros the anti-resonances ``μ_j`` (the chain's modes with the motor clamped), and far
above every mode it is the motor alone, ``−1/(J_m ω²)``. So, with ``λ = ω²``,
``X/T = −(1/J_m) Π_j (λ − μ_j) / (λ Π_p (λ − λ_p))``, and each mode's share of the motor's
coordinate, ``u_1p² = J_m φ_1p²``, is its residue times J_m: positive exactly when the two
sets interlace, ``μ_1 < λ_1 < μ_2 < … < μ_n < λ_n``. Those shares and the λ are the
spectral data of the chain's Jacobi matrix ``A = M^{−1/2} K M^{−1/2}``, which the Lanczos
recursion rebuilds uniquely from them; its null vector is ``√m`` (the rigid mode), which
gives the masses, and its off-diagonal ``−k_i / √(m_i m_{i+1})`` the springs. The motor's
inertia fixes the scale; the total inertia follows, ``J_m Π λ_p / Π μ_j``.

A free chain without gears, dampers or friction to the frame: a gear's stage comes out as
its reflected inertia and stiffness.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ..errors import ConfigError

__all__ = ["chain_from_modes", "mode_shares"]


def _checked(resonances: Sequence[float], anti_resonances: Sequence[float]
             ) -> tuple[np.ndarray, np.ndarray]:
    lam = np.asarray(resonances, dtype=float) ** 2
    mu = np.asarray(anti_resonances, dtype=float) ** 2
    if lam.ndim != 1 or lam.size == 0 or lam.shape != mu.shape:
        raise ConfigError(f"modes: expected as many anti-resonances as resonances (at least "
                          f"one), found {mu.size} and {lam.size}")
    if not (np.all(np.isfinite(lam)) and np.all(np.isfinite(mu)) and mu[0] > 0):
        raise ConfigError("modes: expected positive finite frequencies")
    order = np.empty(2 * lam.size)
    order[0::2], order[1::2] = mu, lam
    if np.any(np.diff(order) <= 0):
        pairs = ", ".join(f"{math.sqrt(m):.6g} < {math.sqrt(v):.6g}" for m, v in zip(mu, lam))
        raise ConfigError(f"modes: expected anti-resonances and resonances that interlace "
                          f"(each anti-resonance below its resonance and above the one "
                          f"before), found {pairs} [rad/s]")
    return lam, mu


def mode_shares(resonances: Sequence[float], anti_resonances: Sequence[float]) -> np.ndarray:
    """Each mode's share ``u_1p²`` of the motor's coordinate (module notes): the rigid mode
    first, then the flexible ones; they sum to 1.

    Parameters
    ----------
    resonances, anti_resonances : sequence of float
        The free chain's flexible resonances and its modes with the motor clamped [rad/s],
        ascending and interlaced.

    Returns
    -------
    ndarray, shape (n + 1,)

    Raises
    ------
    ConfigError
        Unequal counts, a frequency that is not positive and finite, or sets that do not
        interlace.
    """
    lam, mu = _checked(resonances, anti_resonances)
    shares = np.empty(lam.size + 1)
    shares[0] = float(np.prod(mu / lam))
    for p, lp in enumerate(lam):
        others = np.delete(lam, p)
        shares[p + 1] = float(np.prod(lp - mu) / (lp * np.prod(lp - others)))
    return np.asarray(shares / shares.sum())


def _lanczos(values: np.ndarray, start: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The Jacobi matrix with eigenvalues ``values`` whose eigenvectors' first components
    are ``start`` (unit norm): its diagonal and off-diagonal, by the Lanczos recursion on
    ``diag(values)`` with full reorthogonalisation."""
    n = values.size
    basis = np.zeros((n, n))
    alpha, beta = np.zeros(n), np.zeros(n - 1)
    basis[:, 0] = start
    for i in range(n):
        w = values * basis[:, i]
        alpha[i] = basis[:, i] @ w
        w -= basis[:, :i + 1] @ (basis[:, :i + 1].T @ w)
        w -= basis[:, :i + 1] @ (basis[:, :i + 1].T @ w)
        if i < n - 1:
            beta[i] = float(np.linalg.norm(w))
            if beta[i] <= 1e-14 * max(float(values.max()), 1.0):
                raise ConfigError("modes: the spectral data do not determine a chain "
                                  "(a mode with no share at the motor)")
            basis[:, i + 1] = w / beta[i]
    return alpha, beta


def chain_from_modes(motor_inertia: float, resonances: Sequence[float],
                     anti_resonances: Sequence[float]
                     ) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """The free chain's inertias beyond the motor and its stiffnesses, from its resonances
    and anti-resonances at the motor and the motor's inertia (module notes).

    Parameters
    ----------
    motor_inertia : float
        J_m [kg·m²], the chain's first mass.
    resonances : sequence of float
        The n flexible resonances of the free chain [rad/s], ascending.
    anti_resonances : sequence of float
        The n anti-resonances of the motor's response (the chain's modes with the motor
        clamped) [rad/s], ascending, interlaced with the resonances (each below its own).

    Returns
    -------
    inertias : tuple of float
        The n masses beyond the motor [kg·m²].
    stiffness : tuple of float
        The n springs, the motor's first [N·m/rad].

    Raises
    ------
    ConfigError
        A motor inertia that is not positive, unequal counts, or sets that do not
        interlace.

    Examples
    --------
    >>> from flexsense.plant.inverse_modes import chain_from_modes
    >>> import math
    >>> # two equal masses of 1 on a spring of 100: resonance √200, anti-resonance √100
    >>> inertias, stiffness = chain_from_modes(1.0, [math.sqrt(200.0)], [10.0])
    >>> [round(inertias[0], 9), round(stiffness[0], 9)]
    [1.0, 100.0]
    """
    if not (math.isfinite(motor_inertia) and motor_inertia > 0):
        raise ConfigError(f"motor_inertia: expected a positive inertia, found {motor_inertia!r}")
    shares = mode_shares(resonances, anti_resonances)
    values = np.concatenate([[0.0], np.asarray(resonances, dtype=float) ** 2])
    alpha, beta = _lanczos(values, np.sqrt(shares))
    jacobi = np.diag(alpha) + np.diag(beta, 1) + np.diag(beta, -1)
    w, v = np.linalg.eigh(jacobi)
    rigid = v[:, int(np.argmin(np.abs(w)))]
    masses = motor_inertia * (rigid / rigid[0]) ** 2
    stiffness = beta * np.sqrt(masses[:-1] * masses[1:])
    return tuple(float(m) for m in masses[1:]), tuple(float(k) for k in stiffness)
