"""The output-error fit's simulation of the anchored chain, mode by mode (issue 19).

The sample of :func:`.anchored.chain_outputs` — Runge–Kutta over the sample, the inputs
interpolated between samples — is linear in the state and the inputs:
``x[k+1] = Φ(q) x[k] + G(q) u[k]``, ``y[k] = C(q) x[k]``. :func:`.anchored.chain_matrices`
gives ``Φ, G, C`` and their derivatives in the log-scales ``q`` as one CasADi function,
built once per chain structure (not per log length). :class:`ChainRunner` then runs the
recursion in the eigenbasis of ``Φ``: each mode ``z_m[k+1] = λ_m z_m[k] + b_m[k]`` is one
first-order :func:`scipy.signal.lfilter` over the whole log (one mode of each conjugate
pair, doubled), so no Python loop runs over the samples. The Jacobian is exact, not a
difference: the sensitivity ``s_i = ∂x/∂q_i`` obeys the same recursion driven by
``∂Φ/∂q_i x[k] + ∂G/∂q_i u[k]``, and ``∂y/∂x0 = C Φ^k`` comes from the modes' powers.

Where the eigenvector basis is ill-conditioned (condition number above
:data:`MAX_BASIS_CONDITION`: near-repeated modes, which would lose the basis's condition
times the rounding) the runner falls back to the exact sample-by-sample CasADi recursion
of :func:`.anchored.chain_outputs`, slower (measured 6.5 µs per sample per Jacobian at 3
masses, against 0.4 µs here) but the same numbers; :attr:`ChainRunner.runs` counts which
ran, and the fit reports it. The two agree to 1e-10 of the outputs' range (tested).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import partial

import casadi as ca
import numpy as np
from scipy.signal import lfilter

from ..plant.parameters import Chain
from .anchored import Family, chain_matrices, chain_outputs

__all__ = ["ChainRunner", "MAX_BASIS_CONDITION"]

#: Above this condition number of Φ's eigenvector basis the exact recursion runs instead.
MAX_BASIS_CONDITION = 1e7


class ChainRunner:
    """The anchored chain's outputs (and their Jacobian) over a log, for the fit.

    Parameters
    ----------
    chain, dt, families
        As :func:`.anchored.chain_outputs`.
    n_samples : int
        The samples simulated (the exact fallback is built for this length when needed).
    reflected, positions, shafts, torques, ground, substeps
        As :func:`.anchored.chain_outputs`.
    """

    def __init__(self, chain: Chain, dt: float, families: Sequence[Family], n_samples: int, *,
                 reflected: bool = True, positions: Sequence[int] = (),
                 shafts: Sequence[int] = (), torques: Sequence[int] = (),
                 ground: bool = False, substeps: int = 1) -> None:
        self._matrices = chain_matrices(chain, dt, families, reflected=reflected,
                                        positions=positions, shafts=shafts, torques=torques,
                                        ground=ground, substeps=substeps)
        self._exact_of = partial(chain_outputs, chain, dt, n_samples, families,
                                 reflected=reflected, positions=positions, shafts=shafts,
                                 torques=torques, ground=ground, substeps=substeps)
        self._exact: dict[bool, ca.Function] = {}
        self.runs = {"modal": 0, "exact": 0}

    @property
    def runner(self) -> str:
        """Which recursion ran: ``modal``, ``exact`` or ``modal and exact``."""
        used = [name for name, count in self.runs.items() if count]
        return " and ".join(used) or "none"

    def outputs(self, q: np.ndarray, x0: np.ndarray, u: np.ndarray) -> np.ndarray:
        """The outputs ``y``, shape (n_out, N), at log-scales ``q`` from state ``x0``
        driven by ``u`` (one column per sample, as :func:`.anchored.chain_outputs`)."""
        phi, g, c = self._at(q)[:3]
        basis = _basis(phi)
        if basis is None:
            self.runs["exact"] += 1
            return np.asarray(self._exact_fn(False)(q, x0, u))
        self.runs["modal"] += 1
        return (c @ basis.w) @ _modes(basis, g @ u, x0)

    def outputs_and_jacobian(self, q: np.ndarray, x0: np.ndarray, u: np.ndarray
                             ) -> tuple[np.ndarray, np.ndarray]:
        """The outputs and ``∂vec(yᵀ)/∂[q; x0]``, shape (n_out N, nq + 2n), as
        :func:`.anchored.chain_outputs` gives them."""
        phi, g, c, d_phi, d_g, d_c = self._at(q)
        basis = _basis(phi)
        if basis is None:
            self.runs["exact"] += 1
            y, jac = self._exact_fn(True)(q, x0, u)
            return np.asarray(y), np.asarray(jac)
        self.runs["modal"] += 1
        nx, nq = phi.shape[0], q.size
        w = basis.w
        z = _modes(basis, g @ u, x0)  # x = W z, never formed
        y = (c @ w) @ z
        n_out, n = y.shape
        jac = np.empty((n_out, n, nq + nx))
        for i in range(nq):  # the sensitivity to q_i: the same recursion, its own input
            rows = slice(i * nx, (i + 1) * nx)
            s = _modes(basis, (d_phi[rows] @ w) @ z + d_g[rows] @ u, np.zeros(nx))
            jac[:, :, i] = (c @ w) @ s + (d_c[i * n_out:(i + 1) * n_out] @ w) @ z
        # ∂y/∂x0 = C Φ^k = Σ_m (C V)_m λ_m^k (V⁻¹)_m, mode by mode
        powers = np.exp(np.log(basis.lam)[:, None] * np.arange(n))
        parts = np.vstack([powers.real, powers.imag])
        cv = (c @ basis.v) * basis.weight
        for o in range(n_out):
            coef = cv[o][:, None] * basis.vinv  # (m, 2n): Re(coef λ^k) = Re coef Re λ^k − Im …
            jac[o, :, nq:] = (np.vstack([coef.real, -coef.imag]).T @ parts).T
        return y, jac.reshape(n_out * n, nq + nx)

    def _at(self, q: np.ndarray) -> list[np.ndarray]:
        return [np.asarray(m, dtype=float) for m in self._matrices(q)]

    def _exact_fn(self, jacobian: bool) -> ca.Function:
        if jacobian not in self._exact:
            self._exact[jacobian] = self._exact_of(jacobian=jacobian)
        return self._exact[jacobian]


@dataclass(frozen=True)
class _Basis:
    """Φ's modes: one eigenvalue of each conjugate pair (and the real ones), their
    eigenvectors ``v`` (2 for a pair's weight, 1 for a real mode), the matching rows of
    V⁻¹, and ``w`` = [Re(v weight), −Im(v weight)]: ``x = w z`` for ``z`` the modes' real
    and imaginary parts stacked."""

    lam: np.ndarray
    v: np.ndarray
    vinv: np.ndarray
    weight: np.ndarray
    w: np.ndarray


def _basis(phi: np.ndarray) -> _Basis | None:
    """Φ's modes (:class:`_Basis`); None when the eigenvector basis is ill-conditioned or
    not finite."""
    if not np.all(np.isfinite(phi)):
        return None
    lam, v = np.linalg.eig(phi)
    if not np.all(np.isfinite(v)) or np.linalg.cond(v) > MAX_BASIS_CONDITION:
        return None
    vinv = np.linalg.inv(v)
    keep = lam.imag >= 0  # LAPACK gives a real matrix's pairs exactly conjugate
    weight = np.where(lam[keep].imag > 0, 2.0, 1.0)
    vw = v[:, keep] * weight
    return _Basis(lam[keep], v[:, keep], vinv[keep], weight, np.hstack([vw.real, -vw.imag]))


def _modes(basis: _Basis, drive: np.ndarray, x0: np.ndarray) -> np.ndarray:
    """The modes of ``x[k+1] = Φ x[k] + drive[:, k]`` from ``x0`` over k = 0..N−1: their
    real parts then their imaginary parts, shape (2 m, N), ``x = basis.w @`` it. One
    first-order complex recursion per mode (:func:`scipy.signal.lfilter`)."""
    lam, vinv = basis.lam, basis.vinv
    count, n = lam.size, drive.shape[1]
    parts = np.vstack([vinv.real, vinv.imag]) @ drive  # real products: no complex copy
    z0 = vinv @ x0
    z = np.empty((2 * count, n))
    b = np.empty(max(n - 1, 0), dtype=complex)
    for m in range(count):
        z[m, 0], z[count + m, 0] = z0[m].real, z0[m].imag
        if n > 1:
            b.real, b.imag = parts[m, :-1], parts[count + m, :-1]
            out = lfilter([1.0], [1.0, -lam[m]], b, zi=[lam[m] * z0[m]])[0]
            z[m, 1:], z[count + m, 1:] = out.real, out.imag
    return z
