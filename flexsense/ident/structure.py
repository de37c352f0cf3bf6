"""A starting chain from the log alone (``flexsense init``): how many masses, where the
springs are and how stiff, read off the motor's measured frequency response.

1. The motor's response (:func:`.frf.frequency_response`) over its excited, coherent bins
   (those the chain's response fit uses, the sample hold divided out) is fitted by
   rational models of 1 to ``max_masses − 1`` springs (:func:`.rational.fit_rational`):
   each gives the free chain's resonances and the anti-resonances (the chain's modes with
   the motor clamped), the heavily damped modes a peak-picker misses included. A
   resonance and an anti-resonance within :data:`CANCEL` of each other cancel (the model's
   spare order, or two modes the log cannot tell apart) and are dropped.
2. The number of springs is that of the simplest model whose information criterion
   (BIC) lies within :data:`BIC_MARGIN` of the least — "very strong" evidence on the
   Kass–Raftery scale is needed for a spring more — among those whose frequencies
   interlace, as a chain's must.
3. The undamped chain with exactly those frequencies and the actuator's J_m
   (:func:`flexsense.plant.inverse_modes.chain_from_modes`), damped
   stiffness-proportionally at the modes' median ratio, starts the fit of every inertia,
   spring and damper to the response (:func:`.frf_fit.fit_frequency_response`). Where that
   fit does not converge, the inverse problem's chain is written and said so.

The rational model's gains far above and far below the modes are ``1/J_m`` and
``1/J_total``; the first is compared with the actuator's, a check of the log against it.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError, IdentificationError
from ..io import LogSource
from ..plant import modes
from ..plant.inverse_modes import chain_from_modes
from ..plant.parameters import Chain, Plant
from ..records import Record
from .frf import FrequencyResponse, frequency_response
from .frf_fit import FrequencyFit, fit_bins, fit_frequency_response
from .rational import RationalFit, fit_rational

__all__ = ["Structure", "initial_plant", "FREE_IN_INIT", "MAX_MASSES", "BIC_MARGIN", "CANCEL"]

#: The families the response fit frees, per spring or mass.
FREE_IN_INIT = ("inertias", "stiffness", "damping")
#: The most masses ``initial_plant`` tries by default.
MAX_MASSES = 6
#: A spring more is taken only where it lowers the BIC by more than this.
BIC_MARGIN = 10.0
#: A resonance and an anti-resonance closer than this share cancel: a model's spare order
#: puts its pair nearly on top of each other, while the pair of a weak mode the log does
#: show can come out only a few percent apart.
CANCEL = 0.01


@dataclass(frozen=True)
class Structure(Record):
    """A chain read off the log's response.

    Attributes
    ----------
    plant : Plant
        The actuator given, and the chain found.
    resonances, anti_resonances : tuple of float
        The frequencies the chosen rational model shows [rad/s] (the inverse problem's).
    inverse : Chain
        The chain with exactly those frequencies (the response fit's start).
    fit : FrequencyFit or None
        The response fit (None where it raised).
    rational : dict of int to float
        Each rational model's BIC, by springs.
    motor_inertia_ratio : float
        The log's J_m (the rational model's gain far above the modes) over the actuator's.
    modes_free, modes_clamped : tuple of float
        The written plant's natural frequencies, free and with the motor clamped [rad/s].
    notes : tuple of str
        Where each value came from.
    """

    plant: Plant
    resonances: tuple[float, ...]
    anti_resonances: tuple[float, ...]
    inverse: Chain
    fit: FrequencyFit | None
    rational: dict[int, float]
    motor_inertia_ratio: float
    modes_free: tuple[float, ...]
    modes_clamped: tuple[float, ...]
    notes: tuple[str, ...]


def _bins(frf: FrequencyResponse, plant: Plant, dt: float, held: bool
          ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The response fit's bins (:func:`.frf_fit.fit_bins`): frequency, ``s² H / k_t`` and
    each bin's weight (its coherence's, every octave alike)."""
    w, h, coh = fit_bins(frf, dt, held)
    weight = coh / (1 - coh) * np.gradient(w) / w if w.size > 1 else coh
    return w, -(w**2) * h / plant.actuator.torque_constant, weight


def _chain_modes(fit: RationalFit, band: tuple[float, float]
                 ) -> tuple[list[float], list[float]] | None:
    """A rational model's resonances and anti-resonances with the cancelling pairs
    dropped, or None where they do not interlace as a chain's do or one lies outside the
    fitted band (the log does not show it)."""
    res = [w for w in fit.resonances if math.isfinite(w)]
    anti = [w for w in fit.anti_resonances if math.isfinite(w)]
    if len(res) != len(fit.resonances) or len(anti) != len(fit.anti_resonances):
        return None
    for w in list(res):
        near = [a for a in anti if abs(a - w) <= CANCEL * w]
        if near:
            res.remove(w)
            anti.remove(near[0])
    if not res or len(res) != len(anti) or not all(band[0] <= x <= band[1] for x in res + anti):
        return None
    order = [x for pair in zip(anti, res) for x in pair]
    return (res, anti) if all(b > a for a, b in zip(order, order[1:])) else None


def _choose(fits: dict[int, RationalFit], masses: int | None, band: tuple[float, float]
            ) -> tuple[list[float], list[float], RationalFit]:
    """The chain's frequencies: the simplest model within :data:`BIC_MARGIN` of the least
    BIC (or of ``masses``), among those that make a chain in the band."""
    chains = {n: (m, fits[n]) for n in fits if (m := _chain_modes(fits[n], band)) is not None}
    if not chains:
        raise IdentificationError(
            f"init: no rational model of the motor's response has resonances and "
            f"anti-resonances that interlace as a chain's within its band ({band[0]:.4g}–"
            f"{band[1]:.4g} rad/s): the log shows no resonance; excite the chain's modes "
            f"(flexsense frf)")
    least = min(f.bic for _, f in chains.values())
    by_springs: dict[int, tuple[tuple[list[float], list[float]], RationalFit]] = {}
    for m, f in chains.values():  # each count of springs by its best model
        if len(m[0]) not in by_springs or f.bic < by_springs[len(m[0])][1].bic:
            by_springs[len(m[0])] = (m, f)
    if masses is None:
        springs = min(k for k, (_, f) in by_springs.items() if f.bic <= least + BIC_MARGIN)
    else:
        springs = masses - 1
        fewer = [f.bic for k, (_, f) in by_springs.items() if k < springs]
        if springs not in by_springs or (fewer and by_springs[springs][1].bic
                                         > min(fewer) - BIC_MARGIN):
            raise IdentificationError(
                f"init: the log does not resolve {masses} masses (no model of "
                f"{springs} springs fits the motor's response better than fewer do); "
                f"resolved: {', '.join(str(k + 1) for k in sorted(by_springs))} masses")
    (res, anti), fit = by_springs[springs]
    return res, anti, fit


def initial_plant(plant: Plant, log: LogSource, *, masses: int | None = None,
                  max_masses: int = MAX_MASSES) -> Structure:
    """The chain the log's motor response shows, beyond the actuator of ``plant`` (module
    notes).

    Parameters
    ----------
    plant : Plant
        Its actuator (its inertia sets the chain's scale; for a torque input give k_t = 1);
        a chain it has is ignored.
    log : Log or SpooledLog
        A broadband log with the motor's encoder (read into memory).
    masses : int, optional
        The chain's masses, the motor included (default: the simplest the log supports,
        from 2 to ``max_masses``).
    max_masses : int, optional
        The most masses tried (default :data:`MAX_MASSES`).

    Returns
    -------
    Structure

    Raises
    ------
    IdentificationError
        No model whose frequencies make a chain, or ``masses`` more than the log resolves.
    ConfigError
        ``masses`` or ``max_masses`` below 2.
    """
    for name, value in (("masses", masses), ("max_masses", max_masses)):
        if value is not None and value < 2:
            raise ConfigError(f"{name}: expected at least 2 (the motor and one mass), "
                              f"found {value}")
    full = log[0:log.n_samples]
    frf = frequency_response(np.asarray(full.current, dtype=float),
                             full.motor_position("flexsense init"), full.fs)
    held = full.current_timing == "held"
    w, g, weight = _bins(frf, plant, full.dt, held)
    most = max(max_masses, masses or 2)
    fits = {}
    for n in range(1, most):
        try:
            fits[n] = fit_rational(w, g, weight, n)
        except IdentificationError:
            break
    if not fits:
        raise IdentificationError(f"init: {w.size} excited, coherent bins in the motor's "
                                  f"response; record a longer or broader log")
    res, anti, chosen = _choose(fits, masses, (float(w.min()), float(w.max())))
    inertias, stiffness = chain_from_modes(plant.actuator.inertia, res, anti)
    zetas = [z for z in chosen.damping_ratios if math.isfinite(z) and z > 0]
    beta = float(np.median([2 * z / r for z, r in zip(zetas, chosen.resonances)])) if zetas \
        else 0.0
    inverse = Chain(inertias, stiffness, tuple(beta * k for k in stiffness))
    fit = _fitted(dataclasses.replace(plant, chain=inverse), frf, full.dt, held)
    written = fit.plant if fit is not None and fit.is_usable else \
        dataclasses.replace(plant, chain=inverse)
    ratio = 1.0 / (chosen.high_gain * plant.actuator.inertia)
    return Structure(written, tuple(res), tuple(anti), inverse, fit,
                     {n: f.bic for n, f in fits.items()}, ratio,
                     tuple(float(x) for x in modes(written).omega),
                     tuple(float(x) for x in modes(written, boundary="clamped").omega),
                     _notes(frf, w, fits, res, anti, beta, fit, ratio))


def _fitted(start: Plant, frf: FrequencyResponse, dt: float, held: bool
            ) -> FrequencyFit | None:
    """The response fit of every inertia, spring and damper from ``start``, or None where
    the fit refuses."""
    try:
        return fit_frequency_response(start, {"position": frf}, dt, held=held,
                                      free=FREE_IN_INIT, per_spring=True)
    except IdentificationError:
        return None


def _notes(frf: FrequencyResponse, w: np.ndarray, fits: dict[int, RationalFit],
           res: list[float], anti: list[float], beta: float, fit: FrequencyFit | None,
           ratio: float) -> tuple[str, ...]:
    """Where each value of the written chain came from."""
    out = [f"the motor's response over {w.size} excited, coherent bins, "
           f"{w.min():.4g}–{w.max():.4g} rad/s ({frf.n_averages} averages)",
           "rational models by springs, BIC: " + ", ".join(
               f"{n}: {f.bic:.1f}" for n, f in sorted(fits.items()))
           + f" (the simplest within {BIC_MARGIN:g} of the least, whose frequencies make a "
           f"chain, kept)",
           f"{len(res) + 1} masses: resonances " + ", ".join(f"{x:.4g}" for x in res)
           + " and anti-resonances " + ", ".join(f"{x:.4g}" for x in anti) + " rad/s",
           f"inertias and stiffnesses: the undamped chain with exactly those frequencies "
           f"and the actuator's J_m; damping c = {beta:.3g} s x k (the modes' median ratio)",
           f"the log's J_m (the response far above the modes) is {ratio:.3g}x the "
           f"actuator's"]
    if fit is not None and fit.is_usable:
        out.append(f"then every inertia, spring and damper fitted to the response "
                   f"({fit.n_bins} bins): median magnitude error "
                   f"{100 * fit.magnitude_error:.2g} %")
    else:
        out.append(f"the response fit did not converge "
                   f"({'refused' if fit is None else fit.status}): the inverse problem's "
                   f"chain is written")
    return tuple(out)
