"""Figures of merit of an excitation: resonance-band energy, flexible-mode content."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import DesignError
from ..plant.linear import mass_damping_stiffness
from ..plant.parameters import Plant, require_chain
from ..plant.simulate import Measurement, PositionLoop, simulate
from ..records import Record

__all__ = ["band_energy_db", "FlexibleContent", "flexible_content"]


def band_energy_db(x: np.ndarray, fs: float, center: float, *, width: float = 0.1) -> float:
    """Energy of ``x`` within ``center (1 ± width)`` [rad/s] relative to all its energy [dB].

    From the periodogram of the whole signal (mean removed); ``-inf`` when there is none.

    Parameters
    ----------
    x : ndarray, shape (N,)
        The signal (mean removed before the spectrum is taken).
    fs : float
        Sampling rate [Hz].
    center : float
        Centre of the band [rad/s].
    width : float, optional
        Relative half-width (default 0.1, ±10 %).

    Returns
    -------
    float
        10·log10 of the energy fraction [dB] (−inf for no energy in the band).
    """
    x = np.asarray(x, dtype=float) - np.mean(x)
    spec = np.abs(np.fft.rfft(x)) ** 2
    w = 2 * math.pi * np.fft.rfftfreq(x.size, 1.0 / fs)
    inside = spec[(w >= center * (1 - width)) & (w <= center * (1 + width))].sum()
    frac = inside / spec.sum()
    return 10 * math.log10(frac) if frac > 0 else -math.inf


@dataclass(frozen=True)
class FlexibleContent(Record):
    """Deflection of the chain beyond its quasi-static (rigid-body) prediction.

    Attributes
    ----------
    to_rigid : float
        RMS of that flexible deflection relative to the RMS of the rigid motion (the
        centre-of-inertia angle, linear trend removed).
    to_quasi_static : float
        The same relative to the RMS of the quasi-static deflection itself (a much more
        demanding figure: the twist a rigid-mode identification measures).

    Attributes
    ----------
    to_rigid : float
        RMS flexible deflection over RMS rigid-body displacement.
    to_quasi_static : float
        RMS flexible deflection over RMS quasi-static deflection ``d·a`` (1 means the
        flexible modes move as much as the rigid-body acceleration bends the chain).
    """

    to_rigid: float
    to_quasi_static: float


def flexible_content(plant: Plant, current: np.ndarray, fs: float,
                     *, loop: PositionLoop | None = None, skip: float = 1.0) -> FlexibleContent:
    """Simulate ``current`` on ``plant`` (exact data) and measure its flexible content.

    The quasi-static deflection under rigid acceleration a is ``d·a``, with d solving
    ``K d = J_tot e_0 − M 1`` (torque on the motor, inertial loads on every mass) and
    ``Σ J_i d_i = 0``; the flexible deflection is what the masses do beyond ``θ_r + d·a``.

    Parameters
    ----------
    plant : Plant
        With a chain.
    current : ndarray, shape (N,)
        The excitation current [A].
    fs : float
        Sampling rate [Hz].
    loop : PositionLoop, optional
        Run it under this position loop (default open loop).
    skip : float, optional
        Start-up time left out of the figures [s] (default 1).

    Returns
    -------
    FlexibleContent
    """
    require_chain(plant, "the flexible-content metric", error=DesignError)
    res = simulate(plant, current, fs, loop=loop, measurement=Measurement.exact())
    m, _, k = mass_damping_stiffness(plant)
    j = np.diag(m)
    jt = j.sum()
    rhs = -j.copy()
    rhs[0] += jt
    aug = np.vstack([k, j])
    d = np.linalg.lstsq(aug, np.concatenate([rhs, [0.0]]), rcond=None)[0]
    theta_r = res.theta @ j / jt
    omega_r = res.omega @ j / jt
    acc_r = np.gradient(omega_r, 1.0 / fs)
    qs = np.outer(acc_r, d)
    flex = res.theta - theta_r[:, None] - qs
    first = int(skip * fs)
    sl = slice(first, res.time.size - 1)
    t = res.time[sl]
    rigid = theta_r[sl] - np.polyval(np.polyfit(t, theta_r[sl], 1), t)
    return FlexibleContent(to_rigid=_rms(flex[sl]) / _rms(rigid),
                           to_quasi_static=_rms(flex[sl]) / _rms(qs[sl]))


def _rms(v: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(v))))
