"""The rows the steady-state filter and smoother take: the signals checked against the
design, and the prediction's inputs (one builder for :mod:`.kalman` and :mod:`.smoother`,
written in place: the smoother's hot path).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from ..errors import DataError
from ..plant.parameters import Plant

__all__ = ["input_rows", "checked_signals"]


def input_rows(plant: Plant, n_y: int, current: ArrayLike, position: ArrayLike,
               friction_sign: ArrayLike, loads: ArrayLike | None = None) -> np.ndarray:
    """The prediction's inputs, time on axis 1: the measurements y (n_y rows), the current,
    the friction torque ``−F_c(s) − offset``, the known loads (n_l rows) and, when the
    plant's chain has Coulomb friction to the frame, the friction sign that drives it.

    Parameters
    ----------
    plant : Plant
    n_y : int
        Measurements per sample.
    current, friction_sign : array_like, shape (m,)
    position : array_like, shape (m,) or (m, n_y)
    loads : array_like, shape (m, n_l), optional

    Returns
    -------
    ndarray, shape (n_y + 2 + n_l [+ 1], m)
    """
    act = plant.actuator
    current = np.atleast_1d(np.asarray(current, dtype=float))
    m = current.size
    known = None if loads is None else np.reshape(np.asarray(loads, dtype=float), (m, -1))
    n_l = 0 if known is None else known.shape[1]
    ground = plant.chain is not None and plant.chain.has_ground_coulomb
    u = np.empty((n_y + 2 + n_l + ground, m))
    u[:n_y] = np.reshape(np.asarray(position, dtype=float), (m, n_y)).T
    u[n_y] = current
    sign = np.atleast_1d(np.asarray(friction_sign, dtype=float))
    np.subtract(-act.coulomb_torque(sign), act.offset, out=u[n_y + 1])
    if known is not None:
        u[n_y + 2:n_y + 2 + n_l] = known.T
    if ground:
        u[-1] = sign
    return u


def checked_signals(current: ArrayLike, position: ArrayLike, friction_sign: ArrayLike,
                    n_y: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The arrays as float; the positions as (N, n_y), one column per encoder of the design.

    Parameters
    ----------
    current, friction_sign : array_like, shape (N,)
    position : array_like, shape (N,) or (N, n_y)
    n_y : int
        The design's measurements per sample.

    Returns
    -------
    current, position, friction_sign : ndarray

    Raises
    ------
    DataError
        Arrays of shapes that do not fit together or the design's measurements.
    """
    i, s = np.asarray(current, dtype=float), np.asarray(friction_sign, dtype=float)
    y = np.asarray(position, dtype=float)
    if i.ndim != 1:
        raise DataError(f"current: expected shape (N,), got {i.shape}")
    want = i.shape if n_y == 1 and y.ndim == 1 else (i.size, n_y)
    if y.shape != want:
        raise DataError(f"position: expected shape {want} (one column per encoder), got {y.shape}")
    if s.shape != i.shape:
        raise DataError(f"friction_sign: expected shape {i.shape}, got {s.shape}")
    return i, y.reshape(i.size, n_y), s
