"""Sensor faults a log shows before it is used: a current that never changes, a current of
the wrong sign, a current sensor that clipped, an encoder that stuck.

The two checks of the current compare it with what the motion asks of the motor, through
the plant's rigid body below its first anti-resonance (where the chain follows the motor
as one body): ``u_motion = (J θ̈ + B θ̇ + friction(θ̇)) / k_t`` with ``J`` the motor's and
the chain's inertias together and ``B`` the motor's and the chain's viscous friction to
the frame (reflected through the gears), both signals low-passed (zero phase) at half the
first anti-resonance (the clamped chain's first mode; a tenth of the sampling rate for an
axis alone), from the motor's encoder.

- ``current_sign``: the gain from the current to ``u_motion`` (1 for a right log, whatever
  external torque acts, as long as it is not in step with the current; −1 for a reversed
  current or encoder), with a 2σ spread; below 0 beyond the spread, a warning; within the
  spread of 0 (an external torque that dwarfs the motor's), skipped. The gain is feasible
  generalized least squares: what the current does not explain (external torques, noise)
  is coloured, often a few strong lines, so both signals are filtered by the inverse of
  its autoregressive model before the gain and its error are taken (a plain least-squares
  gain with the residual's independent samples counted from its spectrum lets an external
  torque in the band hide a reversed current).
- ``current_clipping``: the current at its largest (or smallest) value on at least
  :data:`PLATEAU_FRACTION` of the samples, in runs (a plateau), while the motion asks for
  more there than the log holds (by :data:`CLIP_EXCESS` of the level, on average): a
  sensor that clipped, which biases every fit (a drive that saturates gives the motor what
  it logs, and is not flagged). Where the motion asks less than the level by as much (an
  external torque takes the current there, as when a loop holds a load), the motor side
  cannot tell a clipped sensor from a drive at its limit; a plateau that stands out from
  the samples just inside it (:data:`SPIKE`: a clip piles up what lay beyond the level, a
  coarsely quantised current's peak code does not) is then a warning that says so. A
  saturated drive whose logged current carries its sensor's noise has no plateau.

- ``current_constant``: the current (or torque) holds one value on every row read: a
  sensor not logged, or a drive switched off while the rig is driven from outside; either
  way the estimate reads the whole motion as external torque, which the warning says (the
  other checks are then skipped).

- ``encoder_stuck``: the motor's encoder repeats one value on at least
  :data:`STUCK_ROWS` samples although it counted on every one of as many samples before,
  then jumps by at least :data:`CATCH_UP` of the distance their speed would have covered
  meanwhile, and by more than twice any step before: the encoder stopped while the motor
  turned on, and caught up. A motor that stops (a reversal, stiction) starts again from
  rest, with no such jump; an encoder that counts rarely (a slow motor) did not count on
  every sample before.

A check that cannot be computed (no motor encoder, a log too short for the low-pass, a
current without content below the resonance) is ``skipped``, with why.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.signal

from ..dsp.differentiators import central_derivatives, zero_phase_lowpass
from ..ident.diagnostics import Check
from ..ident.regressors import QUANTUM_ROWS
from ..io import LogSource
from ..plant import Plant, modes
from .sign_likelihood import SIGN_Z, SignEvidence

__all__ = ["sensor_checks", "with_likelihood", "PLATEAU_FRACTION", "CLIP_EXCESS",
           "SPIKE", "SAMPLES_PER_PERIOD", "WHITENING_ORDER", "STUCK_ROWS", "CATCH_UP"]

#: The share of samples at an extreme that makes a plateau, and how much more than the
#: plateau's level the motion must ask there (a fraction of the level) to call it clipped.
PLATEAU_FRACTION, CLIP_EXCESS = 0.005, 0.1
#: Where the motion asks less than the plateau (a load takes the current there), the
#: plateau must hold at least this many times the samples within three steps inside it: a
#: clip piles up what lay beyond the level, a quantised current's peak code does not.
SPIKE = 1.0
#: ``current_sign``: the low-passed signals are taken at this many samples per period of
#: the band's top, and what the current does not explain is whitened by an autoregressive
#: model of this many lags.
SAMPLES_PER_PERIOD, WHITENING_ORDER = 8, 8
#: ``encoder_stuck``: the fewest repeated samples, and the share of the distance the speed
#: before would have covered meanwhile that the jump after must make up.
STUCK_ROWS, CATCH_UP = 5, 0.8
_MIN_ROWS = 64


def _rigid_band(plant: Plant, fs: float) -> float:
    """The low-pass [rad/s]: half the first anti-resonance (above it the chain no longer
    follows the motor as one body), at most a tenth of fs."""
    top = 2 * math.pi * fs / 10
    if plant.chain is None:
        return top
    clamped = [float(w) for w in modes(plant, boundary="clamped").omega if w > 1e-9]
    return min(top, 0.5 * clamped[0]) if clamped else top


def _motion_current(plant: Plant, position: np.ndarray, dt: float, cutoff: float
                    ) -> np.ndarray:
    """What the motion asks of the motor, in the input's units (rigid body)."""
    act = plant.actuator
    inertia, viscous = act.inertia, act.viscous_friction
    if plant.chain is not None:  # each mass at the motor's speed (its gears reflected)
        ratio = np.cumprod(1.0 / np.asarray(plant.chain.gear_ratios, dtype=float))
        inertia += float(np.asarray(plant.chain.inertias) @ ratio**2)
        viscous += float(np.asarray(plant.chain.ground_damping) @ ratio**2)
    speed, accel = central_derivatives(zero_phase_lowpass(position, cutoff, dt, order=4), dt)
    torque = inertia * accel + viscous * speed + act.friction_torque(speed)
    return np.asarray(torque / act.torque_constant)


