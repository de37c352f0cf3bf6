"""Levenberg–Marquardt for the output-error fits (Gauss–Newton with damping, a trust
region on the log-parameters) and the refusal of what a log does not determine.

Every output is weighted (:meth:`Residuals.normal_equations`: the iteration sees each
output's R factor, Jᵀr and rᵀr, gathered over a long log in chunks, never its whole
Jacobian); it stops when the cost no longer falls or every step is insignificant against
the parameters' own standard errors, so a direction the log does not inform stops there
with a large error, which :func:`refuse_unidentifiable` and the fit then refuse.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..errors import IdentificationError
from ..records import Record

__all__ = ["levenberg_marquardt", "refuse_unidentifiable", "chain_remedy", "scaled_inverse", "MAX_ITERATIONS",
           "MAX_JACOBIAN_CONDITION", "Residuals", "ResidualChunks", "residuals_of"]

#: Accepted iterations at most per pass (the progress bar's length). A fit whose residual
#: is mostly the model's mismatch with the rig (a delay, friction at reversals) is a
#: large-residual problem, where Gauss–Newton converges linearly and takes some 60 steps.
MAX_ITERATIONS = 100
#: Trust region: the largest step of a log-parameter per iteration (a factor e^0.5).
_MAX_LOG_STEP = 0.5
#: Damping λ of the normal equations: start, factor per rejected/accepted step, range.
_LM_LAMBDA0 = 1e-3
_LM_FACTOR = 10.0
_LM_LAMBDA_MIN, _LM_LAMBDA_MAX = 1e-12, 1e10
#: Convergence: relative decrease of the cost, or every step within this fraction of the
#: parameter's own standard error (a direction the log does not inform stops there).
_REL_TOL = 1e-10
_STEP_IN_STDERR = 0.1
#: A scaled Jacobian worse conditioned than this does not determine its parameters.
MAX_JACOBIAN_CONDITION = 1e8


@dataclass(frozen=True)
class Residuals(Record):
    """The residuals at one point as Levenberg–Marquardt needs them, per output: the
    triangular factor R of the output's Jacobian (``J = Q R``: R's columns
    have J's norms and its singular values, and ``RᵀR = JᵀJ``), ``Jᵀr`` and ``rᵀr``. A
    long log's is gathered chunk by chunk (:class:`ResidualChunks`), so that no whole
    Jacobian is held.

    Attributes
    ----------
    factor : ndarray, shape (n_out, nz, nz)
    gradient : ndarray, shape (n_out, nz)
    squares : ndarray, shape (n_out,)
    """

    factor: np.ndarray
    gradient: np.ndarray
    squares: np.ndarray

    def weighted_factor(self, weights: np.ndarray) -> np.ndarray:
        """R of the outputs' Jacobians weighted and stacked, shape (nz, nz).

        Parameters
        ----------
        weights : ndarray, shape (n_out,)

        Returns
        -------
        ndarray
        """
        stacked = (self.factor * weights[:, None, None]).reshape(-1, self.factor.shape[-1])
        return _r_factor(stacked)

    def normal_equations(self, weights: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        """``JᵀJ``, ``Jᵀr`` and ``rᵀr`` of the weighted residuals.

        Parameters
        ----------
        weights : ndarray, shape (n_out,)

        Returns
        -------
        tuple of ndarray, ndarray, float
        """
        r = self.weighted_factor(weights)
        w2 = weights**2
        return r.T @ r, w2 @ self.gradient, float(w2 @ self.squares)


class ResidualChunks:
    """:class:`Residuals` gathered over consecutive chunks of samples (TSQR for R).

    Parameters
    ----------
    n_out, nz : int
        Outputs, unknowns.
    """

    def __init__(self, n_out: int, nz: int) -> None:
        self._factor = np.zeros((n_out, nz, nz))
        self._gradient = np.zeros((n_out, nz))
        self._squares = np.zeros(n_out)

    def add(self, raw: np.ndarray, jac: np.ndarray) -> None:
        """The next chunk's residuals (n_out, m) and Jacobian (n_out, m, nz).

        Parameters
        ----------
        raw, jac : ndarray
        """
        for o in range(raw.shape[0]):
            r = _r_factor(np.vstack([self._factor[o], jac[o]]))
            self._factor[o] = 0.0
            self._factor[o, :r.shape[0]] = r
        self._gradient += np.einsum("om,omz->oz", raw, jac)
        self._squares += np.einsum("om,om->o", raw, raw)

    def result(self) -> Residuals:
        """The residuals of every chunk added.

        Returns
        -------
        Residuals
        """
        return Residuals(self._factor, self._gradient, self._squares)


def _r_factor(a: np.ndarray) -> np.ndarray:
    """R of ``a = Q R``, shape (min(m, n), n)."""
    return np.asarray(np.linalg.qr(a, mode="r"))


def residuals_of(raw: np.ndarray, jac: np.ndarray) -> Residuals:
    """:class:`Residuals` of whole arrays.

    Parameters
    ----------
    raw : ndarray, shape (n_out, M)
    jac : ndarray, shape (n_out, M, nz)

    Returns
    -------
    Residuals
    """
    chunks = ResidualChunks(raw.shape[0], jac.shape[-1])
    chunks.add(raw, jac)
    return chunks.result()


def scaled_inverse(normal: np.ndarray) -> np.ndarray:
    """``(JᵀJ)⁻¹`` taken in the columns' own scale (unit diagonal, then back), so that a
    parameter the log hardly informs keeps its large variance: a plain pseudo-inverse cuts
    such a column's tiny singular value off and reports a variance near zero.

    Parameters
    ----------
    normal : ndarray, shape (p, p)
        ``JᵀJ``.

    Returns
    -------
    ndarray, shape (p, p)
        Infinite variance for a column that is exactly zero.
    """
    d = np.sqrt(np.maximum(np.diag(normal), 0.0))
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        unit = np.where(d > 0, 1.0 / d, 0.0)
        inverse = np.linalg.pinv(normal * np.outer(unit, unit)) * np.outer(unit, unit)
    inverse[np.diag_indices_from(inverse)] = np.where(d > 0, np.diag(inverse), np.inf)
    return np.asarray(inverse)


def chain_remedy(label: str) -> str:
    """What ``identify chain`` can do about a parameter its log does not determine (the
    default advice; :func:`flexsense.ident.unknowns.free_remedy` names the option).

    Parameters
    ----------
    label : str
        The parameter's label.

    Returns
    -------
    str
    """
    return "fix it in the plant (drop it from --free)"


def refuse_unidentifiable(jac: np.ndarray, labels: list[str], when: str,
                          remedy: Callable[[str], str] = chain_remedy) -> float:
    """The scaled Jacobian's condition number, refused above :data:`MAX_JACOBIAN_CONDITION`.

    Parameters
    ----------
    jac : ndarray, shape (m, nz)
        The (weighted) Jacobian, or its triangular factor R (the same column norms and
        singular values).
    labels : list of str
        Each column's parameter, for the message.
    when : str
        ``"at the start"`` or ``"at the optimum"``.
    remedy : callable, optional
        What the command can do about a parameter (its options), for the message; default
        :func:`chain_remedy`.

    Returns
    -------
    float

    Raises
    ------
    IdentificationError
        Naming the parameter the log determines least.
    """
    scale = np.sqrt(np.sum(jac**2, axis=0))
    if np.any(scale == 0):
        worst = labels[int(np.argmin(scale))]
        raise IdentificationError(f"the log does not determine {worst} {when}: the outputs "
                                  f"do not depend on it; {remedy(worst)} or add a sensor near it")
    _, sv, vt = np.linalg.svd(jac / scale, full_matrices=False)
    cond = float(sv[0] / sv[-1]) if sv[-1] > 0 else math.inf
    if cond > MAX_JACOBIAN_CONDITION:
        worst = labels[int(np.argmax(np.abs(vt[-1])))]
        raise IdentificationError(
            f"the log does not determine {worst} {when} (condition number {cond:.3g} > "
            f"{MAX_JACOBIAN_CONDITION:.0e}): {remedy(worst)}, excite more or add a sensor near it")
    return cond


def levenberg_marquardt(evaluate: Callable[[np.ndarray], Residuals],
                         z: np.ndarray, weights: np.ndarray, nq: int, dof: int,
                         progress: Callable[[int, float], None] | None, done: int
                         ) -> tuple[np.ndarray, str, int]:
    """Levenberg–Marquardt on the weighted residuals from ``z``.

    Parameters
    ----------
    evaluate : callable
        ``evaluate(z) -> Residuals`` (:func:`residuals_of` for whole arrays).
    z : ndarray, shape (nz,)
        Start: ``nq`` log-parameters, then the initial state.
    weights : ndarray, shape (n_out,)
        Each output's weight.
    nq : int
        The log-parameters (the trust region and the convergence test are on them).
    dof : int
        Degrees of freedom of the residual (for the standard errors of the test).
    progress : callable or None
        ``progress(iteration, cost)`` after each accepted step.
    done : int
        Iterations of earlier passes (added to what ``progress`` sees).

    Returns
    -------
    z : ndarray
    status : {"converged", "stalled", "max_iter"}
    iterations : int
        Accepted steps.
    """
    def at(zz: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        return evaluate(zz).normal_equations(weights)

    def trial(zz: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        """A trial step's normal equations: a step may leave the region where the model's
        simulation stays finite; its cost is then inf (never accepted) and the overflow on
        the way there is not a warning."""
        with np.errstate(over="ignore", invalid="ignore"):
            hn, gn, cn = at(zz)
        return hn, gn, cn if math.isfinite(cn) else math.inf

    h, g, cost = at(z)
    lam = _LM_LAMBDA0
    for iters in range(1, MAX_ITERATIONS + 1):
        scale = np.sqrt(np.diag(h))
        scale[scale == 0] = 1.0
        hs = h / np.outer(scale, scale)
        gs = g / scale
        while True:
            step = -np.linalg.solve(hs + lam * np.diag(np.diag(hs)), gs) / scale
            big = np.max(np.abs(step[:nq]))
            if big > _MAX_LOG_STEP:  # trust region: at most a factor e^0.5 per iteration
                step = step * (_MAX_LOG_STEP / big)
            hn, gn, cn = trial(z + step)
            if cn <= cost or lam > _LM_LAMBDA_MAX:
                break
            lam *= _LM_FACTOR
        if cn > cost:
            return z, "stalled", iters - 1
        rel = (cost - cn) / max(cost, 1e-300)
        z, h, g, cost = z + step, hn, gn, cn
        lam = max(lam / _LM_FACTOR, _LM_LAMBDA_MIN)
        if progress is not None:
            progress(done + iters, cost)
        # converged when the step is insignificant against the parameters' own
        # uncertainty (so a direction the log does not inform stops, with a large stderr)
        se = np.sqrt(np.maximum(np.diag(scaled_inverse(h)) * cost / dof, 0))[:nq]
        if rel < _REL_TOL or np.all(np.abs(step[:nq]) <= _STEP_IN_STDERR * se + 1e-9):
            return z, "converged", iters
    return z, "max_iter", MAX_ITERATIONS
