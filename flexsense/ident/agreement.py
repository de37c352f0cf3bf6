"""Does a plant describe a log? Its frequency response against the log's measured one
(:mod:`.frf`), over the bins the log resolves and excites, with what the log itself leaves
in them — noise, the window, friction outside the linear model, a loop's answer to a torque
it holds — not counted against the plant.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np

from ..dsp.differentiators import central_derivatives, zero_phase_lowpass
from ..errors import ConfigError, DataError
from ..io.log import Log
from ..io.sensors import sensor_targets
from ..plant.linear import discretize_state_space, held_response, state_matrices
from ..plant.parameters import Plant
from ..records import Record
from .frf import (
    MAX_SEGMENT,
    PEAK_COHERENCE,
    FrequencyResponse,
    frequency_response,
    model_response,
    output_row,
    segment_count,
    weighted_median,
)

__all__ = ["Agreement", "ResponseLog", "agreement", "known_loads", "response_agreement",
           "loop_answered", "magnitude_scatter", "friction_current", "LOOP_LEAD", "SCATTER_ALLOWANCE",
           "MIN_AGREEMENT_BINS", "MIN_AGREEMENT_AVERAGES", "FRICTION_SPEED_CUTOFF"]


@dataclass(frozen=True)
class Agreement(Record):
    """How far a plant's frequency response is from a log's (:func:`response_agreement`).

    Attributes
    ----------
    error : float or None
        The weighted median relative magnitude error over the bins compared; None when
        fewer than :data:`MIN_AGREEMENT_BINS` qualified.
    bins : int
        Bins compared.
    loop_bins : int
        Excited, coherent bins left out as a loop's answer (:func:`loop_answered`), at the
        segments of the last response taken.
    """

    error: float | None
    bins: int
    loop_bins: int


def agreement(plant: Plant, current: np.ndarray, position: np.ndarray, dt: float, *,
              held: bool = True, output: str = "position",
              motor_position: np.ndarray | None = None,
              loads: Mapping[int, np.ndarray] | None = None) -> float | None:
    """The median relative magnitude error between a log's measured response (H1) and the
    plant's: :func:`response_agreement`'s ``error``, every excited coherent bin compared
    (an identification's log is one without external torques, so a loop's answer to one
    is a fault of the log to be named, not left out).

    Parameters
    ----------
    plant : Plant
        The plant whose input is the log's (k_t = 1 for a torque).
    current, position : ndarray, shape (N,)
        The motor's input and the position of ``output``.
    dt : float
        Sample interval [s].
    held : bool, optional
        The input held over each sample (zero-order hold).
    output : str, optional
        Whose position ``position`` is (:func:`model_response`; default the motor's).
    motor_position : ndarray, shape (N,), optional
        The motor's position, for the friction's speed (default ``position`` when
        ``output`` is the motor's; none, so no friction removed, otherwise).
    loads : mapping of int to ndarray, optional
        Known torques [N·m] by chain mass (1..n, held like the input), whose response the
        plant takes off the position (:func:`response_agreement`).

    Returns
    -------
    float or None
        None when the log is too short for two segments or fewer than
        :data:`MIN_AGREEMENT_BINS` bins qualify at any segment tried.
    """
    return response_agreement(plant, ResponseLog(current, position, dt, held, output,
                                                 motor_position, dict(loads or {}))).error


@dataclass(frozen=True)
class ResponseLog:
    """What a log gives the comparison of :func:`response_agreement`.

    Attributes
    ----------
    current, position : ndarray, shape (N,)
        The motor's input and the position of ``output``.
    dt : float
        Sample interval [s].
    held : bool
        The input held over each sample (zero-order hold).
    output : str
        Whose position ``position`` is (:func:`model_response`: the motor's ``position``,
        or ``position_j``).
    motor_position : ndarray, shape (N,), or None
        The motor's position, for the friction's speed (None: ``position`` when ``output``
        is the motor's; no friction removed otherwise).
    loads : mapping of int to ndarray
        Known torques [N·m] by chain mass (1..n), each held over the sample like the input.
    """

    current: np.ndarray
    position: np.ndarray
    dt: float
    held: bool = True
    output: str = "position"
    motor_position: np.ndarray | None = None
    loads: Mapping[int, np.ndarray] = field(default_factory=dict)


def response_agreement(plant: Plant, log: ResponseLog, *, leave_out_loop: bool = False
                       ) -> Agreement:
    """The median relative magnitude error between a log's measured response (H1) and the
    plant's, over the excited bins with a coherence above :data:`PEAK_COHERENCE`, each bin
    weighted by 1/ω (every octave alike).

    The segments are the default of :func:`frequency_response` (at least 8, so 15
    averages or more with their overlap: the scatter that noise and unmeasured inputs —
    an external torque, a load — leave in a coherent bin is then within what the callers'
    limits allow for). Where those resolve fewer than :data:`MIN_AGREEMENT_BINS` excited,
    coherent bins (an excitation below their first bins), the shortest longer segments
    that do are used, with at least :data:`MIN_AGREEMENT_AVERAGES` averages; fewer
    averages scatter more, so there each bin's error counts only beyond
    :data:`SCATTER_ALLOWANCE` standard errors of its measured magnitude
    (:func:`magnitude_scatter`).

    A known torque (a load motor's, logged) moves the position too, in step with the
    input where a loop answers it: the plant's response to each of ``loads`` is taken off
    the position first, so that what the log measured of it is not counted against the
    plant (the plant's own model of that response is in the comparison instead).

    With ``leave_out_loop`` the bins whose measured response is no plant's but a loop's
    answer to a torque it holds (:func:`loop_answered`) are not compared either: there the
    log's response says nothing of any plant, right or wrong.

    The response is taken from what the plant's linear part sees: the input less the
    plant's own friction outside its linear model (Coulomb, and the direction-dependent
    viscous part, :meth:`~flexsense.plant.Actuator.friction_torque` of the encoder's
    speed), so that a friction the plant models is not counted against it; which bins are
    excited is read from the input as logged.

    The plant's side is its output to that same input (:func:`.linear.held_response`),
    through the same segments, window and averages: what the estimate does to a right
    plant — the window's leakage from a strong neighbouring line into a bin of little input
    (a rigid-mode excitation fills few bins, and a position's response falls as 1/ω²
    across them), a segment's transient — is done to the model too, and not counted
    against it. A log whose input is not held is compared with the continuous response:
    the held model's H1 times the continuous-to-held ratio of :func:`model_response`.

    Parameters
    ----------
    plant : Plant
        The plant whose input is the log's (k_t = 1 for a torque).
    log : ResponseLog
    leave_out_loop : bool, optional
        Leave out the bins a loop answered (the motor's own position only: a sensor
        further along the chain is not collocated with the input, and its response need
        not be passive).

    Returns
    -------
    Agreement

    Raises
    ------
    ConfigError
        ``leave_out_loop`` for an output other than the motor's position.
    """
    current, dt, held, output = log.current, log.dt, log.held, log.output
    if leave_out_loop and output != "position":
        raise ConfigError(f"agreement: a loop's bins are told only on the motor's own "
                          f"position, found output {output!r}")
    motor = (log.position if output == "position" and log.motor_position is None
             else log.motor_position)
    seen = current if motor is None else current - friction_current(plant, motor, dt)
    position = log.position - _load_response(plant, log.loads, dt, output, log.position.size)
    loop = (lambda frf: loop_answered(frf, dt, held)) if leave_out_loop else None
    frf, good, lengthened, loop_bins = _resolved_response(seen, position, current, dt, loop)
    if frf is None:
        return Agreement(None, 0, loop_bins)
    a, b = state_matrices(plant)
    ad, bd = discretize_state_space(a, b[:, :1], dt)
    simulated = held_response(ad, bd, output_row(plant, output), seen)
    model = frequency_response(seen, simulated, 1.0 / dt,
                               segment=frf.segment).response[good]
    freq = frf.frequency[good]
    if not held:
        model = model * (model_response(plant, freq, output=output)
                         / model_response(plant, freq, dt=dt, output=output))
    error = np.abs(np.abs(frf.response[good]) / np.maximum(np.abs(model), 1e-300) - 1)
    if lengthened:
        error = np.maximum(error - SCATTER_ALLOWANCE * magnitude_scatter(frf)[good], 0.0)
    # weights 1/ω: every octave counts alike (linear bins crowd the top, where the motor's
    # own inertia dominates and any chain fits)
    return Agreement(weighted_median(error, 1.0 / freq), int(good.sum()), loop_bins)


def known_loads(log: Log, plant: Plant) -> dict[int, np.ndarray]:
    """A log's known torques (its ``load_torque_j`` columns) by chain mass, as
    :func:`flexsense.io.sensors.sensor_targets` reads the columns against ``plant``.

    Parameters
    ----------
    log : Log
    plant : Plant

    Returns
    -------
    dict of int to ndarray

    Raises
    ------
    ConfigError
        A sensor column of a spring or mass the plant does not have.
    """
    targets = sensor_targets(list(log.sensors), plant.n_masses, log.source)
    return {mass: np.asarray(log.sensors[name], dtype=float)
            for name, (kind, mass) in targets.items() if kind == "load_torque"}


def _load_response(plant: Plant, loads: Mapping[int, np.ndarray], dt: float, output: str,
                   n: int) -> np.ndarray:
    """The plant's ``output`` from rest under the known torques ``loads`` (mass → torque,
    each held over the sample), zero without any."""
    out = np.zeros(n)
    if not loads:
        return out
    a, b = state_matrices(plant)
    row = output_row(plant, output)
    for mass, torque in loads.items():
        ad, bd = discretize_state_space(a, b[:, mass:mass + 1], dt)
        out += held_response(ad, bd, row, np.asarray(torque, dtype=float)[:n])
    return out


#: How far (the sine of the angle) a bin's measured response from the motor's input to its
#: position may lie above the real axis before it is a loop's answer
#: (:func:`loop_answered`): the phase lag that a drive's delays, the window's leakage and
#: friction leave in a plant's response, beyond its scatter.
LOOP_LEAD = 0.2


def loop_answered(frf: FrequencyResponse, dt: float, held: bool) -> np.ndarray:
    """The bins whose measured response is a loop's answer, not a plant's.

    From a motor's input to its own position any passive mechanism — masses, springs,
    dampers, friction — has a receptance with Im H ≤ 0 (the mobility jωH has a
    non-negative real part: the input's power into the mechanism is never negative). Where
    the current is a position loop's answer to a torque the loop holds, the log's H1 is
    the controller's inverse, −1/C: a PD loop's lies above the real axis by
    atan(k_d ω / k_p). Such a bin says nothing of the plant, whichever it is. A bin counts
    as the loop's when, with a held input's half sample of lag taken off, Im H / |H|
    exceeds :data:`LOOP_LEAD` plus
    :data:`SCATTER_ALLOWANCE` standard errors of its phase (:func:`magnitude_scatter`,
    the same figure in radians).

    Parameters
    ----------
    frf : FrequencyResponse
        From the motor's input to its position.
    dt : float
        Sample interval [s].
    held : bool
        The input held over each sample.

    Returns
    -------
    ndarray of bool, shape (F,)
    """
    lag = frf.frequency * dt * (0.5 if held else 0.0)
    turned = frf.response * np.exp(1j * lag)
    lead = np.imag(turned) / np.maximum(np.abs(turned), 1e-300)
    return np.asarray(lead > LOOP_LEAD + SCATTER_ALLOWANCE * magnitude_scatter(frf))


def magnitude_scatter(frf: FrequencyResponse) -> np.ndarray:
    """The relative standard error of each bin's measured magnitude |H1|,
    √((1 − γ²) / (2 n γ²)) for coherence γ² over n averages (Bendat and Piersol, Random
    Data, 9.3): what noise and unmeasured inputs leave in it, zero where γ² = 1.

    Parameters
    ----------
    frf : FrequencyResponse

    Returns
    -------
    ndarray, shape (F,)
    """
    coh = np.clip(frf.coherence, 1e-12, 1.0)
    return np.asarray(np.sqrt((1.0 - coh) / (2.0 * frf.n_averages * coh)))


#: Standard errors of a bin's magnitude (:func:`magnitude_scatter`) that :func:`agreement`
#: does not count against the plant on lengthened segments: the log's own scatter is not
#: the model's error.
SCATTER_ALLOWANCE = 2.0

#: The fewest excited, coherent bins an agreement is taken over.
MIN_AGREEMENT_BINS = 3
#: The fewest segments :func:`agreement` averages when it lengthens them to resolve an
#: excitation that the default segments put in too few bins.
MIN_AGREEMENT_AVERAGES = 4


def _resolved_response(seen: np.ndarray, position: np.ndarray, current: np.ndarray,
                       dt: float, loop: Callable[[FrequencyResponse], np.ndarray] | None
                       ) -> tuple[FrequencyResponse | None, np.ndarray, bool, int]:
    """The log's response, its excited, coherent bins (less those ``loop`` marks), whether
    its segments were lengthened, and how many excited, coherent bins ``loop`` marked: the
    default segment or, where that leaves fewer than :data:`MIN_AGREEMENT_BINS` (an
    excitation below the default's first bins), the shortest longer one that does not,
    while at least :data:`MIN_AGREEMENT_AVERAGES` segments are averaged; no response when
    none does."""
    segment: int | None = None
    loop_bins = 0
    while True:
        try:
            frf = frequency_response(seen, position, 1.0 / dt, excited_by=current,
                                     segment=segment)
        except DataError:
            return None, np.zeros(0, dtype=bool), False, loop_bins
        good = frf.excited & (frf.coherence > PEAK_COHERENCE)
        if loop is not None:
            marked = good & loop(frf)
            loop_bins, good = int(marked.sum()), good & ~marked
        if good.sum() >= MIN_AGREEMENT_BINS:
            return frf, good, segment is not None, loop_bins
        segment = 2 * frf.segment
        if segment_count(seen.size, segment) < MIN_AGREEMENT_AVERAGES or segment > MAX_SEGMENT:
            return None, good, False, loop_bins


#: The low-pass of the motor's position before its speed is taken for the friction
#: removed by :func:`agreement`, as a fraction of the sampling rate (fs/10, in rad/s).
FRICTION_SPEED_CUTOFF = 0.1


def friction_current(plant: Plant, position: np.ndarray, dt: float) -> np.ndarray:
    """The plant's friction outside its linear model over a log (Coulomb, and the
    direction-dependent viscous part), in units of its input (the torque over k_t), from
    the motor's position: what :func:`agreement` takes off the input before it compares
    the log's response with the plant's linear one.

    Parameters
    ----------
    plant : Plant
    position : ndarray, shape (N,)
        The motor's position [rad].
    dt : float
        [s].

    Returns
    -------
    ndarray, shape (N,)
    """
    act = plant.actuator
    if not (act.coulomb_friction or act.coulomb_asymmetry or act.viscous_asymmetry):
        return np.zeros(np.shape(position))
    cutoff = 2 * math.pi * FRICTION_SPEED_CUTOFF / dt
    smooth = zero_phase_lowpass(np.asarray(position, dtype=float), cutoff, dt, order=4)
    speed, _ = central_derivatives(smooth, dt)
    return np.asarray(act.friction_torque(speed) / act.torque_constant)