def sensor_checks(plant: Plant, log: LogSource) -> tuple[Check, ...]:
    """``current_constant``, ``current_sign``, ``current_clipping`` and ``encoder_stuck``
    of the log's head (module notes).

    Parameters
    ----------
    plant : Plant
        As the estimators see it (k_t = 1 for a torque log).
    log : Log or SpooledLog

    Returns
    -------
    tuple of Check
    """
    head = log[0:min(log.n_samples, QUANTUM_ROWS)]  # the head, as the other checks
    current = np.asarray(head.current, dtype=float)
    constant = _constant(current, head.input)
    if constant.status == "warning":
        return (constant, *_skipped(f"the {head.input} is constant"))
    if not log.has_motor_encoder:
        return (constant, *_skipped("the log has no motor encoder"))
    if head.n_samples < _MIN_ROWS:
        return (constant, *_skipped(f"the log has {head.n_samples} rows, fewer than {_MIN_ROWS}"))
    cutoff = _rigid_band(plant, head.fs)
    position = np.asarray(head.motor_position("the sensor checks"), dtype=float)
    asked = _motion_current(plant, position, head.dt, cutoff)
    seen = zero_phase_lowpass(current, cutoff, head.dt, order=4)
    return (constant, _sign(seen, asked, head.dt, cutoff), _clipping(current, seen, asked),
            _stuck(position, head.dt))


def _constant(current: np.ndarray, kind: str) -> Check:
    """``current_constant``: one value on every row read (module notes)."""
    span = float(np.ptp(current)) if current.size else 0.0
    if span > 0:
        return Check("current_constant", "ok", span, 0.0)
    value = float(current[0]) if current.size else math.nan
    return Check("current_constant", "warning", 0.0, 0.0,
                 f"the {kind} is {value:g} on every one of the {current.size} rows read: the "
                 f"motion is read as external torque alone (a {kind} not logged, or a drive "
                 f"switched off while the rig is driven from outside)")


def _skipped(why: str) -> tuple[Check, ...]:
    return (Check("current_sign", "skipped", math.nan, 0.0, why),
            Check("current_clipping", "skipped", math.nan, PLATEAU_FRACTION, why),
            Check("encoder_stuck", "skipped", math.nan, CATCH_UP, why))


