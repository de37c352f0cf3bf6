"""The current's sign by the innovations' likelihood: is the motion better explained by the
current as logged, or reversed?

The rigid-body test of :mod:`.sensor_faults` reads the current against what the motion
asks below the first anti-resonance. Where an external torque dwarfs the motor's own (a
position loop holding a load: the current is the load's answer), it cannot tell; yet the
whole model can. With the current reversed, the external torque must also carry twice the
motion's own torque (inertia and friction), which a torque model tuned to the log does not
predict. So the filter is tuned twice over the log's head — as logged, and with the
current negated (the same kind and current noise, each at its likelihood's optimum) — and
the two are compared sample by sample (a Vuong test of two non-nested hypotheses):
``gain[k]`` is the reversed current's negative log-likelihood at sample k less the
logged one's.

- The whole head: ``z`` is the mean gain over the standard error of :data:`SIGN_BLOCKS`
  block means (blocks long enough to hold the innovations' correlation, and the model's
  error as well). Below ``−SIGN_Z``: the current reads reversed.
- A stretch: each block's ``z`` from sub-blocks of :data:`SIGN_SUB_ROWS` rows. One run of
  consecutive blocks each below ``−SIGN_Z``, with the rest of the head above ``+SIGN_Z``:
  the sign flips on those rows (a sensor or wiring fault). A wrong plant, whose blocks
  go either way and whose rest is not clearly right, is not read as one.
- Otherwise the likelihood tells the current as logged (``z`` above ``SIGN_Z``) or
  cannot tell (skipped).

The test needs the intensity tuned (the default, ``auto``): with a fixed intensity the two
hypotheses are not on an equal footing.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..observers.kalman import KalmanDesign
from ..observers.tuning import SearchRows, innovations_cost, sample_costs, search_scalar
from ..plant import Plant
from ..records import Record

__all__ = ["SignEvidence", "sign_evidence", "reversed_gain", "SIGN_BLOCKS", "SIGN_SUB_ROWS",
           "SIGN_Z", "SIGN_ROWS", "SIGN_TOLERANCE"]

#: Blocks of the head for the whole-head z; rows of a sub-block for a block's z; the z
#: beyond which a sign is told; rows of the head read (the other checks read as many).
SIGN_BLOCKS, SIGN_SUB_ROWS, SIGN_Z, SIGN_ROWS = 16, 64, 4.0, 1 << 13
#: The reversed current's intensity is refined to this much of a decade only: the
#: likelihood is flat near its optimum, and a coarser optimum only favours the current as
#: logged.
SIGN_TOLERANCE = 0.25
#: The fewest sub-blocks a block needs for its z.
_MIN_SUBS = 4


@dataclass(frozen=True)
class SignEvidence(Record):
    """What the likelihood says of the current's sign over the head.

    Attributes
    ----------
    z : float
        The whole head's: above 0 the current as logged explains the motion better.
    reversed_rows : tuple of int or None
        Samples ``(a, b)`` (from 0, ``b`` excluded) where the current reads reversed: the
        whole head, one stretch of it, or None.
    inside, outside : float
        For a stretch, the z on it and on the rest of the head (NaN otherwise).
    compared : tuple of int
        The samples ``(a, b)`` compared.
    """

    z: float
    reversed_rows: tuple[int, int] | None
    inside: float
    outside: float
    compared: tuple[int, int]


def _z(gain: np.ndarray, rows: int) -> float:
    """The mean of ``gain`` over the standard error of its means over ``rows`` rows."""
    k = gain.size // rows
    means = gain[:k * rows].reshape(k, rows).mean(axis=1)
    spread = float(means.std(ddof=1)) / math.sqrt(k)
    return float(means.mean()) / spread if spread > 0 else math.copysign(math.inf, means.mean())


def sign_evidence(gain: np.ndarray, start: int) -> SignEvidence | None:
    """The verdict of the module notes from the per-sample ``gain`` (the reversed current's
    negative log-likelihood less the logged one's) of samples ``start, start + 1, …``.

    Parameters
    ----------
    gain : ndarray, shape (N,)
    start : int
        The sample of ``gain[0]``.

    Returns
    -------
    SignEvidence or None
        None where the rows are too few for the blocks.
    """
    size = gain.size // SIGN_BLOCKS
    if size < _MIN_SUBS * SIGN_SUB_ROWS:
        return None
    blocks = gain[:size * SIGN_BLOCKS].reshape(SIGN_BLOCKS, size)
    z = _z(blocks.reshape(-1), size)
    compared = (start, start + SIGN_BLOCKS * size)
    if z < -SIGN_Z:
        return SignEvidence(z, compared, math.nan, math.nan, compared)
    flagged = np.flatnonzero([_z(b, SIGN_SUB_ROWS) < -SIGN_Z for b in blocks])
    if flagged.size and flagged[-1] - flagged[0] + 1 == flagged.size:
        a, b = int(flagged[0]), int(flagged[-1]) + 1
        inside = _z(blocks[a:b].reshape(-1), SIGN_SUB_ROWS)
        rest = np.concatenate([blocks[:a].reshape(-1), blocks[b:].reshape(-1)])
        outside = _z(rest, SIGN_SUB_ROWS) if rest.size >= _MIN_SUBS * SIGN_SUB_ROWS else math.nan
        if inside < -SIGN_Z and outside > SIGN_Z:
            return SignEvidence(z, (start + a * size, start + b * size), inside, outside,
                                compared)
    return SignEvidence(z, None, math.nan, math.nan, compared)


def reversed_gain(plant: Plant, design_of: Callable[[float], KalmanDesign],
                  rows: SearchRows, *, logged: float, start: float,
                  x0: Callable[[KalmanDesign], np.ndarray], skip: int) -> np.ndarray:
    """The per-sample gain of the module notes over ``rows``: the torque model's intensity
    searched again with the current negated (from ``start``, to :data:`SIGN_TOLERANCE`),
    both designs at their likelihood's optimum.

    Parameters
    ----------
    plant : Plant
    design_of : callable
        ``design_of(intensity) -> KalmanDesign``, the kind and the current noise chosen.
    rows : SearchRows
        The head, the current as logged (its delay undone).
    logged : float
        The intensity at the likelihood's optimum for the current as logged.
    start : float
        The kind's default intensity (the search's centre).
    x0 : callable
        ``x0(design)``: the first predicted state.
    skip : int
        The start's rows left out.

    Returns
    -------
    ndarray, shape (len(rows) - skip,)

    Raises
    ------
    ObserverDesignError
        No intensity of the search gives a design.
    """
    negated = SearchRows(-rows.current, rows.position, rows.friction_sign, rows.loads)

    def cost(design: KalmanDesign) -> float:
        return innovations_cost(plant, design, negated, x0=x0(design), skip=skip)

    found = search_scalar(cost, design_of, start, tolerance=SIGN_TOLERANCE)
    mine, theirs = design_of(logged), design_of(10.0 ** found.log_value)
    return np.asarray(sample_costs(plant, theirs, negated, x0=x0(theirs), skip=skip)
                      - sample_costs(plant, mine, rows, x0=x0(mine), skip=skip))
