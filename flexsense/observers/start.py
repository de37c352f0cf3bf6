"""Where a log begins: the Kalman filter's and the smoother's first state from the log's
first samples, so a log may open with the rig already moving.

Started at rest, a filter that meets a log opening at 30 rad/s takes the missing speed for
an external torque: seconds of a transient of the size of the motor's acceleration
torque. Here each encoder's first :data:`START_SECONDS` are fitted by a straight line:
its value at the first sample and its slope are that degree of freedom's position and
velocity; a mass without an encoder moves with the nearest measured one through the gears
between them (no twist: the chain's static twist under the friction is far below the
speed's effect); the torque states start at zero. The estimate then settles as fast as the
filter's own dynamics from a state error of the size of the encoder's noise.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import DataError
from ..plant.parameters import Plant
from .kalman import KalmanDesign

__all__ = ["start_state", "START_SECONDS"]

#: Seconds of each encoder fitted by a line for the first state (at least 3 samples).
START_SECONDS = 0.02


def start_state(plant: Plant, design: KalmanDesign, position: np.ndarray, dt: float
                ) -> np.ndarray:
    """The first predicted state x[0|−1] from the log's first samples (module notes).

    Parameters
    ----------
    plant : Plant
        The design's plant (its gears link masses without an encoder to those with one).
    design : KalmanDesign
        Its measurement rows say which degree of freedom each encoder reads.
    position : ndarray, shape (M,) or (M, n_y)
        The first measurement rows of the log, in the design's order (encoders first,
        then any transducers, which are not used); M ≥ 3.
    dt : float
        Sample interval [s].

    Returns
    -------
    ndarray, shape (n_x,)

    Raises
    ------
    DataError
        Fewer than 3 rows, or no encoder among the measurements.

    Examples
    --------
    >>> import numpy as np
    >>> from flexsense import kalman_design, preset
    >>> from flexsense.observers.start import start_state
    >>> plant = preset("table1")
    >>> design = kalman_design(plant, 1e-3)
    >>> x0 = start_state(plant, design, 0.5 + 30.0 * np.arange(20) * 1e-3, 1e-3)
    >>> bool(np.allclose(x0[:4], 0.5) and np.allclose(x0[4:8], 30.0))
    True
    """
    y = np.asarray(position, dtype=float)
    y = y.reshape(y.shape[0], -1)
    rows = min(y.shape[0], max(3, math.ceil(START_SECONDS / dt)))
    if rows < 3:
        raise DataError(f"start state: expected at least 3 samples, found {y.shape[0]}")
    size = plant.n_dof
    c = design.c
    # the encoders: measurement rows that read one position, of the degree of freedom they read
    reads = [(row, int(np.argmax(c[row, :size]))) for row in range(c.shape[0])
             if np.count_nonzero(c[row]) == 1 and c[row, :size].max() == 1.0]
    if not reads:
        raise DataError("start state: the design has no encoder among its measurements")
    t = np.arange(rows) * dt
    basis = np.column_stack([np.ones(rows), t])
    fit = {dof: np.linalg.lstsq(basis, y[:rows, row], rcond=None)[0] for row, dof in reads}
    # each degree of freedom's reach: the product of the gears from the motor to it
    gears = () if plant.chain is None else plant.chain.gear_ratios
    reach = np.concatenate([[1.0], np.cumprod(gears)]) if gears else np.ones(1)
    x0 = np.zeros(c.shape[1])
    measured = sorted(fit)
    for dof in range(size):
        near = min(measured, key=lambda m: abs(m - dof))
        value, slope = fit[near]
        scale = reach[near] / reach[dof]  # θ_dof = θ_near R_near / R_dof, moving as one body
        x0[dof], x0[size + dof] = value * scale, slope * scale
    return x0
