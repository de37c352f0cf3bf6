"""Broadband excitation: a minimum-crest multisine through every resonance of the chain,
the input of the output-error chain fit (``identify chain --method model``)."""

from __future__ import annotations

import math

import numpy as np

from ..plant.parameters import Plant
from .bands import resonance_bands
from .shaping import ExcitationDesign
from .signals import crest_factor, multisine

__all__ = ["broadband_excitation", "broadband_band"]

#: Highest line as a fraction of the Nyquist frequency (anti-aliasing margin).
NYQUIST_FRACTION = 0.8
#: Highest line as a multiple of the model's top resonance.
TOP_RESONANCE_FACTOR = 2.0
#: Top of the band [rad/s] for a plant without a chain (a bare actuator).
ACTUATOR_TOP = 50.0
#: Lowest line [rad/s] (also at least one period over the duration).
LOWEST_LINE = 1.0


def broadband_band(plant: Plant, duration: float, fs: float) -> tuple[float, float]:
    """The band [rad/s] of :func:`broadband_excitation`.

    Parameters
    ----------
    plant : Plant
        Its resonances (free and clamped) set the top of the band.
    duration : float
        [s]; the lowest line is at least one period over it.
    fs : float
        Sampling rate [Hz].

    Returns
    -------
    (low, high) : tuple of float
        From ``max(1, 2π/duration)`` to ``min(2 × top resonance, 0.8 π fs)`` rad/s
        (top 50 rad/s for a plant without a chain).
    """
    nyquist = NYQUIST_FRACTION * math.pi * fs
    if plant.chain is None:
        top = ACTUATOR_TOP
    else:
        top = max(c for b in resonance_bands(plant) for c in b.centers)
    return (max(LOWEST_LINE, 2 * math.pi / duration), min(TOP_RESONANCE_FACTOR * top, nyquist))


def broadband_excitation(plant: Plant, duration: float, fs: float, amplitude: float
                         ) -> tuple[np.ndarray, ExcitationDesign]:
    """A minimum-crest multisine over :func:`broadband_band` with the given peak.

    Parameters
    ----------
    plant : Plant
    duration : float
        [s].
    fs : float
        Sampling rate [Hz].
    amplitude : float
        Peak current [A].

    Returns
    -------
    current : ndarray, shape (N,)
        [A], held over each sample.
    design : ExcitationDesign
        ``kind="broadband"``, ``method="multisine"``, the band and the crest factor.

    Examples
    --------
    >>> from flexsense import broadband_excitation, preset
    >>> x, design = broadband_excitation(preset("table1"), 10.0, 1000.0, 0.3)
    >>> x.shape, round(float(abs(x).max()), 6)
    ((10000,), 0.3)
    """
    band = broadband_band(plant, duration, fs)
    x = multisine(duration, fs, amplitude, band, phases="min-crest")
    return x, ExcitationDesign(kind="broadband", method="multisine", duration=duration, fs=fs,
                               amplitude=amplitude, band=band, crest_factor=crest_factor(x))
