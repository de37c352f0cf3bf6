"""Basic excitation signals: multisine, chirp, PRBS.

All return the current at the sample instants ``t_k = k/fs`` (held over each interval by
the rig), shape (N,) with ``N = round(duration·fs)``, scaled so that ``max |i| =
amplitude`` [A]. Frequencies are angular, in rad/s, like every frequency in flexsense.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.optimize
import scipy.signal

from ..errors import DesignError

__all__ = ["n_samples", "harmonics_in_band", "multisine", "multisine_lines", "crest_factor",
           "lp_crest_phases", "chirp", "prbs"]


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
    """Number of samples of a signal of ``duration`` [s] at ``fs`` [Hz].

    Parameters
    ----------
    duration : float
        [s], > 0.
    fs : float
        Sampling rate [Hz], > 0.

    Returns
    -------
    int
        ``round(duration·fs)``.
    """
    return int(round(duration * fs))


def harmonics_in_band(duration: float, fs: float, band: tuple[float, float],
                      *, n_periods: int = 1) -> np.ndarray:
    """Harmonic numbers k of the period ``duration / n_periods`` with ω_k in ``band``.

    ω_k = 2π k n_periods / duration; the DC term (k = 0) is never included.

    Parameters
    ----------
    duration : float
        [s].
    fs : float
        Sampling rate [Hz].
    band : (float, float)
        [rad/s].
    n_periods : int, optional
        Periods in the signal (default 1).

    Returns
    -------
    ndarray of int
    """
    period = n_samples(duration, fs) / fs / n_periods
    w0 = 2.0 * math.pi / period
    k = np.arange(max(1, math.ceil(band[0] / w0 - 1e-9)), math.floor(band[1] / w0 + 1e-9) + 1)
    return k[k * w0 < math.pi * fs]


def crest_factor(x: np.ndarray) -> float:
    """Peak over RMS of ``x`` (mean included), taken on ``x`` scaled by its peak.

    Parameters
    ----------
    x : ndarray, shape (N,)

    Returns
    -------
    float
        NaN for a signal of zeros.
    """
    x = np.asarray(x, dtype=float)
    peak = float(np.max(np.abs(x)))
    if not peak > 0:  # a zero signal: no crest to speak of
        return math.nan
    return float(1.0 / np.sqrt(np.mean((x / peak) ** 2)))  # scaled: x² overflows past 1e154


#: The largest n × m grid summed directly by :func:`multisine_lines` (32 MB of float64);
#: larger signals are built from one period's inverse FFT.
DIRECT_SUM_ELEMENTS = 1 << 22


def multisine_lines(n: int, fs: float, period_samples: int, harmonics: np.ndarray,
                    *, amplitudes: np.ndarray | None = None, phases: np.ndarray | str = "schroeder",
                    iterations: int = 60) -> np.ndarray:
    """Sum of cosines at harmonics k of a period of ``period_samples`` samples.

    Parameters
    ----------
    n : int
        Number of samples.
    fs : float
        [Hz].
    period_samples : int
        Period P of the signal in samples; harmonic k has angular frequency
        ``2π k fs / P``.
    harmonics : ndarray of int, shape (m,)
    amplitudes : ndarray, shape (m,), optional
        Relative amplitudes (flat by default).
    phases : ndarray or {"schroeder", "min-crest"}
        ``schroeder``: ``φ_k = −π k(k−1)/m``; ``min-crest``: Schroeder phases refined by
        clipping and restoring the spectrum (keeps the lines and their amplitudes exactly,
        lowers the crest factor).
    iterations : int, optional
        Rounds of the ``min-crest`` refinement (default 60).

    Returns
    -------
    ndarray, shape (n,)
        Unscaled signal (scale it to the peak you want).
    """
    k = np.asarray(harmonics, dtype=int)
    amp = np.ones(k.size) if amplitudes is None else np.asarray(amplitudes, dtype=float)
    if isinstance(phases, str):
        m = np.arange(1, k.size + 1)
        ph = -math.pi * m * (m - 1) / k.size
    else:
        ph = np.asarray(phases, dtype=float)
    if isinstance(phases, str) and phases == "min-crest":
        ph = _min_crest_phases(period_samples, k, amp, ph, iterations)
    p = int(period_samples)
    if n * k.size > DIRECT_SUM_ELEMENTS and k.min() >= 0 and k.max() <= p // 2:
        # one period by the inverse FFT, repeated: memory and time linear in n (the sum of
        # cosines over an n × m grid grows with the square of the duration: 6 GB at 150 s).
        # Equal to the sum to 5e-13 of the peak; below the limit the sum is kept, because
        # the D-optimal design's IPOPT path follows its last digits (the demo's design, and
        # its identified friction with it, would move).
        spec = np.zeros(p // 2 + 1, dtype=complex)
        np.add.at(spec, k, amp * np.exp(1j * ph))
        weight = np.full(spec.size, p / 2.0)
        weight[0] = p  # the mean, and the Nyquist line when p is even, appear once
        if p % 2 == 0:
            weight[-1] = p
        period = np.fft.irfft(spec * weight, p)
        return np.resize(period, n) if n else np.zeros(0)
    t = np.arange(n)
    return np.asarray((amp * np.cos(2 * math.pi * np.outer(t, k) / period_samples + ph)).sum(axis=1))


def _min_crest_phases(p: int, k: np.ndarray, amp: np.ndarray, ph: np.ndarray,
                      iterations: int) -> np.ndarray:
    """Clip-and-restore iterations over one period (lines and amplitudes unchanged)."""
    spec = np.zeros(p // 2 + 1, dtype=complex)
    best, best_cf = ph, math.inf
    for _ in range(iterations):
        spec[:] = 0
        spec[k] = amp * np.exp(1j * ph)
        x = np.fft.irfft(spec, p)
        cf = np.max(np.abs(x)) / np.sqrt(np.mean(x**2))
        if cf < best_cf:
            best, best_cf = ph, cf
        limit = 0.85 * np.max(np.abs(x))
        ph = np.angle(np.fft.rfft(np.clip(x, -limit, limit))[k])
    return best


def lp_crest_phases(p: int, k: np.ndarray, amp: np.ndarray, ph: np.ndarray,
                    powers: tuple[int, ...] = (8, 16, 32), iterations: int = 30) -> np.ndarray:
    """Phases that lower the crest factor by minimising ``‖x‖_q / ‖x‖_2`` for rising q
    (L-BFGS with the exact gradient through two FFTs; Guillaume's L_p method).

    Clip-and-restore (:func:`_min_crest_phases`) converges slowly on sparse, log-spaced
    lines; this is much faster there (docs/excitation.md has the figures). The
    lines and amplitudes are unchanged; the best phases seen (including ``ph``) are
    returned.

    Parameters
    ----------
    p : int
        Samples per period.
    k : ndarray of int, shape (m,)
        Harmonic numbers of the lines.
    amp : ndarray, shape (m,)
        Their amplitudes (kept).
    ph : ndarray, shape (m,)
        Starting phases [rad].
    powers : tuple of int, optional
        The rising norms q (default 8, 16, 32).
    iterations : int, optional
        L-BFGS iterations per norm (default 30).

    Returns
    -------
    ndarray, shape (m,)
        Phases [rad].
    """
    a = np.asarray(amp, dtype=float)
    a = a / math.sqrt(2.0 * float(np.sum(a**2)))  # unit RMS: keeps x**q finite
    spec = np.zeros(p // 2 + 1, dtype=complex)

    def signal(phi: np.ndarray) -> np.ndarray:
        spec[:] = 0
        spec[k] = a * np.exp(1j * phi)
        return np.fft.irfft(spec, p, norm="forward")

    def objective(phi: np.ndarray, q: int) -> tuple[float, np.ndarray]:
        x = signal(phi)
        xq1 = x ** (q - 1)
        s = float(xq1 @ x)
        # d x_t / d φ_k = 2 Re(i a_k e^{iφ_k} e^{iω_k t}); Σ_t x^{q−1} e^{iω_k t} = conj(rfft)
        back = np.conj(np.fft.rfft(xq1)[k])
        grad = 2.0 * q * np.real(1j * a * np.exp(1j * phi) * back)
        return math.log(s) / q, grad / (q * s)

    def crest(phi: np.ndarray) -> float:
        x = signal(phi)
        return float(np.max(np.abs(x)) / np.sqrt(np.mean(x**2)))

    best, best_cf = np.asarray(ph, dtype=float), crest(np.asarray(ph, dtype=float))
    phi = best.copy()
    for q in powers:
        phi = scipy.optimize.minimize(objective, phi, args=(q,), jac=True, method="L-BFGS-B",
                                      options={"maxiter": iterations}).x
        c = crest(phi)
        if c < best_cf:
            best, best_cf = phi, c
    return best


def multisine(duration: float, fs: float, amplitude: float, band: tuple[float, float],
              *, n_periods: int = 1, phases: str = "schroeder",
              exclude: tuple[tuple[float, float], ...] = ()) -> np.ndarray:
    """Flat-spectrum multisine over ``band`` [rad/s], peak ``amplitude``.

    The signal is periodic with period ``duration / n_periods``, so an FFT over whole
    periods has no leakage. ``phases``: ``schroeder`` (``φ_k = −π k(k−1)/K``) or
    ``min-crest`` (refined by clip-and-restore). Harmonics inside any of the ``exclude``
    bands (rad/s) are left out: the signal then has exactly zero energy there (Fourier
    synthesis).

    Parameters
    ----------
    duration : float
        [s].
    fs : float
        Sampling rate [Hz].
    amplitude : float
        Peak [A].
    band : (float, float)
        Lowest and highest line [rad/s].
    n_periods : int, optional
        Periods in the signal (default 1).
    phases : {"schroeder", "min-crest"}, optional
        Schroeder phases (default) or an L_p-norm crest-factor minimisation.
    exclude : sequence of (float, float), optional
        Bands [rad/s] to leave without lines.

    Returns
    -------
    ndarray, shape (N,)
        [A], peak ``amplitude``.

    Raises
    ------
    DesignError
        If no harmonic of the period falls inside the band (outside the exclusions).
    """
    n = _check(duration, fs, amplitude, band)
    if isinstance(n_periods, bool) or not isinstance(n_periods, int) or n_periods < 1:
        raise DesignError(f"n_periods: must be an integer >= 1, found {n_periods!r}")
    if n % n_periods:
        raise DesignError(f"n_periods: {n} samples do not split into {n_periods} equal periods")
    k = harmonics_in_band(duration, fs, band, n_periods=n_periods)
    w0 = 2.0 * math.pi * fs * n_periods / n
    for lo, hi in exclude:
        k = k[(k * w0 < lo) | (k * w0 > hi)]
    if k.size == 0:
        raise DesignError(
            f"band {band[0]:g}..{band[1]:g} rad/s holds no admissible harmonic of the "
            f"{n / fs / n_periods:g} s period (spacing {w0:g} rad/s"
            + (", after leaving out the resonance bands" if exclude else "")
            + "); widen the band or lengthen the duration"
        )
    period = n // n_periods
    x = np.tile(multisine_lines(period, fs, period, k, phases=phases), n_periods)
    return np.asarray(amplitude * x / np.max(np.abs(x)))


def chirp(duration: float, fs: float, amplitude: float, band: tuple[float, float]) -> np.ndarray:
    """Logarithmic sine sweep from ``band[0]`` to ``band[1]`` rad/s (``band[0]`` > 0).

    Parameters
    ----------
    duration : float
        [s].
    fs : float
        Sampling rate [Hz].
    amplitude : float
        Peak [A].
    band : (float, float)
        Start and end frequency [rad/s].

    Returns
    -------
    ndarray, shape (N,)

    Raises
    ------
    DesignError
        A band whose low edge is not above 0.
    """
    n = _check(duration, fs, amplitude, band)
    if band[0] <= 0:
        raise DesignError(f"band: a logarithmic chirp needs a low edge > 0, found {band[0]!r}")
    t = np.arange(n) / fs
    x = scipy.signal.chirp(t, band[0] / (2 * math.pi), t[-1], band[1] / (2 * math.pi),
                           method="logarithmic", phi=-90.0)
    return np.asarray(amplitude * x)


def prbs(duration: float, fs: float, amplitude: float, band: tuple[float, float]) -> np.ndarray:
    """Maximum-length binary sequence, each bit held so that its −3 dB edge is ``band[1]``.

    A PRBS of bit rate f_b has a flat spectrum up to about 0.44 f_b; the hold is chosen
    from the upper band edge, the register length so that one period covers the duration
    (at most 2²⁰ − 1 bits).

    Parameters
    ----------
    duration : float
        [s].
    fs : float
        Sampling rate [Hz].
    amplitude : float
        The two levels ±amplitude [A].
    band : (float, float)
        Only ``band[1]`` [rad/s] is used: it sets the bit length.

    Returns
    -------
    ndarray, shape (N,)
    """
    n = _check(duration, fs, amplitude, band)
    f_hi = band[1] / (2.0 * math.pi)
    hold = max(1, int(round(0.44 * fs / f_hi)))
    bits = max(4, min(20, math.ceil(math.log2(n / hold + 1))))
    seq = scipy.signal.max_len_seq(bits)[0].astype(float) * 2.0 - 1.0
    x = np.repeat(seq, hold)
    reps = -(-n // x.size)
    return np.asarray(amplitude * np.tile(x, reps)[:n])