def _stuck(position: np.ndarray, dt: float) -> Check:
    """The longest stretch where the encoder stuck while the motor turned (module notes)."""
    step = np.diff(position)
    still = np.concatenate([[0], (step == 0).astype(np.int8), [0]])
    starts, ends = np.flatnonzero(np.diff(still) == 1), np.flatnonzero(np.diff(still) == -1)
    length = ends - starts  # runs of repeated values: steps [start, end) are zero
    keep = (length >= STUCK_ROWS) & (starts >= length) & (ends < step.size)
    starts, ends, length = starts[keep], ends[keep], length[keep]
    moved = np.concatenate([[0.0], np.cumsum(np.abs(step))])
    counted = np.concatenate([[0], np.cumsum(step != 0)])
    every = counted[starts] - counted[starts - length] == length  # counted on each before
    speed = (moved[starts] - moved[starts - length]) / length  # per sample
    jump = np.abs(step[ends])  # the step that ends the run
    stuck = every & (jump >= CATCH_UP * speed * length)
    for i in np.flatnonzero(stuck):  # the few left: a jump that stands out of the steps before
        stuck[i] = jump[i] > 2 * float(np.max(np.abs(step[starts[i] - length[i]:starts[i]])))
    if not stuck.any():
        return Check("encoder_stuck", "ok", 0.0, CATCH_UP)
    worst = int(np.argmax(np.where(stuck, length, 0)))
    a, b = int(starts[worst]), int(ends[worst])  # the repeated samples are a .. b
    return Check("encoder_stuck", "warning", float(length[worst]), CATCH_UP,
                 f"the motor's encoder repeats {position[a]:.6g} on rows {a + 2} to {b + 2} "
                 f"({b - a + 1} samples) after counting on each of as many before (at "
                 f"{speed[worst] / dt:.3g} per second), then jumps by {jump[worst]:.3g}: "
                 f"it stuck while the motor turned ({int(stuck.sum())} such stretch(es)); "
                 f"what it missed reads as a torque: leave those rows out")


def _whitened_gain(u: np.ndarray, a: np.ndarray) -> tuple[float, float]:
    """The gain from ``u`` to ``a`` by feasible generalized least squares: least squares,
    then both signals filtered by the inverse of an autoregressive model of what the
    current does not explain (:data:`WHITENING_ORDER` lags), twice; and the gain's standard
    error from the whitened residual."""
    gain = float(a @ u) / float(u @ u)
    p = WHITENING_ORDER
    uw, aw = u, a
    if u.size > 4 * p:
        for _ in range(2):
            rest = a - gain * u
            lags = np.column_stack([rest[p - j - 1:rest.size - j - 1] for j in range(p)])
            phi = np.linalg.lstsq(lags, rest[p:], rcond=None)[0]
            inverse = np.concatenate([[1.0], -phi])
            uw = scipy.signal.lfilter(inverse, [1.0], u)[p:]
            aw = scipy.signal.lfilter(inverse, [1.0], a)[p:]
            gain = float(aw @ uw) / float(uw @ uw)
    e = aw - gain * uw
    return gain, math.sqrt(float(e @ e) / max(e.size - p - 1, 1) / float(uw @ uw))


def _sign(seen: np.ndarray, asked: np.ndarray, dt: float, cutoff: float) -> Check:
    # the low-passed signals at SAMPLES_PER_PERIOD samples per period of the band's top
    step = max(1, int(2 * math.pi / (dt * SAMPLES_PER_PERIOD * cutoff)))
    u = seen[::step] - seen.mean()
    if not float(u @ u) > 0:
        return Check("current_sign", "skipped", math.nan, 0.0,
                     "the current has no content below the first resonance")
    gain, error = _whitened_gain(u, asked[::step] - asked.mean())
    spread = 2.0 * error
    if abs(gain) <= spread:
        return Check("current_sign", "skipped", gain, 0.0,
                     f"the current explains too little of the motion to tell its sign (gain "
                     f"{gain:.2f} ± {spread:.2f} from the current to what the motion asks)")
    bad = gain < 0
    return Check("current_sign", "warning" if bad else "ok", gain, 0.0,
                 f"the motor moves against its current (gain {gain:.2f} ± {spread:.2f} from "
                 f"the current to what the motion asks, 1 for a right log): the current's "
                 f"sign or the encoder's direction is reversed; negate one of them in the log"
                 if bad else "")


