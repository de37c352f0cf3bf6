"""Levenberg–Marquardt for the output-error fits (Gauss–Newton with damping, a trust
region on the log-parameters) and the refusal of what a log does not determine.

Every output is weighted (:func:`weighted`); the iteration stops when the cost no longer
falls or every step is insignificant against the parameters' own standard errors, so a
direction the log does not inform stops there with a large error, which
:func:`refuse_unidentifiable` and the fit then refuse.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from ..errors import IdentificationError

__all__ = ["levenberg_marquardt", "refuse_unidentifiable", "weighted", "MAX_ITERATIONS",
           "MAX_CONDITION"]

#: Accepted iterations at most per pass (the progress bar's length).
MAX_ITERATIONS = 40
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
MAX_CONDITION = 1e8


def refuse_unidentifiable(jac: np.ndarray, labels: list[str], when: str) -> float:
    """The scaled Jacobian's condition number, refused above :data:`MAX_CONDITION`.

    Parameters
    ----------
    jac : ndarray, shape (m, nz)
    labels : list of str
        Each column's parameter, for the message.
    when : str
        ``"at the start"`` or ``"at the optimum"``.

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
                                  f"do not depend on it; fix it in the plant (drop it from "
                                  f"--free) or add a sensor near it")
    _, sv, vt = np.linalg.svd(jac / scale, full_matrices=False)
    cond = float(sv[0] / sv[-1]) if sv[-1] > 0 else math.inf
    if cond > MAX_CONDITION:
        worst = labels[int(np.argmax(np.abs(vt[-1])))]
        raise IdentificationError(
            f"the log does not determine {worst} {when} (condition number {cond:.3g} > "
            f"{MAX_CONDITION:.0e}): fix it in the plant (drop it from --free), excite more or "
            f"add a sensor near it")
    return cond


def weighted(jac: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """A per-output Jacobian (n_out, M, nz) weighted and stacked to (n_out M, nz).

    Parameters
    ----------
    jac : ndarray, shape (n_out, M, nz)
    weights : ndarray, shape (n_out,)

    Returns
    -------
    ndarray, shape (n_out M, nz)
    """
    return (jac * weights[:, None, None]).reshape(-1, jac.shape[-1])


def levenberg_marquardt(evaluate: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]],
                         z: np.ndarray, weights: np.ndarray, nq: int, dof: int,
                         progress: Callable[[int, float], None] | None, done: int
                         ) -> tuple[np.ndarray, str, int]:
    """Levenberg–Marquardt on the weighted residuals from ``z``.

    Parameters
    ----------
    evaluate : callable
        ``evaluate(z) -> (residuals (n_out, M), Jacobian (n_out, M, nz))``.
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
        raw, jac = evaluate(zz)
        r = (raw * weights[:, None]).ravel()
        return r, weighted(jac, weights), float(r @ r)

    r, jac, cost = at(z)
    lam = _LM_LAMBDA0
    for iters in range(1, MAX_ITERATIONS + 1):
        scale = np.sqrt(np.sum(jac**2, axis=0))
        scale[scale == 0] = 1.0
        js = jac / scale
        h = js.T @ js
        g = js.T @ r
        while True:
            step = -np.linalg.solve(h + lam * np.diag(np.diag(h)), g) / scale
            big = np.max(np.abs(step[:nq]))
            if big > _MAX_LOG_STEP:  # trust region: at most a factor e^0.5 per iteration
                step = step * (_MAX_LOG_STEP / big)
            rn, jn, cn = at(z + step)
            if cn <= cost or lam > _LM_LAMBDA_MAX:
                break
            lam *= _LM_FACTOR
        if cn > cost:
            return z, "stalled", iters - 1
        rel = (cost - cn) / max(cost, 1e-300)
        z, r, jac, cost = z + step, rn, jn, cn
        lam = max(lam / _LM_FACTOR, _LM_LAMBDA_MIN)
        if progress is not None:
            progress(done + iters, cost)
        # converged when the step is insignificant against the parameters' own
        # uncertainty (so a direction the log does not inform stops, with a large stderr)
        se = np.sqrt(np.maximum(np.diag(np.linalg.pinv(jac.T @ jac)) * cost / dof, 0))[:nq]
        if rel < _REL_TOL or np.all(np.abs(step[:nq]) <= _STEP_IN_STDERR * se + 1e-9):
            return z, "converged", iters
    return z, "max_iter", MAX_ITERATIONS
