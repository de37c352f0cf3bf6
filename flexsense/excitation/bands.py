"""Resonance bands to keep an excitation out of, from the symbolic plant model.

Each flexible mode of the plant, with the motor free (current-driven) and with it
clamped (stiff position loop), gives a band ``ω_j (1 ± margin)`` widened by the first-order
frequency change under a stated parameter uncertainty. The frequency sensitivities come
from :class:`flexsense.plant.SymbolicPlant` (algorithmic differentiation through the
eigenvalue problem): ``Δω_j = Σ_groups |Σ_{p ∈ group} ∂ω_j/∂p · p| · δ_group`` with
relative uncertainties δ per group (``stiffness``: all k_i together, ``damping``,
``inertia``: the chain's inertias). ±20 % on k moves every ω by about ±10 %.
Overlapping bands are merged.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import DesignError
from ..plant.linear import modes, parameter_names, parameter_vector
from ..plant.parameters import Plant, require_chain
from ..plant.symbolic import SymbolicPlant
from ..records import Record

__all__ = ["ResonanceBand", "resonance_bands"]

_GROUPS = {"stiffness": "k_", "damping": "c_", "inertia": "J_"}


@dataclass(frozen=True)
class ResonanceBand(Record):
    """A band [low, high] rad/s around one or more resonances (``centers``).

    Attributes
    ----------
    low, high : float
        Edges of the band [rad/s].
    centers : tuple of float
        The resonances it covers [rad/s] (bands that overlap are merged).
    """

    low: float
    high: float
    centers: tuple[float, ...]

    def contains(self, omega: np.ndarray) -> np.ndarray:
        """Whether each frequency lies in the band.

        Parameters
        ----------
        omega : ndarray
            Frequencies [rad/s].

        Returns
        -------
        ndarray of bool, same shape as ``omega``
        """
        return (omega >= self.low) & (omega <= self.high)


def resonance_bands(plant: Plant, *, uncertainty: Mapping[str, float] | None = None,
                    margin: float = 0.1) -> tuple[ResonanceBand, ...]:
    """Bands around every flexible resonance, free and clamped (see module notes).

    Parameters
    ----------
    plant : Plant
    uncertainty : mapping, optional
        Relative uncertainty per group (``stiffness``, ``damping``, ``inertia``);
        default ``{"stiffness": 0.2}``.
    margin : float
        Relative half-width before widening (0.1 = ±10 %).

    Returns
    -------
    tuple of ResonanceBand
        Sorted by frequency, overlapping bands merged.

    Raises
    ------
    DesignError
        A plant without a chain, an unknown uncertainty group, or an uncertainty or
        margin outside [0, 1).
    """
    require_chain(plant, "the resonance-band design", error=DesignError)
    unc = {"stiffness": 0.2} if uncertainty is None else dict(uncertainty)
    for key, val in unc.items():
        if key not in _GROUPS:
            raise DesignError(f"uncertainty: unknown group {key!r}; expected one of: "
                              f"{', '.join(_GROUPS)}")
        if not (isinstance(val, (int, float)) and 0 <= val < 1):
            raise DesignError(f"uncertainty[{key!r}]: expected a fraction in [0, 1), found {val!r}")
    if not 0 <= margin < 1:
        raise DesignError(f"margin: expected a fraction in [0, 1), found {margin!r}")
    sym = SymbolicPlant(plant.n_masses, None if plant.chain is None else plant.chain.gear_ratios)
    pv = parameter_vector(plant)
    names = parameter_names(plant.n_masses)
    raw = []
    for boundary in ("free", "clamped"):
        md = sym.modes(pv, modes(plant, boundary=boundary))
        for j, w in enumerate(md.omega):
            dw = 0.0
            for group, frac in unc.items():
                cols = [i for i, nm in enumerate(names) if nm.startswith(_GROUPS[group])]
                dw += abs(float(md.sensitivity[j, cols] @ pv[cols])) * frac
            raw.append((w * (1 - margin) - dw, w * (1 + margin) + dw, float(w)))
    raw.sort()
    merged: list[list[Any]] = []
    for lo, hi, c in raw:
        if merged and lo <= merged[-1][1]:
            merged[-1][1] = max(merged[-1][1], hi)
            merged[-1][2].append(c)
        else:
            merged.append([lo, hi, [c]])
    return tuple(ResonanceBand(float(max(lo, 0.0)), float(hi), tuple(float(c) for c in cs))
                 for lo, hi, cs in merged)