def with_likelihood(rigid: Check, evidence: SignEvidence | None) -> Check:
    """``current_sign`` from the rigid-body test and the likelihood's
    (:mod:`.sign_likelihood`): a reversal either finds is a warning (the likelihood's
    first: it names the rows); where the rigid body cannot tell, the likelihood's verdict.

    Parameters
    ----------
    rigid : Check
        The rigid-body ``current_sign``.
    evidence : SignEvidence or None
        None where the likelihood was not computed (an intensity given, a short log).

    Returns
    -------
    Check
    """
    if evidence is None:
        return rigid
    if evidence.reversed_rows is not None:
        a, b = (r + 2 for r in evidence.reversed_rows)  # the file's rows, after its header
        first, last = (r + 2 for r in evidence.compared)
        if math.isnan(evidence.inside):
            where = f"on every block of rows {a} to {b - 1} compared (z {evidence.z:.1f})"
            fix = ("the current's sign or the encoder's direction is reversed; negate one of "
                   "them in the log")
        else:
            where = (f"on rows about {a} to {b - 1} (z {evidence.inside:.1f}) and as logged "
                     f"on the rest of rows {first} to {last - 1} (z {evidence.outside:.1f})")
            fix = ("the current's sign flips within the log (a sensor or wiring fault): "
                   "leave those rows out, or negate them")
        return Check("current_sign", "warning", evidence.z, -SIGN_Z,
                     f"the motion is explained better by the current reversed {where}, by "
                     f"the innovations' likelihood: {fix}")
    if rigid.status != "skipped":
        return rigid
    if evidence.z > SIGN_Z:
        return Check("current_sign", "ok", evidence.z, SIGN_Z)
    return Check("current_sign", "skipped", evidence.z, SIGN_Z,
                 f"{rigid.message}; the innovations' likelihood cannot tell either (z "
                 f"{evidence.z:.1f} for the current as logged against reversed)")


def _clipping(current: np.ndarray, seen: np.ndarray, asked: np.ndarray) -> Check:
    """The worse extreme's plateau, and what the motion asks there (module notes)."""
    span = float(current.max() - current.min())
    worst = (0.0, "")
    for level, side in ((float(current.max()), 1.0), (float(current.min()), -1.0)):
        at = np.abs(current - level) <= 1e-9 * max(span, abs(level))
        share = float(at.mean())
        if share < PLATEAU_FRACTION or (at[1:] & at[:-1]).sum() < 2 or level * side <= 0:
            continue
        excess = float(np.mean((asked[at] - seen[at]) * side)) / abs(level)
        rows = np.flatnonzero(at)
        where = (f"the current sits at {level:.6g} on {100 * share:.1f} % of the samples "
                 f"(rows {rows[0] + 2} to {rows[-1] + 2})")
        if excess > CLIP_EXCESS:
            why = (f"{where} while the motion asks {100 * excess:.0f} % more there: a clipped "
                   "current sensor; the fits and estimates are biased: log with a wider range")
        elif excess < -CLIP_EXCESS and share >= SPIKE * _just_inside(current, level, side):
            why = (f"{where}, where the motion asks {100 * -excess:.0f} % less than that: an "
                   "external torque takes the current there, so the motor side cannot tell a "
                   "clipped current sensor from a drive at its limit; if the sensor clipped, "
                   "the external torque and the fits are biased on those rows: log with a "
                   "wider range")
        else:
            continue
        if share > worst[0]:
            worst = (share, why)
    return Check("current_clipping", "warning" if worst[0] else "ok", worst[0],
                 PLATEAU_FRACTION, worst[1])


def _just_inside(current: np.ndarray, level: float, side: float) -> float:
    """The share of samples within three steps inside an extreme (a step: the gap to the
    next value logged, or the median step between samples, whichever is larger)."""
    inside = side * (level - current)
    gap = float(np.min(inside[inside > 0], initial=np.inf))
    step = max(gap, float(np.median(np.abs(np.diff(current)))))
    return float(np.mean((inside > 0) & (inside <= 3 * step)))
