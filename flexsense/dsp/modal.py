"""A linear recursion ``x[k+1] = F x[k] + G u[k]`` run mode by mode: the hot path of the
steady-state Kalman filter and the RTS smoother (:mod:`flexsense.observers.kalman`,
:mod:`flexsense.observers.smoother`) and of the model fit's simulation
(:mod:`flexsense.ident.modal_runner`).

Where F's eigenvector basis is too ill-conditioned to be trusted it runs as a blocked
scan instead (:func:`blocked_scan`): exact, no basis, vectorised across blocks — the long
chains' smoother gain (22 uniform masses: condition number 1e12) and a rigid axis with a very fine
encoder (repeated poles) take it.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.signal

__all__ = ["ModalRecursion", "real_product", "blocked_scan", "MAX_EIGENVECTOR_CONDITION"]

#: Above this condition number of F's eigenvector basis the recursion runs as a blocked
#: scan (the modal form would lose the condition number times the rounding).
MAX_EIGENVECTOR_CONDITION = 1e8


class ModalRecursion:
    """``x[k+1] = F x[k] + G u[k]`` in eigenvector coordinates: one lfilter per mode.

    F is real, so its eigenvalues come in conjugate pairs and, for real inputs and a real
    initial state, the modal state of each pair's second member is the conjugate of the
    first: only real modes and one member of each pair are run, the pair weighted 2 in
    the (real) output. When F is too close to defective for its eigenvectors to be
    trusted (condition number above ``max_condition``: repeated poles, as a rigid axis
    with a very fine encoder gives, or a long chain's smoother gain), the same recursion
    runs as a blocked scan instead (:func:`blocked_scan`: slower, exact); :attr:`modal`
    says which.

    Parameters
    ----------
    f : ndarray, shape (n, n)
        F.
    g : ndarray, shape (n, m)
        G.
    max_condition : float, optional
        The largest condition number of F's eigenvector basis run in modal form (default
        :data:`MAX_EIGENVECTOR_CONDITION`).
    """

    def __init__(self, f: np.ndarray, g: np.ndarray, max_condition: float = MAX_EIGENVECTOR_CONDITION
                 ) -> None:
        self._f, self._g = f, g
        finite = bool(np.all(np.isfinite(f)))
        lam, v = np.linalg.eig(f) if finite else (np.zeros(0), np.eye(0))
        self.modal = finite and bool(np.all(np.isfinite(v))) and bool(
            np.linalg.cond(v) <= max_condition)
        self.x = np.zeros(f.shape[0])
        if not self.modal:
            return
        tol = 1e-12 * max(1.0, float(np.max(np.abs(lam))))
        keep = np.flatnonzero(lam.imag >= -tol)
        self._weight = np.where(np.abs(lam[keep].imag) > tol, 2.0, 1.0)
        self._v = v
        self.lam = lam[keep]
        self.vw = v[:, keep] * self._weight
        self.vinv_g = np.linalg.solve(v, g.astype(complex))[keep]
        self._keep = keep
        self.z = np.zeros(keep.size, dtype=complex)

    def reset(self, x0: np.ndarray | None = None) -> None:
        """Start again from ``x0``.

        Parameters
        ----------
        x0 : ndarray of shape (n,), optional
            The state (default zero).
        """
        x0 = np.zeros(self._f.shape[0]) if x0 is None else np.asarray(x0, dtype=float)
        self.x = x0.copy()
        if self.modal:
            self.z = np.linalg.solve(self._v, x0.astype(complex))[self._keep]

    def snapshot(self) -> np.ndarray:
        """The recursion's state, to :meth:`restore` later (to run a chunk again).

        Returns
        -------
        ndarray
        """
        return (self.z if self.modal else self.x).copy()

    def restore(self, saved: np.ndarray) -> None:
        """Return to a state taken by :meth:`snapshot`.

        Parameters
        ----------
        saved : ndarray
        """
        if self.modal:
            self.z = saved.copy()
        else:
            self.x = saved.copy()

    def step(self, u: np.ndarray) -> np.ndarray:
        """Return x[k], then advance with u[k].

        Parameters
        ----------
        u : ndarray, shape (m,)

        Returns
        -------
        ndarray, shape (n,)
        """
        if not self.modal:
            x = self.x
            self.x = self._f @ x + self._g @ u
            return x
        x = (self.vw @ self.z).real
        self.z = self.vinv_g @ u + self.lam * self.z
        return x

    def run(self, u: np.ndarray, after: bool = False) -> np.ndarray:
        """x[k] (or, with ``after``, x[k+1]) for every row u[k] of ``u``; the state
        advances past the last row.

        Parameters
        ----------
        u : ndarray, shape (N, m)
        after : bool, optional

        Returns
        -------
        ndarray, shape (N, n)
        """
        return self.run_rows(np.ascontiguousarray(u.T), after).T

    def run_rows(self, u: np.ndarray, after: bool = False) -> np.ndarray:
        """:meth:`run` with time on axis 1 (the layout lfilter and the products want, so
        nothing is transposed or copied).

        Parameters
        ----------
        u : ndarray, shape (m, N)
        after : bool, optional

        Returns
        -------
        ndarray, shape (n, N)
        """
        if not self.modal:
            out, self.x = blocked_scan(self._f, self._g @ u, self.x, after)
            return out
        h = self.vinv_g @ u
        for j, lam in enumerate(self.lam):
            if after:  # b = [1], a = [1, −λ], zi = λ z[0]: the output is z[k+1]
                h[j], zf = scipy.signal.lfilter([1.0], [1.0, -lam], h[j], zi=[lam * self.z[j]])
                self.z[j] = h[j, -1]
            else:      # b = [0, 1], a = [1, −λ]: the filter's state is z[k] itself (zi = z[0])
                h[j], zf = scipy.signal.lfilter([0.0, 1.0], [1.0, -lam], h[j], zi=[self.z[j]])
                self.z[j] = zf[0]
        return real_product(self.vw, h)

    @property
    def state(self) -> np.ndarray:
        """The current state x[k]."""
        if not self.modal:
            return self.x
        return (self.vw @ self.z).real


def real_product(m: np.ndarray, x: np.ndarray) -> np.ndarray:
    """``(m @ x).real`` for a few complex rows m and long complex signals x, as one real
    product ``[Re m, −Im m] @ [Re x; Im x]``: measured 2.3× faster than the complex product
    here, and — unlike it, whose blocking rounds a sample differently with the length of
    x — it gives the same numbers for a log run in chunks as in one piece.

    Parameters
    ----------
    m : ndarray of complex, shape (n, k)
    x : ndarray of complex, shape (k, N)

    Returns
    -------
    ndarray, shape (n, N)
    """
    return np.asarray(np.hstack([m.real, -m.imag]) @ np.vstack([x.real, x.imag]))


def blocked_scan(f: np.ndarray, drive: np.ndarray, x0: np.ndarray, after: bool = False
                 ) -> tuple[np.ndarray, np.ndarray]:
    """``x[k+1] = F x[k] + drive[:, k]`` from ``x0`` without a basis: the log cut into B
    blocks of L ≈ √N samples, every block run from zero at once (L vectorised steps of a
    (B, n) @ (n, n) product), the blocks' starts chained (B matrix–vector steps with
    F^L), and each block's free response ``F^j start`` added (L more vectorised steps).
    Exact up to rounding for any F whose powers stay bounded (the stable or marginal F
    of a filter or a smoother); O(N n²) work in O(√N) Python steps.

    Parameters
    ----------
    f : ndarray, shape (n, n)
    drive : ndarray, shape (n, N)
    x0 : ndarray, shape (n,)
    after : bool, optional
        Return x[k+1] instead of x[k].

    Returns
    -------
    states : ndarray, shape (n, N)
        x[k] (or x[k+1]) for k = 0..N−1.
    final : ndarray, shape (n,)
        x[N], the state after the last input.
    """
    n, count = drive.shape
    if count == 0:
        return np.empty((n, 0)), np.asarray(x0, dtype=float).copy()
    length = max(1, math.ceil(math.sqrt(count)))
    blocks = math.ceil(count / length)
    padded = np.zeros((n, blocks * length))
    padded[:, :count] = drive
    steps = np.ascontiguousarray(padded.reshape(n, blocks, length).transpose(2, 1, 0))
    ft = f.T
    out = np.empty((length, blocks, n))
    s = np.zeros((blocks, n))
    for j in range(length):  # every block from zero
        if not after:
            out[j] = s
        s = s @ ft + steps[j]
        if after:
            out[j] = s
    starts = np.empty((blocks, n))
    starts[0] = x0
    power = np.linalg.matrix_power(f, length)
    for b in range(1, blocks):  # the blocks' true starts, chained
        starts[b] = power @ starts[b - 1] + s[b - 1]
    c = starts
    for j in range(length):  # each block's free response F^j start (F^{j+1} after)
        if after:
            c = c @ ft
        out[j] += c
        if not after:
            c = c @ ft
    states = out.transpose(2, 1, 0).reshape(n, blocks * length)[:, :count]
    final = states[:, -1].copy() if after else f @ states[:, -1] + drive[:, -1]
    return np.ascontiguousarray(states), final
