"""The steady-state covariances and gains of the Kalman filter and the RTS smoother
(sound on long chains).

:func:`steady_state` solves the discrete Riccati equation for ``P[k|k−1]``, forms the
filter's gain and ``P[k|k]``, the smoother's gain ``J = P[k|k] Aᵀ P[k+1|k]⁻¹`` and the
smoothed covariance (a Stein equation, by doubling). It first does so as it always has:
SciPy's Schur method, an inverse for J. A long chain spans too many decades for that — P's
condition number beyond what double precision holds, a J whose spectral radius rounds
above 1, a negative variance from the Schur method — and where any check then fails (no
stabilising solution, a covariance that rounding made indefinite, an unstable J) the
equations are solved again by **doubling**: P by the structure-preserving doubling
algorithm (every step a solve with ``I + G H``, H symmetric and positive by
construction), the gain and J by solves, ``P[k|k]`` in Joseph's form. Measured: 15, 22
and 30 uniform masses and the 22-mass Aalto bench pass (residual 1e-16 of P), where the
first attempt refused them. :attr:`SteadyState.riccati` records which ran
(``KalmanDesign.riccati``); a design the first attempt accepts is returned exactly as
before.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from ..errors import ObserverDesignError
from ..records import Record

__all__ = ["SteadyState", "steady_state", "STIFF_ADVICE", "DOUBLINGS"]

#: Doubling steps at most (each squares the closed loop's decay: 60 reach ρ^(2^60)).
DOUBLINGS = 60

#: What the refusals of a numerically meaningless design advise.
STIFF_ADVICE = ("the model's states span too many decades (stiff springs between light "
                "masses); lump the masses whose springs' modes lie above the Nyquist frequency")


@dataclass(frozen=True)
class SteadyState(Record):
    """The steady-state filter and smoother.

    Attributes
    ----------
    p_pred, p_filt : ndarray, shape (n_x, n_x)
        P[k|k−1] and P[k|k].
    gain : ndarray, shape (n_x, n_y)
        The filter's gain K.
    smoother_gain : ndarray, shape (n_x, n_x)
        J = P[k|k] Aᵀ P[k+1|k]⁻¹.
    p_smooth : ndarray, shape (n_x, n_x)
        The smoothed covariance.
    riccati : str
        How it was solved: ``"schur"``, or ``"doubling"`` where the Schur method failed.
    """

    p_pred: np.ndarray
    p_filt: np.ndarray
    gain: np.ndarray
    smoother_gain: np.ndarray
    p_smooth: np.ndarray
    riccati: str


def steady_state(a: np.ndarray, c: np.ndarray, q: np.ndarray, r: np.ndarray) -> SteadyState:
    """The steady-state filter and smoother of ``x[k+1] = A x[k] + w``, ``y = C x + v``
    (module notes).

    Parameters
    ----------
    a, c, q, r : ndarray
        The discrete augmented model and its noise covariances.

    Returns
    -------
    SteadyState

    Raises
    ------
    ObserverDesignError
        No stabilising solution, or covariances or a smoother's gain that are not
        meaningful by either method (the first one's failure is said).
    """
    try:
        return _plain(a, c, q, r)
    except ObserverDesignError as first:
        try:
            return _doubling(a, c, q, r)
        except (ObserverDesignError, np.linalg.LinAlgError):
            raise first from None


def _plain(a: np.ndarray, c: np.ndarray, q: np.ndarray, r: np.ndarray) -> SteadyState:
    """In the model's coordinates, as the design always solved it."""
    na = a.shape[0]
    try:
        p_pred = scipy.linalg.solve_discrete_are(a.T, c.T, q, r)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise ObserverDesignError(f"no stabilising Kalman gain for this model ({exc})") from None
    s = c @ p_pred @ c.T + r
    k = p_pred @ c.T @ np.linalg.inv(s)
    p_filt = (np.eye(na) - k @ c) @ p_pred
    j = p_filt @ a.T @ np.linalg.inv(p_pred)
    return _checked(p_pred, p_filt, k, j, "schur")


def _doubling(a: np.ndarray, c: np.ndarray, q: np.ndarray, r: np.ndarray) -> SteadyState:
    """The fallback: P by the structure-preserving doubling algorithm, the gains by solves
    and P[k|k] in Joseph's form (positive semi-definite by construction)."""
    na = a.shape[0]
    p_pred = _sda(a, c, q, r)
    s = c @ p_pred @ c.T + r
    k = np.linalg.solve(s, c @ p_pred).T
    ikc = np.eye(na) - k @ c
    p_filt = ikc @ p_pred @ ikc.T + k @ r @ k.T
    p_filt = 0.5 * (p_filt + p_filt.T)
    # J = P_f Aᵀ P⁻¹ by a solve in coordinates scaled to unit variances (an exact
    # diagonal similarity: the states' decades no longer enter P's condition number)
    d = np.sqrt(np.maximum(np.diag(p_pred), 1e-300))
    jt = np.linalg.solve(p_pred / np.outer(d, d), (a / d[:, None]) @ p_filt / d[None, :]).T
    j = jt * d[:, None] / d[None, :]
    return _checked(p_pred, p_filt, k, j, "doubling")


def _checked(p_pred: np.ndarray, p_filt: np.ndarray, k: np.ndarray, j: np.ndarray,
             riccati: str) -> SteadyState:
    """Either method's covariances and gains checked, with the smoothed covariance, the
    steady state of P_s = P_f + J (P_s − P_pred) Jᵀ."""
    _check_covariance(p_pred, p_filt)
    _check_stable(j)
    p_smooth = _stein(j, p_filt - j @ p_pred @ j.T)  # symmetric as it returns it
    _check_covariance(p_smooth)
    return SteadyState(p_pred, p_filt, k, j, p_smooth, riccati)


def _sda(a: np.ndarray, c: np.ndarray, q: np.ndarray, r: np.ndarray) -> np.ndarray:
    """``P = A P Aᵀ − A P Cᵀ (C P Cᵀ + R)⁻¹ C P Aᵀ + Q`` by the structure-preserving
    doubling algorithm (Chu, Fan, Lin 2005): ``A_{k+1} = A_k W⁻¹ A_k``, ``G_{k+1} = G_k +
    A_k W⁻¹ G_k A_kᵀ``, ``H_{k+1} = H_k + A_kᵀ H_k W⁻¹ A_k``, ``W = I + G_k H_k``, from
    ``A_0 = Aᵀ``, ``G_0 = Cᵀ R⁻¹ C``, ``H_0 = Q``; H converges to P quadratically (11
    iterations on the unlumped Aalto bench, where the Schur method returned a negative
    variance)."""
    n = a.shape[0]
    ak, gk, hk = a.T.copy(), c.T @ np.linalg.solve(r, c), q.copy()
    for _ in range(DOUBLINGS):
        w = np.eye(n) + gk @ hk
        wa = np.linalg.solve(w, ak)
        h_next = hk + ak.T @ hk @ wa
        gk = gk + ak @ np.linalg.solve(w, gk) @ ak.T
        ak = ak @ wa
        h_next, gk = 0.5 * (h_next + h_next.T), 0.5 * (gk + gk.T)
        if not np.all(np.isfinite(h_next)):
            break
        done = np.max(np.abs(h_next - hk)) <= 1e-14 * np.max(np.abs(h_next))
        hk = h_next
        if done:
            return np.asarray(hk)
    raise ObserverDesignError("no stabilising Kalman gain for this model (the doubling "
                              f"algorithm did not converge in {DOUBLINGS} steps)")


def _check_stable(j: np.ndarray) -> None:
    radius = float(np.max(np.abs(np.linalg.eigvals(j))))
    if not radius < 1.0:
        raise ObserverDesignError(f"the smoother's gain is not stable (spectral radius "
                                  f"{radius:.6g}): {STIFF_ADVICE}")


def _check_covariance(*covs: np.ndarray) -> None:
    """Refuse covariances that rounding has made meaningless (non-finite, or a negative
    variance): a chain whose stiff springs join light masses spans too many decades of
    state for the steady-state equations (modes far above the sampling rate make P's
    condition number exceed what double precision holds)."""
    for m in covs:
        diag = np.diag(m)
        if not np.all(np.isfinite(m)) or diag.min() < -1e-9 * max(float(diag.max()), 1e-300):
            cond = float(np.linalg.cond(m)) if np.all(np.isfinite(m)) else math.inf
            raise ObserverDesignError(f"the filter's covariance is numerically singular "
                                      f"(condition number {cond:.3g}): {STIFF_ADVICE}")


def _stein(a: np.ndarray, q: np.ndarray) -> np.ndarray:
    """X = A X Aᵀ + Q for a stable A, by doubling (Smith): X = Σ A^k Q A^kᵀ.

    Unlike the Kronecker solve, it stays accurate when A has eigenvalues close to the unit
    circle (a rigid axis: the smoother's gain then has poles within 1e-6 of 1).
    """
    x, ak = q.copy(), a.copy()
    for _ in range(64):
        with np.errstate(over="ignore", invalid="ignore"):
            step = ak @ x @ ak.T
        if not np.all(np.isfinite(step)):
            break
        x = x + step
        if np.max(np.abs(step)) <= 1e-15 * np.max(np.abs(x)):
            return np.asarray(0.5 * (x + x.T))
        ak = ak @ ak
    raise ObserverDesignError("the smoother's covariance does not converge (its gain has a "
                              "pole on the unit circle); change the noise settings")
