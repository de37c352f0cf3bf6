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

from ..errors import ConfigError, DataError
from ..plant.linear import (
    discretize_state_space,
    output_matrix,
    shaft_torque_row,
    state_matrices,
)
from ..plant.parameters import Plant
from ..records import Record

__all__ = ["FrequencyResponse", "frequency_response", "model_response", "output_row",
           "segment_count", "weighted_median", "spectral_lines", "MIN_SEGMENT", "MAX_SEGMENT"]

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
    return FrequencyResponse(freq, h, coh, excited, segment_count(n, segment), segment,
                             "H1" if reference is None else "reference",
                             _extrema(freq, level, good, 1.0), _extrema(freq, level, good, -1.0))


def segment_count(n: int, segment: int) -> int:
    """Segments of ``segment`` samples, half-overlapping, in ``n`` samples.

    Parameters
    ----------
    n, segment : int

    Returns
    -------
    int
    """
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
    c = output_row(plant, output)
    b0 = b[:, 0]
    if dt is not None:
        a, bd = discretize_state_space(a, b[:, :1], dt)
        b0 = bd[:, 0]
        points = np.exp(1j * np.asarray(frequency) * dt)
    else:
        points = 1j * np.asarray(frequency)
    eye = np.eye(a.shape[0])
    return np.array([c @ np.linalg.solve(z * eye - a, b0) for z in points])


def output_row(plant: Plant, output: str) -> np.ndarray:
    """The row of the plant's state that is ``output``.

    Parameters
    ----------
    plant : Plant
    output : str
        As :func:`model_response` takes it.

    Returns
    -------
    ndarray, shape (2 n_dof,)

    Raises
    ------
    ConfigError
        An output the plant does not have.
    """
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
