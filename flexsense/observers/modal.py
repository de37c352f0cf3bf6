"""A linear recursion ``x[k+1] = F x[k] + G u[k]`` run mode by mode (the steady-state
Kalman filter's and the RTS smoother's hot path, :mod:`.kalman`, :mod:`.smoother`)."""

from __future__ import annotations

import numpy as np
import scipy.signal

__all__ = ["ModalRecursion", "real_product"]


class ModalRecursion:
    """``x[k+1] = F x[k] + G u[k]`` in eigenvector coordinates: one lfilter per mode.

    F is real, so its eigenvalues come in conjugate pairs and, for real inputs and a real
    initial state, the modal state of each pair's second member is the conjugate of the
    first: only real modes and one member of each pair are run, the pair weighted 2 in
    the (real) output. When F is too close to defective for its eigenvectors to be
    trusted (condition number above 1e8: repeated poles, as a rigid axis with a very fine
    encoder gives), the same recursion runs sample by sample instead (slower, same result).

    Parameters
    ----------
    f : ndarray, shape (n, n)
        F.
    g : ndarray, shape (n, m)
        G.
    """

    def __init__(self, f: np.ndarray, g: np.ndarray) -> None:
        self._f, self._g = f, g
        lam, v = np.linalg.eig(f)
        self.modal = bool(np.linalg.cond(v) <= 1e8)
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
            drive = self._g @ u
            out = np.empty_like(drive)
            x = self.x
            for k in range(drive.shape[1]):
                nxt = self._f @ x + drive[:, k]
                out[:, k] = nxt if after else x
                x = nxt
            self.x = x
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
    return np.hstack([m.real, -m.imag]) @ np.vstack([x.real, x.imag])
