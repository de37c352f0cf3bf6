"""The output-error fit's simulation of the anchored chain, mode by mode (issue 19).

The sample of :func:`.anchored.chain_outputs` — Runge–Kutta over the sample, the inputs
interpolated between samples — is linear in the state and the inputs:
``x[k+1] = Φ(q) x[k] + G(q) u[k]``, ``y[k] = C(q) x[k]``. :func:`.anchored.chain_matrices`
gives ``Φ, G, C`` and their derivatives in the log-scales ``q`` as one CasADi function,
built once per chain structure (not per log length, as the sample-by-sample function
was). :class:`ChainRunner` runs the recursion as :class:`flexsense.dsp.modal.ModalRecursion`
(the estimators' runner): in the eigenbasis of ``Φ``, one first-order lfilter per mode,
so no Python loop runs over the samples. The Jacobian is exact, not a difference: the
sensitivity ``s_i = ∂x/∂q_i`` obeys the same recursion driven by
``∂Φ/∂q_i x[k] + ∂G/∂q_i u[k]``, and ``∂y/∂x0 = C Φ^k`` comes from the modes' powers.

Where the eigenvector basis is ill-conditioned (condition number above
:data:`MAX_BASIS_CONDITION`: near-repeated modes) the recursion runs as the exact blocked
scan (:func:`flexsense.dsp.modal.blocked_scan`) instead; :attr:`ChainRunner.runs` counts
which ran, and the fit reports it. Against the sample-by-sample CasADi recursion the
outputs and every Jacobian column agree to 5e-12 of their range (tested); a Jacobian
costs 0.5 s at 1 M samples and 3 masses, where CasADi's took 6.5 µs per sample (6.5 s)
and its construction 1–4 s per log length.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..dsp.modal import ModalRecursion
from ..plant.parameters import Chain
from .anchored import Family, chain_matrices

__all__ = ["ChainRunner", "MAX_BASIS_CONDITION"]

#: Above this condition number of Φ's eigenvector basis the blocked scan runs instead.
MAX_BASIS_CONDITION = 1e7


class ChainRunner:
    """The anchored chain's outputs (and their Jacobian) over a log, for the fit.

    Parameters
    ----------
    chain, dt, families, reflected, positions, shafts, torques, ground, substeps
        As :func:`.anchored.chain_outputs` (its ``n_samples`` is the log's, here any).
    """

    def __init__(self, chain: Chain, dt: float, families: Sequence[Family], *,
                 reflected: bool = True, positions: Sequence[int] = (),
                 shafts: Sequence[int] = (), torques: Sequence[int] = (),
                 ground: bool = False, substeps: int = 1) -> None:
        self._matrices = chain_matrices(chain, dt, families, reflected=reflected,
                                        positions=positions, shafts=shafts, torques=torques,
                                        ground=ground, substeps=substeps)
        self.runs = {"modal": 0, "blocked scan": 0}

    @property
    def runner(self) -> str:
        """Which recursion ran: ``modal``, ``blocked scan`` or both."""
        used = [name for name, count in self.runs.items() if count]
        return " and ".join(used) or "none"

    def outputs(self, q: np.ndarray, x0: np.ndarray, u: np.ndarray) -> np.ndarray:
        """The outputs at log-scales ``q`` from state ``x0`` driven by ``u``.

        Parameters
        ----------
        q : ndarray, shape (nq,)
            The free families' log-scales.
        x0 : ndarray, shape (2n,)
            The initial twist state.
        u : ndarray, shape (n_u, N)
            The inputs, one column per sample (as :func:`.anchored.chain_outputs`).

        Returns
        -------
        ndarray, shape (n_out, N)
        """
        phi, g, c = self._at(q)[:3]
        return c @ self._states(ModalRecursion(phi, g, MAX_BASIS_CONDITION), u, x0)

    def outputs_and_jacobian(self, q: np.ndarray, x0: np.ndarray, u: np.ndarray
                             ) -> tuple[np.ndarray, np.ndarray]:
        """The outputs and their Jacobian, as :func:`.anchored.chain_outputs` gives them.

        Parameters
        ----------
        q, x0, u
            As :meth:`outputs`.

        Returns
        -------
        y : ndarray, shape (n_out, N)
        jacobian : ndarray, shape (n_out N, nq + 2n)
            ``∂vec(yᵀ)/∂[q; x0]``.
        """
        phi, g, c, d_phi, d_g, d_c = self._at(q)
        nx, nq = phi.shape[0], q.size
        x = self._states(ModalRecursion(phi, g, MAX_BASIS_CONDITION), u, x0)
        y = c @ x
        n_out, n = y.shape
        jac = np.empty((n_out, n, nq + nx))
        free = ModalRecursion(phi, np.eye(nx), MAX_BASIS_CONDITION)  # the same Φ, any drive
        for i in range(nq):  # the sensitivity to q_i: the same recursion, its own input
            rows = slice(i * nx, (i + 1) * nx)
            s = self._states(free, d_phi[rows] @ x + d_g[rows] @ u, np.zeros(nx))
            jac[:, :, i] = c @ s + d_c[i * n_out:(i + 1) * n_out] @ x
        if free.modal:  # ∂y/∂x0 = C Φ^k = Σ_m (C V)_m λ_m^k (V⁻¹)_m
            powers = np.exp(np.log(free.lam)[:, None] * np.arange(n))
            parts = np.vstack([powers.real, powers.imag])
            cv = c @ free.vw
            for o in range(n_out):
                coef = cv[o][:, None] * free.vinv_g  # Re(coef λ^k) = Re coef Re λ^k − Im …
                jac[o, :, nq:] = (np.vstack([coef.real, -coef.imag]).T @ parts).T
        else:  # the free response of each state, scanned
            rest = np.zeros((nx, n))
            for j in range(nx):
                jac[:, :, nq + j] = c @ self._states(free, rest, np.eye(nx)[j])
        return y, jac.reshape(n_out * n, nq + nx)

    def _states(self, recursion: ModalRecursion, drive: np.ndarray, x0: np.ndarray
                ) -> np.ndarray:
        recursion.reset(x0)
        self.runs["modal" if recursion.modal else "blocked scan"] += 1
        return recursion.run_rows(drive)

    def _at(self, q: np.ndarray) -> list[np.ndarray]:
        return [np.asarray(m, dtype=float) for m in self._matrices(q)]
