"""The path that varies least inside a tube: ``x_k ∈ [c_k − w, c_k + w]``.

Where a signal is known only to within ``± w`` of ``c`` (the external torque while the motor
is held by a friction anywhere in its range), the estimate that claims no change the data
do not force is the path inside the tube that varies least. Looking ahead (a smoother), it
is the *taut string* between the values at the tube's ends: among all paths inside the
tube it minimises the total variation and, at once, the sum of squared increments (any
strictly convex function of them), and it is solved here as that quadratic programme
(Clarabel). Causally (a filter), it is the *play operator*: the path holds its value until
the tube's edge pushes it, and then moves with the edge by the least amount.
"""

from __future__ import annotations

import cvxpy as cp
import numpy as np

from ..errors import DataError

__all__ = ["taut_string", "play"]


def _checked(center: np.ndarray, reach: float) -> np.ndarray:
    c = np.asarray(center, dtype=float)
    if c.ndim != 1 or c.size == 0 or not np.all(np.isfinite(c)):
        raise DataError(f"center: expected a non-empty 1-D array of finite values, found "
                        f"shape {c.shape}")
    if not (np.isfinite(reach) and reach > 0):
        raise DataError(f"reach: expected a positive finite half-width, found {reach!r}")
    return c


def taut_string(center: np.ndarray, reach: float, left: float | None = None,
                right: float | None = None) -> tuple[np.ndarray, bool]:
    """The least-varying path inside ``center ± reach`` from ``left`` to ``right``.

    Parameters
    ----------
    center : ndarray, shape (n,)
        The tube's middle.
    reach : float
        The tube's half-width (> 0).
    left, right : float, optional
        The path's values just before and just after the tube (None: that end is free).
        With both free the least variation does not fix the path: ``center`` is returned.

    Returns
    -------
    path : ndarray, shape (n,)
    solved : bool
        False when the solver did not reach an optimum (``center`` is then returned).

    Raises
    ------
    DataError
        An empty or non-finite ``center``, or a ``reach`` that is not positive.

    Examples
    --------
    >>> import numpy as np
    >>> from flexsense.dsp.tube import taut_string
    >>> path, ok = taut_string(np.array([0.5, -0.5, 0.5, -0.5]), 1.0, left=0.0, right=0.0)
    >>> bool(ok and np.allclose(path, 0.0, atol=1e-6))
    True
    """
    c = _checked(center, reach)
    if left is None and right is None:
        return c.copy(), True
    # in the tube's own scale: x = c + reach z with |z| <= 1
    z = cp.Variable(c.size)
    terms = [cp.sum_squares(np.diff(c) / reach + cp.diff(z))] if c.size > 1 else []
    if left is not None:
        terms.append(cp.square((c[0] - left) / reach + z[0]))
    if right is not None:
        terms.append(cp.square((right - c[-1]) / reach - z[-1]))
    problem = cp.Problem(cp.Minimize(cp.sum(cp.hstack(terms))), [cp.abs(z) <= 1])
    try:
        problem.solve(solver=cp.CLARABEL)
    except cp.SolverError:
        return c.copy(), False
    if problem.status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) or z.value is None:
        return c.copy(), False
    return c + reach * np.clip(np.asarray(z.value), -1.0, 1.0), True


def play(center: np.ndarray, reach: float, start: float | None = None) -> np.ndarray:
    """The causal least-varying path inside ``center ± reach`` (the play operator).

    Parameters
    ----------
    center : ndarray, shape (n,)
        The tube's middle.
    reach : float
        The tube's half-width (> 0).
    start : float, optional
        The path's value just before the tube (None: ``center[0]``).

    Returns
    -------
    ndarray, shape (n,)

    Raises
    ------
    DataError
        An empty or non-finite ``center``, or a ``reach`` that is not positive.

    Examples
    --------
    >>> import numpy as np
    >>> from flexsense.dsp.tube import play
    >>> play(np.array([0.0, 0.5, 2.0, 1.5]), 1.0, start=0.0).tolist()
    [0.0, 0.0, 1.0, 1.0]
    """
    c = _checked(center, reach)
    out = np.empty_like(c)
    value = float(c[0] if start is None else start)
    for k, mid in enumerate(c.tolist()):
        value = min(max(value, mid - reach), mid + reach)
        out[k] = value
    return out
