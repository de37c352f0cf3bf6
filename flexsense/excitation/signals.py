"""Basic excitation signals: multisine, chirp, PRBS.

All return the current at the sample instants ``t_k = k/fs`` (held over each interval by
the rig), shape (N,) with ``N = round(duration·fs)``, scaled so that ``max |i| =
amplitude`` [A]. Frequencies are angular, in rad/s, like every frequency in flexsense.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.signal

from ..errors import DesignError

__all__ = ["n_samples", "harmonics_in_band", "multisine", "chirp", "prbs"]


def _check(duration: float, fs: float, amplitude: float, band: tuple[float, float]) -> int:
    for name, v in (("duration", duration), ("fs", fs), ("amplitude", amplitude)):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and v > 0):
            raise DesignError(f"{name}: must be a finite number > 0, found {v!r}")
    lo, hi = band
    if not (0 <= lo < hi and math.isfinite(hi)):
        raise DesignError(f"band: expected 0 <= low < high (rad/s), found {band!r}")
    nyq = math.pi * fs
    if hi > nyq:
        raise DesignError(
            f"band: upper edge {hi:g} rad/s is above the Nyquist frequency {nyq:g} rad/s "
            f"of fs = {fs:g} Hz; lower it or raise fs"
        )
    return n_samples(duration, fs)


def n_samples(duration: float, fs: float) -> int:
    """Number of samples of a signal of ``duration`` [s] at ``fs`` [Hz]."""
    return int(round(duration * fs))


def harmonics_in_band(duration: float, fs: float, band: tuple[float, float],
                      n_periods: int = 1) -> np.ndarray:
    """Harmonic numbers k of the period ``duration / n_periods`` with ω_k in ``band``.

    ω_k = 2π k n_periods / duration; the DC term (k = 0) is never included.
    """
    period = n_samples(duration, fs) / fs / n_periods
    w0 = 2.0 * math.pi / period
    k = np.arange(max(1, math.ceil(band[0] / w0 - 1e-9)), math.floor(band[1] / w0 + 1e-9) + 1)
    return k[k * w0 < math.pi * fs]


def multisine(duration: float, fs: float, amplitude: float, band: tuple[float, float],
              n_periods: int = 1) -> np.ndarray:
    """Flat-spectrum multisine with Schroeder phases over ``band`` [rad/s].

    The signal is periodic with period ``duration / n_periods``, so an FFT over whole
    periods has no leakage; Schroeder's phases ``φ_k = −π k(k−1)/K`` keep the crest
    factor low.

    Raises
    ------
    DesignError
        If no harmonic of the period falls inside the band.
    """
    n = _check(duration, fs, amplitude, band)
    if isinstance(n_periods, bool) or not isinstance(n_periods, int) or n_periods < 1:
        raise DesignError(f"n_periods: must be an integer >= 1, found {n_periods!r}")
    k = harmonics_in_band(duration, fs, band, n_periods)
    if k.size == 0:
        w0 = 2.0 * math.pi * fs * n_periods / n
        raise DesignError(
            f"band {band[0]:g}..{band[1]:g} rad/s holds no harmonic of the "
            f"{n / fs / n_periods:g} s period (spacing {w0:g} rad/s); widen the band or "
            f"lengthen the duration"
        )
    t = np.arange(n) / fs
    w0 = 2.0 * math.pi * n_periods / (n / fs)
    m = np.arange(1, k.size + 1)
    phase = -math.pi * m * (m - 1) / k.size
    x = np.cos(np.outer(t, k * w0) + phase).sum(axis=1)
    return amplitude * x / np.max(np.abs(x))


def chirp(duration: float, fs: float, amplitude: float, band: tuple[float, float]) -> np.ndarray:
    """Logarithmic sine sweep from ``band[0]`` to ``band[1]`` rad/s (``band[0]`` > 0)."""
    n = _check(duration, fs, amplitude, band)
    if band[0] <= 0:
        raise DesignError(f"band: a logarithmic chirp needs a low edge > 0, found {band[0]!r}")
    t = np.arange(n) / fs
    x = scipy.signal.chirp(t, band[0] / (2 * math.pi), t[-1], band[1] / (2 * math.pi),
                           method="logarithmic", phi=-90.0)
    return amplitude * x


def prbs(duration: float, fs: float, amplitude: float, band: tuple[float, float]) -> np.ndarray:
    """Maximum-length binary sequence, each bit held so that its −3 dB edge is ``band[1]``.

    A PRBS of bit rate f_b has a flat spectrum up to about 0.44 f_b; the hold is chosen
    from the upper band edge, the register length so that one period covers the duration
    (at most 2²⁰ − 1 bits).
    """
    n = _check(duration, fs, amplitude, band)
    f_hi = band[1] / (2.0 * math.pi)
    hold = max(1, int(round(0.44 * fs / f_hi)))
    bits = max(4, min(20, math.ceil(math.log2(n / hold + 1))))
    seq = scipy.signal.max_len_seq(bits)[0].astype(float) * 2.0 - 1.0
    x = np.repeat(seq, hold)
    reps = -(-n // x.size)
    return amplitude * np.tile(x, reps)[:n]
