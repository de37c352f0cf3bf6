"""Rigid-mode inputs: three ways to keep the energy out of the resonance bands.

``fourier``
    A multisine whose harmonics inside any band are simply absent (zero energy there,
    exactly, for a periodic signal analysed over whole periods).
``notch``
    A multisine over the whole requested band, filtered by a bank of band-stop
    Butterworth sections (scipy sos), one per resonance band, run forward and backward
    (zero phase, twice the attenuation). Recorded: the bank's Q = centre/width per band.
``ZV``, ``ZVD``, ``EI``
    Input shaping: the multisine convolved (circularly: it is periodic) with impulse sequences that cancel the
    residual vibration of every free (current-driven) mode, at its damped frequency and
    damping ratio from the model; ZVD and EI (5 % vibration tolerance) are more robust to
    frequency error than ZV. Recorded: the combined impulses (time [s], weight).

Every design returns the signal (peak = ``amplitude`` [A]) and a frozen
:class:`ExcitationDesign`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.signal

from ..errors import DesignError
from ..plant.linear import state_matrices
from ..plant.parameters import Plant
from ..records import Record
from .bands import ResonanceBand, resonance_bands
from .metrics import band_energy_db
from .signals import crest_factor, multisine

__all__ = ["ExcitationDesign", "rigid_excitation", "shaper_impulses", "METHODS"]

METHODS = ("fourier", "notch", "ZV", "ZVD", "EI")


@dataclass(frozen=True)
class ExcitationDesign(Record):
    """What was designed, and the figures that describe it.

    Attributes
    ----------
    kind : {"rigid", "actuator", "broadband"}
    method : str
        ``fourier``, ``notch``, ``ZV``, ``ZVD``, ``EI``, ``multisine`` or ``optimal``.
    duration, fs, amplitude : float
        [s], [Hz], peak current [A].
    band : tuple of float
        Requested frequency band [rad/s].
    bands : tuple of ResonanceBand
        Bands kept free of energy (empty for broadband).
    notch_q : tuple of float
        Q of each band-stop section (``notch`` only).
    impulses : tuple of (float, float)
        Shaper impulses, time [s] and weight (shapers only).
    crest_factor : float
    resonance_energy_db : mapping of float to float
        Energy fraction of the signal within ±10 % of each resonance [dB].
    predicted_std : mapping of str to float
        Predicted standard deviation of each parameter (optimal designs), and of the
        plain multisine of the same peak under ``"plain:" + name``.
    """

    kind: str
    method: str
    duration: float
    fs: float
    amplitude: float
    band: tuple[float, float]
    bands: tuple[ResonanceBand, ...] = ()
    notch_q: tuple[float, ...] = ()
    impulses: tuple[tuple[float, float], ...] = ()
    crest_factor: float = float("nan")
    resonance_energy_db: Mapping[float, float] = field(default_factory=dict)
    predicted_std: Mapping[str, float] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """The design record as JSON-ready data (the body of ``excite --json``).

        Returns
        -------
        dict
            Bands as ``[low, high]`` pairs, energies in dB (None for −inf).
        """
        def db(v: float) -> float | None:
            return None if not math.isfinite(v) else float(v)

        return {
            "kind": self.kind, "method": self.method, "duration": self.duration, "fs": self.fs,
            "amplitude": self.amplitude, "band": list(self.band),
            "resonance_bands": [{"low": b.low, "high": b.high, "resonances": list(b.centers)}
                                for b in self.bands],
            "notch_q": list(self.notch_q), "impulses": [list(i) for i in self.impulses],
            "crest_factor": self.crest_factor,
            "resonance_energy_db": {f"{w:.6g}": db(v) for w, v in self.resonance_energy_db.items()},
            "predicted_std": dict(self.predicted_std),
        }


def _free_modes(plant: Plant) -> list[tuple[float, float]]:
    """(damped frequency [rad/s], damping ratio) of every flexible free mode."""
    a, _ = state_matrices(plant)
    lam = np.linalg.eigvals(a)
    lam = lam[lam.imag > 1e-9]
    out = []
    for pole in sorted(lam, key=lambda z: abs(z)):
        wn = abs(pole)
        out.append((float(pole.imag), float(-pole.real / wn)))
    return out


def shaper_impulses(kind: str, omega_d: float, zeta: float) -> list[tuple[float, float]]:
    """Impulses (time [s], weight) of a ZV, ZVD or EI shaper for one mode.

    Parameters
    ----------
    kind : {"ZV", "ZVD", "EI"}
    omega_d : float
        Damped natural frequency of the mode [rad/s].
    zeta : float
        Its damping ratio.

    Returns
    -------
    list of (float, float)
        Impulse times [s] and weights (the weights sum to 1).

    Raises
    ------
    DesignError
        An unknown shaper kind.
    """
    k = math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2))
    half = math.pi / omega_d
    if kind == "ZV":
        return [(0.0, 1 / (1 + k)), (half, k / (1 + k))]
    if kind == "ZVD":
        d = (1 + k) ** 2
        return [(0.0, 1 / d), (half, 2 * k / d), (2 * half, k * k / d)]
    if kind == "EI":
        v = 0.05
        return [(0.0, (1 + v) / 4), (half, (1 - v) / 2), (2 * half, (1 + v) / 4)]
    raise DesignError(f"shaper: expected ZV, ZVD or EI, found {kind!r}")


def _convolve_shapers(a: list[tuple[float, float]], b: list[tuple[float, float]]
                      ) -> list[tuple[float, float]]:
    return [(ta + tb, wa * wb) for ta, wa in a for tb, wb in b]


def _apply_impulses(x: np.ndarray, impulses: Sequence[tuple[float, float]], fs: float
                    ) -> np.ndarray:
    """y(t) = Σ w_j x(t − t_j), circularly (the multisine is periodic over the record),
    fractional delays by linear interpolation."""
    y = np.zeros_like(x)
    for t_j, w in impulses:
        d = t_j * fs
        i0 = int(math.floor(d))
        f = d - i0
        y += w * ((1 - f) * np.roll(x, i0) + f * np.roll(x, i0 + 1))
    return y


def rigid_excitation(plant: Plant, duration: float, fs: float, amplitude: float,
                     *, band: tuple[float, float] | None = None, method: str = "fourier",
                     uncertainty: Mapping[str, float] | None = None,
                     n_periods: int = 1) -> tuple[np.ndarray, ExcitationDesign]:
    """A current that excites the rigid mode and leaves the flexible modes alone.

    Parameters
    ----------
    plant : Plant
    duration, fs, amplitude : float
        [s], [Hz], peak current [A].
    band : (float, float), optional
        Frequencies to excite [rad/s]; default from the lowest harmonic of the period to
        half the low edge of the first resonance band.
    method : {"fourier", "notch", "ZV", "ZVD", "EI"}
    uncertainty : mapping, optional
        See :func:`.bands.resonance_bands` (default ±20 % on the stiffness).
    n_periods : int
        Periods of the multisine in the duration.

    Returns
    -------
    current : ndarray, shape (N,)
        [A], peak ``amplitude``.
    design : ExcitationDesign
        Method, bands avoided and the energy left within ±10 % of each resonance.

    Raises
    ------
    DesignError
        Unknown method, or a band that leaves no admissible harmonic.
    """
    if method not in METHODS:
        raise DesignError(f"method: expected one of {', '.join(METHODS)}, found {method!r}")
    bands = resonance_bands(plant, uncertainty=uncertainty)
    if band is None:
        band = (2 * math.pi * n_periods / duration, 0.5 * bands[0].low)
        if band[0] >= band[1]:
            raise DesignError(
                f"duration: {duration:g} s is too short: no admissible harmonic, as its lowest "
                f"({band[0]:.3g} rad/s) is above the rigid band's top ({band[1]:.3g} rad/s, half "
                f"the first resonance band); lengthen the duration to at least "
                f"{2 * math.pi * n_periods / band[1]:.3g} s")
    exclude = tuple((b.low, b.high) for b in bands)
    notch_q: tuple[float, ...] = ()
    impulses: tuple[tuple[float, float], ...] = ()
    if method == "fourier":
        x = multisine(duration, fs, amplitude, band, n_periods=n_periods, exclude=exclude)
    else:
        base = multisine(duration, fs, amplitude, band, n_periods=n_periods)
        if method == "notch":
            sos = np.vstack([scipy.signal.butter(2, [b.low / (math.pi * fs), min(b.high / (math.pi * fs), 0.99)],
                                                 btype="bandstop", output="sos") for b in bands])
            x = scipy.signal.sosfiltfilt(sos, base)
            notch_q = tuple(0.5 * (b.low + b.high) / (b.high - b.low) for b in bands)
        else:
            imp = [(0.0, 1.0)]
            for wd, zeta in _free_modes(plant):
                imp = _convolve_shapers(imp, shaper_impulses(method, wd, zeta))
            impulses = tuple((float(t), float(w)) for t, w in imp)
            x = _apply_impulses(base, impulses, fs)
        x = amplitude * x / np.max(np.abs(x))
    centers = sorted({c for b in bands for c in b.centers})
    design = ExcitationDesign(
        kind="rigid", method=method, duration=float(duration), fs=float(fs),
        amplitude=float(amplitude), band=(float(band[0]), float(band[1])), bands=bands,
        notch_q=notch_q, impulses=impulses, crest_factor=crest_factor(x),
        resonance_energy_db={c: band_energy_db(x, fs, c) for c in centers})
    return x, design
