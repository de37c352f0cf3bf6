"""What an estimate can say while the motor stands still.

Moving, the motor's Coulomb friction is ``F_c sign(θ̇_m)``, which the estimators take as a
known input. At rest it is any torque in ``[−F_c, F_c]`` (more, with stiction) that holds
the motor: the motor side cannot tell it from a load, and the estimators' zero there
reports a holding torque as an external one. So, over the samples where the motor's
encoder has not counted for :func:`rest_seconds` either side, the estimate's
±2σ band is widened by that range, reflected to the mass the external torque acts on
(through the gears between: the chain at rest passes a torque on mass j to the motor
divided by the product of their ratios). The point estimate stays the model's (the
friction's zero at rest, the middle of its range): taking the band's value nearest zero
instead keeps a holding torque out of it, but shrinks a real load held at rest by the
friction's whole range, and a position loop holding a load through a gear is estimated
worse for it. The friction's range is the plant's Coulomb friction (the larger
direction's): a stiction above it is not known to the plant, so the band is the least it
can be.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.ndimage

from ..dsp import RowStore, chunk_ranges
from ..io import LogSource
from ..plant import modes
from ..plant.parameters import Plant

__all__ = ["friction_at_rest", "rest_seconds", "STANDSTILL_SECONDS"]

#: How long the encoder must not count, either side of a sample, for the motor to be taken
#: as held by its friction there [s].
STANDSTILL_SECONDS = 0.02
#: The same in periods of the chain's slowest mode, where that is longer.
REST_PERIODS = 0.25


def rest_seconds(plant: Plant) -> float:
    """How long the encoder must not count either side of a sample for the motor to be
    taken as held there: :data:`STANDSTILL_SECONDS`, or :data:`REST_PERIODS` of the chain's
    slowest mode's period where that is longer (a quarter: a swing from its extreme to its
    middle; a motor
    stuck for a moment while the chain swings is not at rest, the model carries the chain
    through it).

    Parameters
    ----------
    plant : Plant

    Returns
    -------
    float
        [s].
    """
    if plant.chain is None:
        return STANDSTILL_SECONDS
    slowest = float(modes(plant).omega[0])
    return max(STANDSTILL_SECONDS, REST_PERIODS * 2 * math.pi / slowest if slowest > 0 else 0.0)


def _held(position: np.ndarray, quantum: float, width: int) -> np.ndarray:
    """Samples whose encoder moved less than half a quantum from one sample to the next
    over ``width`` samples either side (none within ``width`` of the array's ends, whose
    window it does not hold)."""
    still = np.zeros(position.size, dtype=bool)
    still[1:] = np.abs(np.diff(position)) < 0.5 * max(quantum, 1e-300)
    return scipy.ndimage.minimum_filter1d(still.astype(np.int8), size=2 * width + 1,
                                          mode="constant", cval=0).astype(bool)


def friction_at_rest(plant: Plant, log: LogSource, names: list[str], store: RowStore,
                     quantum: float, ext_mass: int | None, chunk: int
                     ) -> dict[str, object] | None:
    """Widen ``tau_ext``'s band by the friction's range where the motor is at rest (module
    notes), in ``store``; the summary's
    ``standstill`` record, or None for a plant without Coulomb friction, a log without a
    motor encoder, or an estimate without a band.

    Parameters
    ----------
    plant : Plant
    log : Log or SpooledLog
    names : list of str
        The store's columns.
    store : RowStore
        The estimate, rewritten in place.
    quantum : float
        The encoder's quantum the design used [rad or m].
    ext_mass : int or None
        The mass the external torque acts on (None: the last).
    chunk : int
        Rows per read.

    Returns
    -------
    dict or None
        ``share`` (of the samples at rest), ``friction_range`` (the half-width added to
        the band at them, in the external torque's units) and ``seconds`` (the rest's
        criterion).
    """
    coulomb = plant.actuator.coulomb
    f_c = max(coulomb.positive, coulomb.negative)
    if not (f_c > 0 and log.has_motor_encoder and "tau_ext_lo" in names):
        return None
    reach = f_c * plant.gear_product(ext_mass)
    width = max(1, math.ceil(rest_seconds(plant) / log.dt))
    col = [names.index(c) for c in ("tau_ext", "tau_ext_lo", "tau_ext_hi")]
    held = 0
    for a, b in chunk_ranges(log.n_samples, chunk):
        # context: the step into row a − width needs the row before it
        lo_row, hi_row = max(a - width - 1, 0), min(b + width, log.n_samples)
        position = log[lo_row:hi_row].motor_position("the friction at rest")
        rest = _held(position, quantum, width)[a - lo_row:b - lo_row]
        if not rest.any():
            continue
        rows = np.array(store.read(a, b))
        rows[rest, col[1]] -= reach
        rows[rest, col[2]] += reach
        store.write(a, rows)
        held += int(rest.sum())
    return {"share": held / log.n_samples, "friction_range": reach,
            "seconds": width * log.dt}
