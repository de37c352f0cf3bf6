"""Encoder faults a log shows in its own steps: a glitch and a stuck encoder.

An encoder's position moves by about as much from one sample to the next as the motion
allows; a fault shows as one step far larger than every other: a glitch (one sample far
off, the next back: two such steps), or a stuck encoder (the same value held, then one
step to where the motor has gone meanwhile). A step more than :data:`STEP_FACTOR` times
the log's :data:`STEP_QUANTILE` quantile of its steps (and more than a few quanta) is such
a fault: the log is refused, naming the row and what the steps around it are, since
every estimate and fit downstream would follow it (the model reads a stuck encoder as a
motor held by a huge torque, a glitch as an impulse).
"""

from __future__ import annotations

import numpy as np

from ..errors import DataError

__all__ = ["check_encoder_steps", "STEP_FACTOR", "STEP_QUANTILE"]

#: A step this many times the quantile below is a fault.
STEP_FACTOR = 50.0
#: The quantile of the steps' sizes a fault is compared with.
STEP_QUANTILE = 0.999
#: A log with fewer steps is not checked.
_MIN_STEPS = 100


def check_encoder_steps(values: np.ndarray, name: str, source: str, first_row: int = 2
                        ) -> None:
    """Refuse an encoder column with a glitch or a stuck stretch (module notes).

    Parameters
    ----------
    values : ndarray, shape (N,)
        The encoder [rad or m].
    name : str
        The column, for the message.
    source : str
        The file, for the message.
    first_row : int, optional
        The file row of ``values[0]`` (2: the first after the header).

    Raises
    ------
    DataError
        A step more than :data:`STEP_FACTOR` times the :data:`STEP_QUANTILE` quantile of
        the steps, naming the row.
    """
    x = np.asarray(values, dtype=float)
    steps = np.abs(np.diff(x))
    if steps.size < _MIN_STEPS:
        return
    moving = steps[steps > 0]
    if moving.size < _MIN_STEPS:
        return
    floor = 4.0 * float(moving.min())  # a few quanta: a slow log's steps are all one count
    typical = max(float(np.quantile(steps, STEP_QUANTILE)), floor)
    limit = STEP_FACTOR * typical
    worst = int(np.argmax(steps))
    if steps[worst] <= limit:
        return
    row = first_row + worst + 1
    before = np.flatnonzero(steps[:worst] > 0)
    held = worst - int(before[-1]) if before.size else worst
    what = (f"held one value for {held} samples before it: a stuck encoder" if held > 10
            else "an isolated glitch" if worst + 1 < steps.size
            and steps[worst + 1] > limit else "a jump no motion makes in one sample")
    raise DataError(f"{source}: row {row}, column {name!r}: the position steps by "
                    f"{x[worst + 1] - x[worst]:.6g} in one sample, {steps[worst] / typical:.3g}x "
                    f"the log's {100 * STEP_QUANTILE:g} % step ({typical:.3g}); {what}; "
                    f"repair or cut the rows")
