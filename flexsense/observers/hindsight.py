"""The causal filter's torque model chosen by the smoother's hindsight.

Where its model holds, the smoother's estimate of the external torque is the conditional
mean given the whole log, ``τ̂_s = E[τ | y_1 … y_N]``. Its error is then orthogonal to
every function of the data, the causal filter's estimate ``τ̂_f`` among them, so

    E(τ − τ̂_f)² = E(τ − τ̂_s)² + E(τ̂_s − τ̂_f)²:

of the causal filters, the one whose estimate is nearest the smoother's is the one nearest
the truth, and it is found without the truth.

The innovations' likelihood (:mod:`.tuning`) judges a design by how well it predicts the
encoder one sample ahead. For a torque that jumps and holds (pulses, a contact) that
choice is made by the long stretches where the torque holds, and the filter lags each
jump; the filter nearest the smoother follows the jumps as far as the encoder's noise
lets it. The smoother itself is tuned by the likelihood: with the whole log on both sides
of each sample, its estimate depends far less on the intensity than the causal filter's.

:func:`tune_to_reference` searches one kind's intensity on log10 as
:func:`.tuning.tune_scalar` does (the same grid, its extensions and the refinement), the
cost the mean square of ``τ̂_f − τ̂_s`` over the log's first :data:`HINDSIGHT_ROWS` rows
after the filter's start.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..errors import DataError
from ..plant.parameters import Plant
from ..records import Record
from .kalman import KalmanDesign, SteadyStateKalman
from .tuning import SearchRange, SearchRows, search_rows, search_scalar

__all__ = ["HindsightTuning", "hindsight_cost", "tune_to_reference", "HINDSIGHT_ROWS",
           "GRID_DECADES", "GRID_POINTS", "TOLERANCE"]

#: Rows the search reads at most (some 30 s at 1 kHz: a search costs about a hundred
#: passes of the filter, each kind's and the smoother's own tuning).
HINDSIGHT_ROWS = 1 << 15
#: The search's grid (decades either side of the kind's default, points: a decade apart,
#: extended where the least distance lies at an edge) and its refinement's tolerance on
#: log10 of the intensity (a tenth of a decade moves the estimate far less than the
#: search's choice of kind).
GRID_DECADES, GRID_POINTS, TOLERANCE = 4.0, 9, 0.05


@dataclass(frozen=True)
class HindsightTuning(Record):
    """The causal filter's intensity nearest the reference, and how it was found.

    Attributes
    ----------
    value : float
        The intensity, in its kind's unit.
    rms : float
        RMS of ``τ̂_f − τ̂_s`` at it, over the tuning rows after the start [N·m].
    at_bound : bool
        The least distance lies at the edge of the search.
    evaluations : int
        Filter runs.
    """

    value: float
    rms: float
    at_bound: bool
    evaluations: int


def hindsight_cost(plant: Plant, design: KalmanDesign, rows: SearchRows,
                   reference: np.ndarray, *, x0: np.ndarray | None = None,
                   skip: int = 0) -> float:
    """The mean square of the causal filter's external torque less ``reference``, the
    first ``skip`` samples left out; inf where it is not finite.

    Parameters
    ----------
    plant : Plant
    design : KalmanDesign
        One external torque.
    rows : SearchRows
    reference : ndarray, shape (N,)
        The smoother's external torque over the same rows [N·m].
    x0 : ndarray, shape (n_x,), optional
        The first predicted state (default rest).
    skip : int, optional

    Returns
    -------
    float
        [N²·m²].
    """
    kf = SteadyStateKalman(plant, design)
    kf.reset(x0)
    with np.errstate(over="ignore", invalid="ignore"):
        gap = (kf.run(rows.current, rows.position, rows.friction_sign, rows.loads)
               .tau_ext[skip:, 0] - reference[skip:])
        value = float(np.mean(gap * gap)) if gap.size else math.inf
    return value if math.isfinite(value) else math.inf


def tune_to_reference(plant: Plant, design_for: Callable[[float], KalmanDesign], dt: float,
                      rows: SearchRows, reference: np.ndarray, *, start: float,
                      x0: Callable[[KalmanDesign], np.ndarray] | None = None
                      ) -> HindsightTuning:
    """The intensity whose causal estimate is nearest ``reference`` (module notes).

    Parameters
    ----------
    plant : Plant
    design_for : callable
        ``design_for(intensity) -> KalmanDesign``: every other design choice fixed.
    dt : float
        Sample interval [s].
    rows : SearchRows
    reference : ndarray, shape (M,)
        The smoother's external torque over the first M = min(N, :data:`HINDSIGHT_ROWS`)
        rows.
    start : float
        The centre of the search (the kind's default intensity).
    x0 : callable, optional
        ``x0(design)``: the first predicted state (default rest).

    Returns
    -------
    HindsightTuning

    Raises
    ------
    DataError
        A log too short to tune on, or a reference of another length.
    ObserverDesignError
        No intensity of the search gives a design.
    """
    head, skip = search_rows(rows, dt, HINDSIGHT_ROWS)
    if reference.shape != (head.current.shape[0],):
        raise DataError(f"reference: expected shape ({head.current.shape[0]},), found "
                        f"{reference.shape}")
    found = search_scalar(lambda design: hindsight_cost(
        plant, design, head, reference, x0=None if x0 is None else x0(design), skip=skip),
        design_for, start, within=SearchRange(decades=GRID_DECADES), points=GRID_POINTS,
        tolerance=TOLERANCE)
    return HindsightTuning(value=10.0**found.log_value, rms=math.sqrt(found.least),
                           at_bound=found.at_bound, evaluations=found.evaluations)
