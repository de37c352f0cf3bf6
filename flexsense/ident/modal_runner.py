"""The output-error fit's simulation of the anchored chain, mode by mode.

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

from collections.abc import Iterable, Iterator, Sequence

import numpy as np

from ..dsp.modal import ModalRecursion
from ..plant.parameters import Chain
from .anchored import Family, Layout, chain_matrices

__all__ = ["ChainRunner", "MAX_BASIS_CONDITION", "CHUNK"]

#: Above this condition number of Φ's eigenvector basis the blocked scan runs instead.
MAX_BASIS_CONDITION = 1e7
#: Samples per chunk of :meth:`ChainRunner.outputs` and of the fit's residuals and Jacobian
#: (memory: a few chunk × unknowns floats per output, whatever the log's length).
CHUNK = 2**16


class ChainRunner:
    """The anchored chain's outputs (and their Jacobian) over a log, for the fit.

    Parameters
    ----------
    chain, dt, families, layout
        As :func:`.anchored.chain_outputs` (its ``n_samples`` is the log's, here any).
    """

    def __init__(self, chain: Chain, dt: float, families: Sequence[Family],
                 layout: Layout = Layout()) -> None:
        self._matrices = chain_matrices(chain, dt, families, layout)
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
        parts = (u[:, a:a + CHUNK] for a in range(0, u.shape[1], CHUNK))
        return np.concatenate(list(self.output_chunks(q, x0, parts)), axis=1)

    def output_chunks(self, q: np.ndarray, x0: np.ndarray, inputs: Iterable[np.ndarray]
                      ) -> Iterator[np.ndarray]:
        """:meth:`outputs` over consecutive chunks of the inputs, the state carried.

        Parameters
        ----------
        q, x0
            As :meth:`outputs`.
        inputs : iterable of ndarray, each shape (n_u, m)
            The inputs' consecutive chunks.

        Yields
        ------
        ndarray, shape (n_out, m)
        """
        phi, g, c = self._at(q)[:3]
        main = ModalRecursion(phi, g, MAX_BASIS_CONDITION)
        main.reset(x0)
        for uc in inputs:
            yield c @ self._states(main, uc)

    def outputs_and_jacobian(self, q: np.ndarray, x0: np.ndarray, u: np.ndarray
                             ) -> tuple[np.ndarray, np.ndarray]:
        """The outputs and their Jacobian, as :func:`.anchored.chain_outputs` gives them
        (:meth:`chunks` over the whole log at once).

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
        _, y, jac = next(self.chunks(q, x0, [u]))
        return y, jac.reshape(y.shape[0] * u.shape[1], -1)

    def chunks(self, q: np.ndarray, x0: np.ndarray, inputs: Iterable[np.ndarray]
               ) -> Iterator[tuple[int, np.ndarray, np.ndarray]]:
        """The outputs and their Jacobian over the log's consecutive chunks of inputs,
        every recursion's state carried from one chunk to the next (the fit's memory then
        holds one chunk's Jacobian and inputs, not the log's).

        Parameters
        ----------
        q, x0
            As :meth:`outputs`.
        inputs : iterable of ndarray, each shape (n_u, m)
            The inputs' consecutive chunks (read from a store as they are needed).

        Yields
        ------
        start : int
            The chunk's first sample.
        y : ndarray, shape (n_out, m)
        jacobian : ndarray, shape (n_out, m, nq + 2n)
            ``∂y/∂[q; x0]`` of the chunk's samples.
        """
        phi, g, c, d_phi, d_g, d_c = self._at(q)
        nx, nq, n_out = phi.shape[0], q.size, c.shape[0]
        main = ModalRecursion(phi, g, MAX_BASIS_CONDITION)
        main.reset(x0)
        # the sensitivities to each q_i and to the initial state: the same Φ, their drives
        sens = [ModalRecursion(phi, np.eye(nx), MAX_BASIS_CONDITION) for _ in range(nq)]
        free = [ModalRecursion(phi, np.eye(nx), MAX_BASIS_CONDITION)
                for _ in range(0 if main.modal else nx)]
        for j, rec in enumerate(free):
            rec.reset(np.eye(nx)[j])
        unit = ModalRecursion(phi, np.eye(nx), MAX_BASIS_CONDITION)  # its vinv_g: V⁻¹'s rows
        log_lam = np.log(unit.lam) if unit.modal else np.zeros(0)
        # Re(coef λ^k) = Re coef Re λ^k − Im coef Im λ^k, coef = (C V)_m (V⁻¹)_m
        coefs = [np.vstack([(coef := (c @ unit.vw)[o][:, None] * unit.vinv_g).real, -coef.imag])
                 for o in range(n_out)] if unit.modal else []
        a = 0
        for uc in inputs:
            m = uc.shape[1]
            x = self._states(main, uc)
            jac = np.empty((n_out, m, nq + nx))
            for i, rec in enumerate(sens):
                rows = slice(i * nx, (i + 1) * nx)
                s_i = self._states(rec, d_phi[rows] @ x + d_g[rows] @ uc)
                jac[:, :, i] = c @ s_i + d_c[i * n_out:(i + 1) * n_out] @ x
            if main.modal:  # ∂y/∂x0 = C Φ^k = Σ_m (C V)_m λ_m^k (V⁻¹)_m
                powers = np.exp(log_lam[:, None] * np.arange(a, a + m))
                parts = np.vstack([powers.real, powers.imag])
                for o in range(n_out):
                    jac[o, :, nq:] = (coefs[o].T @ parts).T
            else:  # the free response of each state, scanned
                rest = np.zeros((nx, m))
                for j, rec in enumerate(free):
                    jac[:, :, nq + j] = c @ self._states(rec, rest)
            yield a, c @ x, jac
            a += m

    def _states(self, recursion: ModalRecursion, drive: np.ndarray) -> np.ndarray:
        self.runs["modal" if recursion.modal else "blocked scan"] += 1
        return recursion.run_rows(drive)

    def _at(self, q: np.ndarray) -> list[np.ndarray]:
        return [np.asarray(m, dtype=float) for m in self._matrices(q)]
