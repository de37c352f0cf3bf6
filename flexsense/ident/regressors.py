"""Motor signals for identification: aligned current, velocity and acceleration.

Both the current and the encoder position are low-passed by the same zero-phase
Butterworth filter (order 4 by default, as in the EMPS reference procedure), then the
velocity and acceleration are exact central differences of the filtered position, and
the current is aligned to them (the sign of the velocity, for Coulomb friction, is
filtered by the same low-pass: parallel filtering): the second central difference at sample k equals the
mean of the accelerations held over [t_{k−1}, t_k) and [t_k, t_{k+1}), so it belongs to
the mean of currents k−1 and k (docs/conventions.md, "What the paper leaves out", 5). A logged velocity column, when
present, is filtered and differentiated instead of the position. ``edge`` samples are
dropped at both ends, where the zero-phase filter and the differences are not valid.

Default band (:func:`default_bandwidth`): fs/10 (100 Hz at 1 kHz, the EMPS choice); for a
chain it is also kept at most twice the highest resonance of the model, so that the fit
sees the whole chain but not the encoder's quantization noise far above it.

A coarse encoder makes the acceleration noisy (errors in variables: least squares then
shrinks J by var(θ̈)/(var(θ̈) + var(noise))): :func:`quantum_bandwidth` lowers the actuator's
default band from the data — the encoder's quantum is the log's smallest position step,
(or the smallest difference between two step sizes), its noise floor ``q²/12`` per sample
is white, and the band is the widest at which the
quantization noise in the filtered acceleration stays below :data:`EIV_FRACTION` of the
acceleration the log's own spectrum shows there (on a coarse encoder, fs/10 lets
enough quantization noise into the acceleration to shrink J: errors in variables,
docs/identification.md).
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
import scipy.signal

from ..dsp import (
    DEFAULT_CHUNK,
    RowStore,
    align_current,
    central_derivatives,
    chunk_ranges,
    zero_phase_lowpass_chunks,
)
from ..dsp.chunked import MIN_CHUNK
from ..dsp.quantum import MIN_ROWS, encoder_quantum, position_spectrum
from ..errors import IdentificationError
from ..io import Log, LogSource
from ..io.delay import shift_window, shifted
from ..plant.linear import modes
from ..plant.parameters import Plant
from ..records import Record

__all__ = ["MotorSignals", "motor_signals", "motor_signal_chunks", "default_bandwidth",
           "quantum_bandwidth", "EIV_FRACTION", "ALLOWANCE_BAND", "allowance_note"]

#: The identifications' standard errors include how much each estimate moves when the band
#: is lowered to this fraction of itself (a bias the sandwich of the residuals cannot see:
#: friction at the reversals, the encoder's quantum and a delay enter as far as the band
#: lets them).
ALLOWANCE_BAND = 1.0 / math.sqrt(2.0)


def allowance_note(band: float, refused: Exception | None = None) -> str:
    """What an identification's standard errors hold of the band's allowance, for its notes.

    Parameters
    ----------
    band : float
        The lowered band [rad/s].
    refused : Exception, optional
        Why the fit at the lowered band was refused (the intervals then lack the allowance).

    Returns
    -------
    str
    """
    if refused is not None:
        return (f"standard errors without the band's allowance: the fit at {band:.4g} rad/s "
                f"was refused ({refused})")
    return (f"standard errors with the band's allowance: the sandwich's and the change of "
            f"each estimate with the band lowered to {ALLOWANCE_BAND:.3g}x ({band:.4g} rad/s), "
            f"added in quadrature (the friction at reversals, the encoder's quantum and a "
            f"delay bias the fit by what the band lets through)")

#: The quantization noise's share of the filtered acceleration's variance allowed by
#: :func:`quantum_bandwidth` (the errors-in-variables bias of J it leaves).
EIV_FRACTION = 0.002
#: Rows of a long log that :func:`quantum_bandwidth` reads (its spectrum's estimate).
QUANTUM_ROWS = 1 << 18


def default_bandwidth(fs: float, *, plant: Plant | None = None,
                      current: np.ndarray | None = None) -> float:
    """Identification low-pass [rad/s]: ``2π fs/10``; for a chain at most twice the top
    resonance, and — given the log's ``current`` — at most 2.5× the frequency below which
    99.9 % of the current's energy lies (trend removed, Hann window against leakage; the
    white noise floor of a closed loop holds some 0.01 %).

    The last bound is for the output-error chain fit (:mod:`.model`) on rigid-mode logs:
    their content ends below the first resonance, and a low-pass far above it lets
    through the encoder's quantization noise, which the fit takes as motor motion and
    which biases the damping. The ``paper``/``corrected`` fits do not use it: with their
    high-pass and double integral, such low corners widen the spread over seeds (the
    figures are in CHANGELOG.md).

    Parameters
    ----------
    fs : float
        Sampling rate [Hz].
    plant : Plant, optional
        Its resonances cap the band.
    current : ndarray, shape (N,), optional
        The log's current; its content caps the band.

    Returns
    -------
    float
        [rad/s].
    """
    w = 2.0 * math.pi * fs / 10.0
    if plant is not None and plant.chain is not None:
        w = min(w, 2.0 * float(modes(plant).omega[-1]))
    if current is not None and current.size > 16:
        x = scipy.signal.detrend(np.asarray(current, dtype=float))
        spec = np.abs(np.fft.rfft(x * np.hanning(x.size))) ** 2
        total = spec.sum()
        if total > 0:
            freq = 2.0 * math.pi * np.fft.rfftfreq(x.size, 1.0 / fs)
            above = 1.0 - np.cumsum(spec) / total
            w_content = float(freq[np.searchsorted(-above, -1e-3)])
            w = min(w, max(2.5 * w_content, 2.0 * math.pi * fs / 500.0))
    return w


def quantum_bandwidth(position: np.ndarray, dt: float, limit: float
                      ) -> tuple[float, float]:
    """The widest band up to ``limit`` at which the encoder's quantization noise stays
    below :data:`EIV_FRACTION` of the filtered acceleration (module notes).

    Parameters
    ----------
    position : ndarray, shape (N,)
        The motor's encoder [rad or m].
    dt : float
        Sample interval [s].
    limit : float
        The band it may not exceed [rad/s].

    Returns
    -------
    band : float
        [rad/s]; ``limit`` when the encoder is fine enough (or exact).
    quantum : float
        The log's quantum: its smallest position step, or the smallest difference between
        two step sizes (0: none found).
    """
    if position.size < MIN_ROWS:
        return limit, 0.0
    spectrum = position_spectrum(position, dt)
    quantum = encoder_quantum(position, dt, spectrum=spectrum)
    if quantum == 0.0:  # none, or an exact encoder whose smallest step is motion
        return limit, 0.0
    f, s_pos = spectrum
    omega = 2 * math.pi * f
    floor = 2.0 * dt * quantum**2 / 12.0  # one-sided density of q²/12 white per sample
    # central differences: |2 sin(ω dt / 2) / dt|⁴ (ω⁴ at low frequency)
    weight = (2 * np.sin(omega * dt / 2) / dt) ** 4
    signal = np.maximum(s_pos - floor, 0.0) * weight
    noise = floor * weight
    best = 2 * math.pi / (500 * dt)  # never below fs/500 (default_bandwidth's floor)
    for band in np.geomspace(best, limit, 60):
        gain = 1.0 / (1.0 + (omega / band) ** 8)  # the zero-phase order-4 Butterworth
        if (noise * gain).sum() <= EIV_FRACTION * (signal * gain).sum():
            best = float(band)
    return min(best, limit), quantum


@dataclass(frozen=True)
class MotorSignals(Record):
    """Filtered, aligned motor signals (time on axis 0, edges already dropped).

    Attributes
    ----------
    time : ndarray, shape (M,)
        [s].
    current : ndarray, shape (M,)
        Aligned, filtered current [A].
    position, velocity, acceleration : ndarray, shape (M,)
        [rad], [rad/s], [rad/s²].
    friction_sign : ndarray, shape (M,)
        ``sign(θ̇_m)`` of the encoder's own differences (:func:`_moving`) passed through
        the same low-pass as the current (parallel filtering: every term of the torque
        equation sees the same filter, so the Coulomb jump in the filtered current meets a
        regressor smoothed alike).
    moving_positive : ndarray, shape (M,)
        The indicator ``θ̇_m > 0`` through the same low-pass (the regressor of a
        direction-dependent Coulomb friction; ``friction_sign − moving_positive`` is the
        filtered ``−[θ̇_m < 0]``).
    dt : float
        Sample interval [s].
    bandwidth : float
        Low-pass cut-off used [rad/s].
    first : int
        Index in the original log of the first kept sample.
    """

    time: np.ndarray
    current: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    friction_sign: np.ndarray
    moving_positive: np.ndarray
    dt: float
    bandwidth: float
    first: int

    @property
    def n_samples(self) -> int:
        return int(self.time.size)


def _edge(n: int, dt: float, bandwidth: float, edge: int | None) -> int:
    """Samples dropped at each end, after checking that enough remain."""
    if edge is None:
        edge = max(50, int(math.ceil(20.0 / (bandwidth * dt))))
    if n - 2 * edge < 10 * max(1, int(math.ceil(2 * math.pi / (bandwidth * dt)))):
        raise IdentificationError(
            f"log: {n} samples are too few for a {bandwidth:.4g} rad/s band ({edge} samples are "
            f"dropped at each end); record a longer log or raise the band"
        )
    return edge


def motor_signals(log: Log, bandwidth: float, *, order: int = 4,
                  edge: int | None = None, encoder: str = "position") -> MotorSignals:
    """Filter, differentiate and align a log's motor signals (see the module notes).

    Parameters
    ----------
    log : Log
        Time, current, position (and velocity, when logged); its ``current_timing``
        decides the alignment: ``held`` aligns the current to the central differences,
        ``sampled`` leaves it as logged.
    bandwidth : float
        Zero-phase low-pass cut-off [rad/s].
    order : int, optional
        Butterworth order (default 4).
    edge : int, optional
        Samples dropped at each end; default ``max(50, 20 / (bandwidth·dt))``.
    encoder : str, optional
        The position column differentiated: ``position`` (the motor's encoder, or its
        logged velocity) or a chain encoder ``position_j``, whose motion the signals then
        are (the output-error fit anchored at it; the velocity column is the motor's, so
        it is not used).

    Returns
    -------
    MotorSignals

    Raises
    ------
    IdentificationError
        If the log is too short for the band (fewer than ten periods of the cut-off would
        remain after the edges are dropped).
    """
    return next(motor_signal_chunks(log, bandwidth, order=order, edge=edge,
                                    chunk=max(log.n_samples, MIN_CHUNK), encoder=encoder))


#: Rows of the stores read at a time when the motor signals' columns are filled.
READ_ROWS = 1 << 16
#: Rows of the encoder its quantum is read from (:func:`_moving`).
STEP_ROWS = 1 << 16


def _moving(raw: np.ndarray, filtered: np.ndarray, logged: bool, dt: float, step: float
            ) -> np.ndarray:
    """The motor's motion whose sign is the friction's: the encoder's own central
    differences (or the logged velocity), not the filtered velocity. A light motor's
    velocity reverses and sticks faster than the band follows, and the filtered velocity's
    sign would then put the full Coulomb torque where the motor stood. A zero difference
    is a standstill (sign 0: the friction's mean over ``±F_c``) unless the filtered speed
    is at least ``step`` (one quantum per two samples), when the encoder must have counted
    and the zero is its quantization: then the filtered velocity's sign."""
    moving = raw[:, 2] if logged else central_derivatives(raw[:, 1], dt)[0]
    counted = (moving == 0.0) & (np.abs(filtered) >= step) if step > 0 else False
    return np.where(counted, filtered, moving)


def motor_signal_chunks(log: LogSource, bandwidth: float, *, order: int = 4,
                        edge: int | None = None, chunk: int = DEFAULT_CHUNK,
                        encoder: str = "position", late: float = 0.0
                        ) -> Iterator[MotorSignals]:
    """:func:`motor_signals` in consecutive chunks of at most ``chunk`` kept samples, for
    logs longer than memory (a :class:`flexsense.io.SpooledLog`): the zero-phase filters
    run over the log in chunks (:func:`flexsense.dsp.zero_phase_lowpass_chunks`) and their
    outputs wait on temporary row stores; the chunks joined equal :func:`motor_signals`
    to rounding.

    Parameters
    ----------
    log : Log or SpooledLog
    bandwidth : float
        Zero-phase low-pass cut-off [rad/s].
    order : int, optional
        Butterworth order (default 4).
    edge : int, optional
        Samples dropped at each end (default as :func:`motor_signals`).
    chunk : int, optional
        Rows per chunk.
    encoder : str, optional
        As :func:`motor_signals`.
    late : float, optional
        The current taken this many samples later, chunk by chunk as
        :func:`flexsense.io.delay.delayed` shifts a log in memory.

    Yields
    ------
    MotorSignals
        Each over consecutive rows; ``first`` is its first row in the log.

    Raises
    ------
    IdentificationError
        As :func:`motor_signals`, before the first chunk.
    """
    n, dt = log.n_samples, log.dt
    motor = encoder == "position"

    def position(part: Log) -> np.ndarray:
        if motor:
            return part.motor_position("the motor-side identification (actuator, chain)")
        return part.sensors[encoder]

    position(log[0:2])
    edge = _edge(n, dt, bandwidth, edge)
    head = position(log[0:min(n, STEP_ROWS)])
    step = encoder_quantum(head, dt) / (2.0 * dt) if head.size >= MIN_ROWS else 0.0
    held = log.current_timing == "held"
    vel = motor and log.has_velocity

    def inputs(a: int, b: int) -> np.ndarray:
        lo = max(a - 1, 0)  # the aligned current of row a needs row a − 1
        if late:  # one read: the rows the shift needs too
            w0, w1 = shift_window(n, lo, b, late)
            wide = log[w0:w1]
            part = wide[lo - w0:b - w0]
            current = shifted(wide.current, late)[lo - w0:b - w0]
        else:
            part = log[lo:b]
            current = part.current
        cols = [align_current(current) if held else current, position(part)]
        if vel and part.velocity is not None:
            cols.append(part.velocity)
        return np.column_stack(cols)[a - lo:]

    with (RowStore.for_rows(n, 2 + vel) as filt,
          RowStore.for_rows(n, 4) as motion,
          RowStore.for_rows(n, 2) as sign):
        zero_phase_lowpass_chunks(inputs, n, filt.write, bandwidth, dt, order=order, chunk=chunk)
        for a, b in chunk_ranges(n, chunk):
            lo, hi = max(a - 1, 0), min(b + 1, n)  # one row of context for the differences
            f = filt.read(lo, hi)
            if vel:
                w = f[:, 2]
                acc = central_derivatives(w, dt)[0]
            else:
                w, acc = central_derivatives(f[:, 1], dt)
            own = slice(a - lo, b - lo)
            moving = _moving(inputs(lo, hi), w, vel, dt, step)[own]
            motion.write(a, np.column_stack([w[own], acc[own], np.sign(moving), moving > 0]))
        zero_phase_lowpass_chunks(lambda a, b: motion.read(a, b)[:, 2:], n, sign.write,
                                  bandwidth, dt, order=order, chunk=chunk)
        for a, b in chunk_ranges(n - edge, chunk, start=edge):
            # the columns filled a few rows of the stores at a time: reading a long log's
            # whole range at once held every store's rows beside the columns (at 10 M rows,
            # 0.7 GB more at the model fit's peak)
            out = np.empty((6, b - a))
            for c0, c1 in chunk_ranges(b, READ_ROWS, start=a):
                f, m, g = filt.read(c0, c1), motion.read(c0, c1), sign.read(c0, c1)
                out[:, c0 - a:c1 - a] = (f[:, 0], f[:, 1], m[:, 0], m[:, 1], g[:, 0], g[:, 1])
            yield MotorSignals(time=log[a:b].time, current=out[0], position=out[1],
                               velocity=out[2], acceleration=out[3], friction_sign=out[4],
                               moving_positive=out[5], dt=dt, bandwidth=float(bandwidth),
                               first=a)
