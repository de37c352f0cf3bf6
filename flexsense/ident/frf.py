"""The measured frequency response of a log, with coherence, and the plant's over it: the
Bode plot a drive engineer looks at first (``flexsense frf``).

From the motor's input (current, or torque) to the motor's position (or a chain sensor), by
Welch averaging of Hann-windowed, linearly detrended segments (half overlap): ``H1 = S_uy /
S_uu`` with the coherence ``|S_uy|² / (S_uu S_yy)``; for a position, taken on its first
difference and divided by the difference's ``1 − e^{−jωT}`` (a drifting position — a
parabola under a constant current — leaks through a segment's linear detrend; its
difference does not).
In a closed loop the input is correlated with the
measurement noise through the controller, which biases ``H1``; given a reference (the
excitation the loop tracked, or the feed-forward current, independent of the noise) the
estimate is ``S_ry / S_ru`` instead (the indirect method: unbiased in closed loop), and the
coherence that of the position with the reference.

The resonances are the peaks of ``|H| ω²`` (the rigid body's 1/ω² removed) where the
coherence is high, each refined by a parabola through the log-magnitude of its three
bins; the anti-resonances are the dips between them.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.signal

from ..dsp.differentiators import central_derivatives, zero_phase_lowpass
from ..errors import ConfigError, DataError
from ..plant.linear import (
    discretize_state_space,
    held_response,
    output_matrix,
    shaft_torque_row,
    state_matrices,
)
from ..plant.parameters import Plant
from ..records import Record

__all__ = ["FrequencyResponse", "frequency_response", "model_response", "agreement",
           "friction_current", "weighted_median", "magnitude_scatter", "spectral_lines", "MIN_SEGMENT",
           "MAX_SEGMENT"]

#: Shortest averaging segment [samples]; a log must hold two of them.
MIN_SEGMENT = 256
#: The longest averaging segment: beyond it a longer log averages more segments instead of
#: resolving finer (2^15 samples: 0.03 Hz at 1 kHz; a 1 M-sample log's 2^17 gave 65,000
#: bins, and the frequency-response start of the model fit spent 2.3 s on them).
MAX_SEGMENT = 2 ** 15
#: Coherence above which a peak counts as a resonance, and how far (in natural log of the
#: magnitude: a factor e) it must stand out of its surroundings.
PEAK_COHERENCE = 0.9
PROMINENCE = 1.0
#: A bin is excited when the input's spectral density is at least this fraction of its top.
EXCITED_FRACTION = 1e-3
#: Bins of a sine's main lobe in a Hann-windowed periodogram (:func:`spectral_lines`).
LINE_BINS = 4


@dataclass(frozen=True)
class FrequencyResponse(Record):
    """A measured frequency response.

    Attributes
    ----------
    frequency : ndarray, shape (F,)
        [rad/s], the zero frequency left out.
    response : ndarray of complex, shape (F,)
        [rad per A], or [rad per N·m] for a torque input.
    coherence : ndarray, shape (F,)
        In [0, 1].
    n_averages : int
        Segments averaged.
    segment : int
        Samples per segment.
    method : {"H1", "reference"}
    excited : ndarray of bool, shape (F,)
        Bins where the input (or the reference) has content: at least
        :data:`EXCITED_FRACTION` of its largest spectral density. Elsewhere a closed loop's
        current follows the position through the controller, and the response is the
        controller's, not the plant's, however coherent.
    resonances, anti_resonances : tuple of float
        [rad/s], from the peaks and dips of ``|H| ω²`` over the excited bins whose
        coherence exceeds :data:`PEAK_COHERENCE`.
    """

    frequency: np.ndarray = field(repr=False)
    response: np.ndarray = field(repr=False)
    coherence: np.ndarray = field(repr=False)
    excited: np.ndarray = field(repr=False)
    n_averages: int
    segment: int
    method: str
    resonances: tuple[float, ...] = ()
    anti_resonances: tuple[float, ...] = ()


def _extrema(freq: np.ndarray, level: np.ndarray, good: np.ndarray, sign: float
             ) -> tuple[float, ...]:
    """Peaks (sign +1) or dips (−1) of ``level`` (log-magnitude) that stand out by at least
    :data:`PROMINENCE` where ``good``, refined by a parabola through their three bins."""
    x = np.where(good, sign * level, -np.inf if sign > 0 else np.inf)
    x = np.where(np.isfinite(x), x, np.nanmin(sign * level[good]) if good.any() else 0.0)
    peaks, _ = scipy.signal.find_peaks(x, prominence=PROMINENCE)
    out = []
    for i in peaks:
        if 0 < i < x.size - 1 and good[i]:
            a, b, c = x[i - 1], x[i], x[i + 1]
            curve = a - 2 * b + c
            shift = 0.5 * (a - c) / curve if curve != 0 else 0.0
            out.append(float(freq[i] + shift * (freq[i + 1] - freq[i])))
    return tuple(out)


def frequency_response(u: np.ndarray, y: np.ndarray, fs: float, *,
                       reference: np.ndarray | None = None,
                       segment: int | None = None, drifts: bool = True,
                       excited_by: np.ndarray | None = None) -> FrequencyResponse:
    """Welch estimate of the response from ``u`` to ``y`` (module notes).

    Parameters
    ----------
    u : ndarray, shape (N,)
        The input (motor current [A] or torque [N·m]).
    y : ndarray, shape (N,)
        The output (motor position [rad]).
    fs : float
        Sampling rate [Hz].
    reference : ndarray, shape (N,), optional
        A signal the loop tracked, independent of the noise: the indirect estimate.
    segment : int, optional
        Samples per averaging segment (default: the largest power of two with at least 8
        segments, at least :data:`MIN_SEGMENT`, at most :data:`MAX_SEGMENT`).
    drifts : bool, optional
        The output drifts, as a position does (default): its first difference is averaged
        (module notes). False for an output with a flat spectrum, such as a torque.
    excited_by : ndarray, shape (N,), optional
        The signal whose spectrum says which bins are excited (default the input, or the
        reference): the current that was commanded, where ``u`` is what the plant's linear
        part saw of it.

    Returns
    -------
    FrequencyResponse

    Raises
    ------
    DataError
        A log shorter than two segments, arrays of different lengths, or an input with no
        content.

    Examples
    --------
    >>> import numpy as np
    >>> from flexsense.ident.frf import frequency_response
    >>> rng = np.random.default_rng(0)
    >>> u = rng.standard_normal(20000)
    >>> frf = frequency_response(u, 2.0 * u, 1000.0, drifts=False)
    >>> bool(np.allclose(np.abs(frf.response), 2.0) and frf.coherence.min() > 0.99)
    True
    """
    u, y = np.asarray(u, dtype=float), np.asarray(y, dtype=float)
    if u.shape != y.shape or u.ndim != 1:
        raise DataError(f"frequency response: expected input and output of one shape (N,), "
                        f"found {u.shape} and {y.shape}")
    n = u.size
    if segment is None:
        segment = max(MIN_SEGMENT, min(MAX_SEGMENT,
                                       2 ** int(math.floor(math.log2(max(n // 8, 1))))))
    if n < 2 * segment:
        raise DataError(f"frequency response: the log has {n} samples, expected at least "
                        f"{2 * segment} (two averaging segments of {segment}); record a "
                        f"longer log")
    opts = dict(fs=fs, window="hann", nperseg=segment, noverlap=segment // 2,
                detrend="linear")
    src = u if reference is None else np.asarray(reference, dtype=float)
    if src.shape != u.shape:
        raise DataError(f"frequency response: the reference has shape {src.shape}, the log "
                        f"{u.shape}")
    # a drifting output (a position: a parabola under a constant current) would leak
    # through a segment's linear detrend; its difference is a ramp, which does not, and the
    # response of y is that of Δy over 1 − e^{−jωT}. A flat-spectrum output is not
    # differenced: its difference's high-frequency power would leak into the low bins.
    src, u, dy = (src[1:], u[1:], np.diff(y)) if drifts else (src, u, y)
    f, s_ss = _averaged(scipy.signal.welch, (src,), opts)
    _, s_yy = _averaged(scipy.signal.welch, (dy,), opts)
    _, s_sy = _averaged(scipy.signal.csd, (src, dy), opts)
    if not np.any(s_ss[1:] > 0):
        raise DataError("frequency response: the input has no content; excite the motor")
    if reference is None:
        h = s_sy / s_ss
    else:
        _, s_su = _averaged(scipy.signal.csd, (src, u), opts)
        h = s_sy / s_su
    with np.errstate(divide="ignore", invalid="ignore"):
        coh = np.where(s_ss * s_yy > 0, np.abs(s_sy) ** 2 / (s_ss * s_yy), 0.0)
    freq = 2 * math.pi * f[1:]
    h, coh = h[1:], np.clip(coh[1:], 0.0, 1.0)
    if drifts:
        h = h / (1.0 - np.exp(-2j * math.pi * f[1:] / fs))
    if excited_by is not None:
        _, s_ss = _averaged(scipy.signal.welch, (np.asarray(excited_by, dtype=float)[1:]
                                                 if drifts else excited_by,), opts)
    excited = s_ss[1:] >= EXCITED_FRACTION * s_ss[1:].max()
    level = np.log(np.maximum(np.abs(h) * freq**2, 1e-300))
    good = (coh > PEAK_COHERENCE) & excited
    return FrequencyResponse(freq, h, coh, excited, _averages(n, segment), segment,
                             "H1" if reference is None else "reference",
                             _extrema(freq, level, good, 1.0), _extrema(freq, level, good, -1.0))


def _averages(n: int, segment: int) -> int:
    """Segments of ``segment`` samples, half-overlapping, in ``n`` samples."""
    return 1 + (n - segment) // (segment - segment // 2)


#: Welch segments averaged per call (a long log's spectra are averaged over chunks of
#: this many segments, so that no whole-log segment matrix is held).
SEGMENTS_PER_CALL = 64


def _averaged(spectrum: Callable[..., tuple[np.ndarray, np.ndarray]],
              signals: tuple[np.ndarray, ...], opts: dict[str, Any]
              ) -> tuple[np.ndarray, np.ndarray]:
    """``scipy.signal.welch`` or ``csd`` of ``signals``, its segments taken
    :data:`SEGMENTS_PER_CALL` at a time and their means combined by count: the same
    segments, the same average (one call for a log of fewer segments)."""
    segment, step = opts["nperseg"], opts["nperseg"] - opts["noverlap"]
    n = signals[0].size
    total = 1 + (n - segment) // step
    if total <= SEGMENTS_PER_CALL:
        return spectrum(*signals, **opts)
    sums = []
    for first in range(0, total, SEGMENTS_PER_CALL):
        count = min(SEGMENTS_PER_CALL, total - first)
        lo, hi = first * step, first * step + (count - 1) * step + segment
        freq, part = spectrum(*(x[lo:hi] for x in signals), **opts)
        sums.append(part * count)
    return freq, np.sum(sums, axis=0) / total


def spectral_lines(u: np.ndarray) -> int:
    """How many frequencies a signal excites independently: the runs of its Hann-windowed
    periodogram (trend removed, at the log's whole resolution) at least
    :data:`EXCITED_FRACTION` of its top, a run counting once per :data:`LINE_BINS` bins.

    Each line gives a linear model two equations (a magnitude and a phase): a single sine
    counts 1, a square wave's harmonics 17 (20 s at 1 kHz), a 1–300 rad/s multisine over
    200.

    Parameters
    ----------
    u : ndarray, shape (N,)

    Returns
    -------
    int
        0 for a constant signal.

    Examples
    --------
    >>> import numpy as np
    >>> from flexsense.ident.frf import spectral_lines
    >>> t = np.arange(10000) / 1000.0
    >>> spectral_lines(np.sin(2 * np.pi * 3 * t)), spectral_lines(np.sign(np.sin(np.pi * t))) > 5
    (1, True)
    """
    x = scipy.signal.detrend(np.asarray(u, dtype=float))
    x *= np.hanning(x.size)  # in place: a long log's copies add up
    power = np.abs(np.fft.rfft(x))[1:] ** 2
    top = float(power.max()) if power.size else 0.0
    if not top > 0:
        return 0
    on = np.concatenate([[0], (power >= EXCITED_FRACTION * top).astype(int), [0]])
    edges = np.flatnonzero(np.diff(on))
    widths = edges[1::2] - edges[::2]
    return int(np.sum(np.maximum(1, widths // LINE_BINS)))


def model_response(plant: Plant, frequency: np.ndarray, dt: float | None = None, *,
                   output: str = "position") -> np.ndarray:
    """The plant's response from the motor's input (current; a torque for a plant with
    k_t = 1) to an output, at ``frequency`` [rad/s]: continuous, or — given ``dt`` — of
    the input held over each sample (zero-order hold, as a drive applies it: half a sample
    of delay is 8.6° at 300 rad/s and 1 kHz).

    Parameters
    ----------
    plant : Plant
    frequency : ndarray, shape (F,)
        [rad/s], > 0.
    dt : float, optional
        Sample interval [s] of a held input.
    output : str, optional
        ``position`` (the motor's; default), ``position_j`` (chain mass j) or
        ``shaft_torque_j`` (spring j).

    Returns
    -------
    ndarray of complex, shape (F,)

    Raises
    ------
    ConfigError
        An output the plant does not have.
    """
    a, b = state_matrices(plant)
    c = _output_row(plant, output)
    b0 = b[:, 0]
    if dt is not None:
        a, bd = discretize_state_space(a, b[:, :1], dt)
        b0 = bd[:, 0]
        points = np.exp(1j * np.asarray(frequency) * dt)
    else:
        points = 1j * np.asarray(frequency)
    eye = np.eye(a.shape[0])
    return np.array([c @ np.linalg.solve(z * eye - a, b0) for z in points])


def _output_row(plant: Plant, output: str) -> np.ndarray:
    """The row of the plant's state that is ``output`` (:func:`model_response`)."""
    size = 2 * plant.n_dof
    kind, _, index = output.rpartition("_")
    n = plant.n_masses
    if output == "position":
        c = output_matrix(plant)[0]
    elif kind == "position" and index.isdigit() and 1 <= int(index) <= n:
        c = np.zeros(size)
        c[int(index)] = 1.0
    elif kind == "shaft_torque" and index.isdigit():
        c = shaft_torque_row(plant, int(index))
    else:
        raise ConfigError(f"output: expected position, position_j or shaft_torque_j with j "
                          f"in 1..{n}, found {output!r}")
    return np.asarray(c)


def weighted_median(values: np.ndarray, weights: np.ndarray) -> float:
    """The median of ``values`` with ``weights`` (the value at half the total weight).

    Parameters
    ----------
    values, weights : ndarray, shape (F,)
        ``weights`` > 0.

    Returns
    -------
    float
    """
    order = np.argsort(values)
    cum = np.cumsum(np.asarray(weights)[order])
    return float(np.asarray(values)[order][np.searchsorted(cum, 0.5 * cum[-1])])


def agreement(plant: Plant, current: np.ndarray, position: np.ndarray, dt: float, *,
              held: bool = True, output: str = "position",
              motor_position: np.ndarray | None = None) -> float | None:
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

    Returns
    -------
    float or None
        None when the log is too short for two segments or fewer than
        :data:`MIN_AGREEMENT_BINS` bins qualify at any segment tried (a median of one bin
        is that bin's leakage).
    """
    motor = position if output == "position" and motor_position is None else motor_position
    seen = current if motor is None else current - friction_current(plant, motor, dt)
    found = _resolved_response(seen, position, current, dt)
    if found is None:
        return None
    frf, good, lengthened = found
    a, b = state_matrices(plant)
    ad, bd = discretize_state_space(a, b[:, :1], dt)
    simulated = held_response(ad, bd, _output_row(plant, output), seen)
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
    return weighted_median(error, 1.0 / freq)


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
                       dt: float) -> tuple[FrequencyResponse, np.ndarray, bool] | None:
    """The log's response, its excited, coherent bins and whether its segments were
    lengthened: the default segment or, where that leaves fewer than
    :data:`MIN_AGREEMENT_BINS` (an excitation below the default's first bins), the
    shortest longer one that does not, while at least :data:`MIN_AGREEMENT_AVERAGES`
    segments are averaged; None when none does."""
    segment: int | None = None
    while True:
        try:
            frf = frequency_response(seen, position, 1.0 / dt, excited_by=current,
                                     segment=segment)
        except DataError:
            return None
        good = frf.excited & (frf.coherence > PEAK_COHERENCE)
        if good.sum() >= MIN_AGREEMENT_BINS:
            return frf, good, segment is not None
        segment = 2 * frf.segment
        if _averages(seen.size, segment) < MIN_AGREEMENT_AVERAGES or segment > MAX_SEGMENT:
            return None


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
