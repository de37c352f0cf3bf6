"""What an estimate can say while the motor stands still.

Moving, the motor's Coulomb friction is ``F_c sign(θ̇_m)``, which the estimators take as a
known input. At rest it is any torque in ``[−F_c, F_c]`` (more, with stiction) that holds
the motor: the motor side cannot tell it from a load, and the estimators' zero there
reports a holding torque as an external one. So, over the samples where the motor's
encoder has not counted for :func:`rest_seconds` either side, the estimate's
±2σ band is widened by that range, reflected to the mass the external torque acts on
(through the gears between: the chain at rest passes a torque on mass j to the motor
divided by the product of their ratios).

The point estimate at rest is the external torque that changes least while the friction
stays within its range (:mod:`flexsense.dsp.tube`): the path inside the model's estimate
± that range that joins the estimates just before and just after the rest with the least
variation (the taut string; the smoother), or that holds the estimate at the rest's start
until the range forces it to move (the play operator; the causal filter). A holding torque
within the friction's range is then not reported (the friction holds it), a load that was
there before the motor stopped is carried through the rest, and a load that grows at rest
beyond the friction's range shows, less that range. Two choices were set aside: the model's
own estimate (the friction's zero at rest) reports every holding torque as an external
one; the band's value nearest zero shrinks by the friction's whole range even a load that
was measured before the rest (a position loop holding a load through a gear). The
friction's range is the plant's Coulomb friction (the larger direction's): a stiction
above it is not known to the plant, so the band is the least it can be.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.ndimage

from ..dsp import RowStore, chunk_ranges
from ..dsp.tube import play, taut_string
from ..io import LogSource
from ..plant import modes
from ..plant.parameters import Plant

__all__ = ["friction_at_rest", "rest_seconds", "STANDSTILL_SECONDS"]

#: How long the encoder must not count, either side of a sample, for the motor to be taken
#: as held by its friction there [s].
STANDSTILL_SECONDS = 0.02
#: The same in periods of the chain's slowest mode, where that is longer.
REST_PERIODS = 0.25
#: A longer rest is carried in windows of this many samples, each joined to the last.
REST_WINDOW = 65536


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
    return np.asarray(scipy.ndimage.minimum_filter1d(still.astype(np.int8), size=2 * width + 1,
                                                     mode="constant", cval=0), dtype=bool)


def _rest_runs(log: LogSource, quantum: float, width: int, chunk: int
               ) -> list[tuple[int, int]]:
    """The rests' row ranges ``[s, e)`` over the log, read chunk by chunk (a rest across a
    chunk's edge is one range), widened to the motor's stillness (:func:`_stillness`)."""
    runs: list[tuple[int, int]] = []
    for a, b in chunk_ranges(log.n_samples, chunk):
        # context: the step into row a − width needs the row before it
        lo_row, hi_row = max(a - width - 1, 0), min(b + width, log.n_samples)
        position = log[lo_row:hi_row].motor_position("the friction at rest")
        rest = _held(position, quantum, width)[a - lo_row:b - lo_row].astype(np.int8)
        edges = np.flatnonzero(np.diff(np.concatenate([[0], rest, [0]])))
        for s, e in zip(edges[::2] + a, edges[1::2] + a):
            if runs and runs[-1][1] == s:
                runs[-1] = (runs[-1][0], int(e))
            else:
                runs.append((int(s), int(e)))
    return _stillness(runs, width, log.n_samples)


def _stillness(runs: list[tuple[int, int]], width: int, n: int) -> list[tuple[int, int]]:
    """The rests widened by ``width`` either side, to the encoder's last and next counts
    (the motor stood still there too; the criterion only kept a moment's stick out), and
    merged where they meet: the estimate is carried between samples at which it moved."""
    out: list[tuple[int, int]] = []
    for s, e in runs:
        a, b = max(s - width, 0), min(e + width, n)
        if out and out[-1][1] >= a:
            out[-1] = (out[-1][0], b)
        else:
            out.append((a, b))
    return out


def _carry(store: RowStore, col: list[int], run: tuple[int, int], reach: float,
           causal: bool) -> None:
    """Widen the band over one rest and carry the estimate through it (module notes), in
    windows of :data:`REST_WINDOW`."""
    s, e = run
    n = store.n_rows
    left = float(store.read(s - 1, s)[0, col[0]]) if s > 0 else None
    right = float(store.read(e, e + 1)[0, col[0]]) if e < n else None
    for a, b in chunk_ranges(e, REST_WINDOW, start=s):
        rows = np.array(store.read(a, b))
        tau = rows[:, col[0]]
        path = (play(tau, reach, left) if causal else
                taut_string(tau, reach, left, right if b == e else None))
        rows[:, col[0]] = path
        rows[:, col[1]] -= reach
        rows[:, col[2]] += reach
        store.write(a, rows)
        left = float(path[-1])


def friction_at_rest(plant: Plant, log: LogSource, names: list[str], store: RowStore,
                     quantum: float, ext_mass: int | None, chunk: int, *,
                     causal: bool = False) -> dict[str, object] | None:
    """Widen ``tau_ext``'s band by the friction's range where the motor is at rest, and
    carry its estimate through the rest (module notes), in ``store``; the summary's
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
    causal : bool, optional
        The estimate is the causal filter's: carried by the play operator (each sample from
        the ones before it), not by the taut string.

    Returns
    -------
    dict or None
        ``share`` (of the samples at rest), ``friction_range`` (the half-width added to
        the band at them, in the external torque's units), ``seconds`` (the rest's
        criterion) and ``carried`` (``"taut string"`` or ``"play"``).
    """
    coulomb = plant.actuator.coulomb
    f_c = max(coulomb.positive, coulomb.negative)
    if not (f_c > 0 and log.has_motor_encoder and "tau_ext_lo" in names):
        return None
    reach = f_c * plant.gear_product(ext_mass)
    width = max(1, math.ceil(rest_seconds(plant) / log.dt))
    col = [names.index(c) for c in ("tau_ext", "tau_ext_lo", "tau_ext_hi")]
    runs = _rest_runs(log, quantum, width, chunk)
    for run in runs:
        _carry(store, col, run, reach, causal)
    return {"share": sum(e - s for s, e in runs) / log.n_samples, "friction_range": reach,
            "seconds": width * log.dt, "carried": "play" if causal else "taut string"}
