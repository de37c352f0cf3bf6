"""The actuator regression's passes over its logs: the unknowns and their regressor
columns (friction per direction included), each run's regressors added up chunk by chunk
with every m-th row kept for the fit series, the rows near a reversal left out for the
reversals' allowance, and the refusal of a per-direction fit of a log that hardly moves
one way."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from ..dsp import mth_of
from ..errors import IdentificationError
from ..io import LogSource
from ..records import Record
from .lsq import Compressed
from .regressors import MotorSignals, motor_signal_chunks
from .results import SERIES_POINTS

__all__ = ["Pass", "column_names", "regressor_columns", "check_directions", "whole", "gather",
           "reversal_width", "without_reversals", "MIN_DIRECTION_SHARE", "REVERSAL_PERIODS"]


def column_names(coulomb: bool, offset: bool, asymmetric: bool) -> list[str]:
    """The unknowns; a direction-dependent one is ``name+`` and ``name-``.

    Parameters
    ----------
    coulomb, offset, asymmetric : bool
        Fit the Coulomb friction, the offset, friction per direction.

    Returns
    -------
    list of str
    """
    if not asymmetric:
        return (["inertia", "viscous_friction"] + ["coulomb_friction"] * coulomb
                + ["offset"] * offset)
    return (["inertia", "viscous_friction+", "viscous_friction-"]
            + ["coulomb_friction+", "coulomb_friction-"] * coulomb + ["offset"] * offset)


def regressor_columns(sig: MotorSignals, coulomb: bool, offset: bool, asymmetric: bool
             ) -> list[np.ndarray]:
    """The regressor columns of :func:`column_names`: per direction, ``θ̇⁺ = θ̇ [θ̇ > 0]``
    and ``θ̇⁻ = θ̇ [θ̇ < 0]`` with coefficients B_m±, and the filtered ``[θ̇ > 0]`` and
    ``−[θ̇ < 0]`` with coefficients F_c± (all >= 0).

    Parameters
    ----------
    sig : MotorSignals
    coulomb, offset, asymmetric : bool
        As :func:`column_names`.

    Returns
    -------
    list of ndarray
    """
    ones = [np.ones(sig.n_samples)] * offset
    if not asymmetric:
        return [sig.acceleration, sig.velocity] + [sig.friction_sign] * coulomb + ones
    w = sig.velocity
    dry = [sig.moving_positive, sig.friction_sign - sig.moving_positive] if coulomb else []
    return [sig.acceleration, np.where(w > 0, w, 0.0), np.where(w < 0, w, 0.0)] + dry + ones


@dataclass
class Pass(Record):
    """One run's regressors added up over its chunks, and every m-th row for the series.

    Attributes
    ----------
    data : Compressed or None
        The regression's sums (None before the first chunk).
    moving : ndarray of int, shape (2,)
        Samples moving in the positive and in the negative direction.
    time, current, rows, direction : list of ndarray
        Every m-th row's time, current, regressors and speed sign, chunk by chunk.
    without_reversals : Compressed or None
        The same sums with the rows around each reversal left out, where asked
        (:func:`gather`'s ``also_without``).
    """

    data: Compressed | None = None
    moving: np.ndarray = field(default_factory=lambda: np.zeros(2, dtype=int))  # (+, −)
    time: list[np.ndarray] = field(default_factory=list)
    current: list[np.ndarray] = field(default_factory=list)
    rows: list[np.ndarray] = field(default_factory=list)
    direction: list[np.ndarray] = field(default_factory=list)  # sign of the speed
    without_reversals: Compressed | None = None


#: Least share of a log's samples moving in each direction for a per-direction fit.
MIN_DIRECTION_SHARE = 0.1


def check_directions(one: Pass, source: str) -> None:
    """Refuse a per-direction fit of a log that hardly moves one way: the friction of the
    direction it hardly moves in would rest on a few samples, its interval with them.

    Parameters
    ----------
    one : Pass
    source : str
        The log, for the message.

    Raises
    ------
    IdentificationError
        Less than :data:`MIN_DIRECTION_SHARE` of the samples in one direction.
    """
    total = whole(one).n_rows
    for share, side in zip(one.moving / total, ("positive", "negative")):
        if share < MIN_DIRECTION_SHARE:
            raise IdentificationError(
                f"{source}: the motor moves in the {side} direction in {100 * share:.3g} % of "
                f"the log, expected at least {100 * MIN_DIRECTION_SHARE:g} % for friction per "
                f"direction; excite both directions or fit one friction (--friction symmetric)")


def whole(one: Pass) -> Compressed:
    """The pass's sums.

    Parameters
    ----------
    one : Pass

    Returns
    -------
    Compressed

    Raises
    ------
    IdentificationError
        A pass that saw no chunk (a log with no samples left after its edges).
    """
    if one.data is None:  # motor_signal_chunks refuses a log too short to yield a chunk
        raise IdentificationError("the log has no samples left after its edges")
    return one.data


#: The samples either side of a reversal that the reversals' allowance leaves out, in
#: periods of the band's cutoff: about the support of the zero-phase low-pass there,
#: through which the friction's jump at the reversal reaches its neighbours.
REVERSAL_PERIODS = 0.5


def reversal_width(bandwidth: float, dt: float) -> int:
    """Samples either side of a reversal left out by the reversals' allowance
    (:data:`REVERSAL_PERIODS` of the band's cutoff, at least 1).

    Parameters
    ----------
    bandwidth : float
        The regression's band [rad/s].
    dt : float
        Sample interval [s].

    Returns
    -------
    int
    """
    return max(1, math.ceil(REVERSAL_PERIODS * 2 * math.pi / (bandwidth * dt)))


def without_reversals(sig: MotorSignals, width: int) -> MotorSignals:
    """``sig`` less its rows within ``width`` samples of a change of the filtered speed's
    sign: there the Coulomb friction switched inside a sample, which neither the encoder's
    sign nor the sampled model holds.

    Parameters
    ----------
    sig : MotorSignals
    width : int

    Returns
    -------
    MotorSignals
    """
    change = np.flatnonzero(np.diff(np.sign(sig.velocity)) != 0)
    near = (change[:, None] + np.arange(1 - width, width + 1)[None, :]).ravel()
    keep = np.ones(sig.velocity.size, dtype=bool)
    keep[near[(near >= 0) & (near < keep.size)]] = False
    return dataclasses.replace(sig, **{f.name: getattr(sig, f.name)[keep]
                                       for f in dataclasses.fields(sig)
                                       if isinstance(getattr(sig, f.name), np.ndarray)})


def gather(runs: Sequence[LogSource], bw: float,
            columns: Callable[[MotorSignals], list[np.ndarray]], chunk: int,
            build: Callable[[MotorSignals, list[np.ndarray]], Compressed],
            late: float = 0.0, also_without: int = 0) -> Pass:
    """The runs' regressors added up over their chunks (the current taken ``late``
    samples later), and with ``also_without`` positive the same sums without the rows
    within that many samples of a reversal too, from the same filtered chunks.

    Parameters
    ----------
    runs : sequence of Log or SpooledLog
    bw : float
        The band [rad/s].
    columns : callable
        ``columns(sig)``: the regressor columns of a chunk.
    chunk : int
        Rows per chunk.
    build : callable
        ``build(sig, columns)``: the chunk's :class:`.lsq.Compressed` sums.
    late : float, optional
        Samples the current is taken later.
    also_without : int, optional
        Samples either side of a reversal left out of the pass's ``without_reversals``
        (0: not computed).

    Returns
    -------
    Pass
    """
    out = Pass()
    for run in runs:
        step = max(1, math.ceil(run.n_samples / SERIES_POINTS))
        for sig in motor_signal_chunks(run, bw, chunk=chunk, late=late):
            cols = columns(sig)
            part = build(sig, cols)
            out.data = part if out.data is None else out.data + part
            if also_without:  # the refit's sums, without filtering the log again
                cut = without_reversals(sig, also_without)
                less = build(cut, columns(cut))
                out.without_reversals = less if out.without_reversals is None \
                    else out.without_reversals + less
            out.moving += (np.count_nonzero(sig.velocity > 0),
                           np.count_nonzero(sig.velocity < 0))
            keep = mth_of(sig.first, step)
            # copies: a view would keep the whole chunk alive
            out.time.append(sig.time[keep].copy())
            out.current.append(sig.current[keep].copy())
            out.rows.append(np.column_stack([c[keep] for c in cols]))
            out.direction.append(np.sign(sig.velocity[keep]))
    return out
