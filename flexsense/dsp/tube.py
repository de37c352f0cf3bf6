"""The path that varies least inside a tube: ``x_k ∈ [c_k − w, c_k + w]``.

Where a signal is known only to within ``± w`` of ``c`` (the external torque while the motor
is held by a friction anywhere in its range), the estimate that claims no change the data
do not force is the path inside the tube that varies least. Looking ahead (a smoother), it
is the *taut string* between the values at the tube's ends: among all paths inside the
tube it minimises the total variation and, at once, the sum of squared increments (any
strictly convex function of them); it is the shortest path through the tube's corridor,
found in one sweep by string pulling. Causally (a filter), it is the *play operator*: the path holds its value until
the tube's edge pushes it, and then moves with the edge by the least amount.
"""

from __future__ import annotations

import math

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
                right: float | None = None) -> np.ndarray:
    """The least-varying path inside ``center ± reach`` from ``left`` to ``right``: the
    shortest path through the tube's corridor (the funnel, or string-pulling, algorithm:
    from each corner the string touches, the narrowest wedge of slopes the tube's edges
    allow is kept until a later edge closes it, where the string bends at the edge's
    tightest point).

    Parameters
    ----------
    center : ndarray, shape (n,)
        The tube's middle.
    reach : float
        The tube's half-width (> 0).
    left, right : float, optional
        The path's values just before and just after the tube (None: that end is free; the
        string leaves it level, as from the tube's mirror image). With both free the
        least variation does not fix the path: ``center`` is returned.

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
    >>> from flexsense.dsp.tube import taut_string
    >>> path = taut_string(np.array([0.5, -0.5, 0.5, -0.5]), 1.0, left=0.0, right=0.0)
    >>> bool(np.allclose(path, 0.0))
    True
    """
    c = _checked(center, reach)
    if left is None and right is None:
        return c.copy()
    if left is None:  # the free end on the left: the same string, read backwards
        return taut_string(c[::-1], reach, right, None)[::-1]
    if right is None:  # a free end leaves level: the tube and its mirror, pinned alike
        mirrored = np.concatenate([c, c[::-1]])
        return _funnel(mirrored - reach, mirrored + reach, float(left), float(left))[:c.size]
    return _funnel(c - reach, c + reach, float(left), float(right))


def _funnel(lo: np.ndarray, hi: np.ndarray, start: float, end: float) -> np.ndarray:
    """The taut string from ``start`` (at index −1) through ``[lo_k, hi_k]`` to ``end``
    (at index n)."""
    n = lo.size
    low, high = lo.tolist(), hi.tolist()
    out = np.empty(n)
    a, ya = -1, start  # the corner the string last touched: its index and value
    while a < n - 1:
        smax, ju, smin, jl = math.inf, a, -math.inf, a
        bend: tuple[int, float] | None = None
        for k in range(a + 1, n + 1):
            if k == n:
                su = sl = (end - ya) / (k - a)
            else:
                su, sl = (high[k] - ya) / (k - a), (low[k] - ya) / (k - a)
            if sl > smax:  # the lower edge rises above the wedge: bend at its top corner
                bend = (ju, smax)
                break
            if su < smin:  # the upper edge falls below it: bend at its bottom corner
                bend = (jl, smin)
                break
            if su < smax:
                smax, ju = su, k
            if sl > smin:
                smin, jl = sl, k
        if bend is None:  # straight to the end
            bend = (n - 1, (end - ya) / (n - a))
        j, slope = bend
        out[a + 1:j + 1] = ya + slope * np.arange(1, j - a + 1)
        a, ya = j, float(out[j])
    return out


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
