"""Compensation function against integrator drift (the paper's Figs. 1–2).

For ``J_m θ̈ = k_t i_m`` (eq. 43) the open-loop estimate ``θ̂ = Γ ∬ i_m`` with ``Γ = k_t/J_m``
(eq. 44) drifts without bound as soon as Γ is off by ΔΓ (eq. 46) or the current carries an
offset: the double integral of almost any signal grows. Eq. 47 defines a compensation
``F(t)``, and eq. 48 subtracts it, weighted by the uncertainty factor Λ, and the paper's Fig. 2 feeds it
back around the double integration.

Our reading of Fig. 2, stated because the printed eq. 47 and eq. 48 are ambiguous: the
compensation is fed back, ``θ̂̈ = Γ i_m − 2Λ θ̂̇ − Λ² θ̂``, i.e.
``θ̂ = Γ/(s + Λ)² i_m``. With Λ = 0 (parameters known exactly) it is the plain double
integral; with Λ > 0 every bounded input gives a bounded estimate, so the error no longer
grows, at the price of a steady-state error below Λ rad/s, exactly as the paper's Fig. 1.c
shows. (Eq. 47 read literally, ``F = Λ ∬ i_m`` subtracted after the integration, only
rescales Γ and cannot stop the drift unless Λ equals the unknown ΔΓ.)

The current path is exact ZOH: the current is held over each sample.
"""

from __future__ import annotations

import math

import numpy as np

from ..dsp import DiscreteFilter, check_sample
from ..errors import ObserverDesignError

__all__ = ["CompensatedDoubleIntegrator"]


class CompensatedDoubleIntegrator:
    """``θ̂ = Γ/(s + Λ)² i`` with a streaming and a batch face.

    Parameters
    ----------
    gain : float
        Γ = k_t/J_m [rad/(s²·A)].
    uncertainty : float
        Λ [rad/s], >= 0; 0 gives the uncompensated double integral of eq. 44.
    dt : float
        Sample interval [s].

    Raises
    ------
    ObserverDesignError
        An uncertainty Λ that is not a finite number >= 0.
    """

    def __init__(self, gain: float, uncertainty: float, dt: float) -> None:
        if not (isinstance(uncertainty, (int, float)) and math.isfinite(uncertainty)
                and uncertainty >= 0):
            raise ObserverDesignError(
                f"uncertainty: Λ must be a finite number >= 0 rad/s, found {uncertainty!r}")
        lam = float(uncertainty)
        self.gain, self.uncertainty = float(gain), lam
        self._filter = DiscreteFilter.from_tf([gain], [1.0, 2 * lam, lam * lam], dt, "zoh")

    def reset(self) -> None:
        """Return to rest: zero state, as at construction.
        """
        self._filter.reset()

    def step(self, current: float) -> float:
        """θ̂ at this sample [rad] (from currents up to the previous one).

        Parameters
        ----------
        current : float
            [A], held over the interval that follows.

        Returns
        -------
        float
            θ̂ [rad].
        """
        check_sample(current=current)
        return self._filter.step(current)

    def run(self, current: np.ndarray) -> np.ndarray:
        """θ̂ over an array of shape (N,) [rad].

        Parameters
        ----------
        current : ndarray, shape (N,)
            [A].

        Returns
        -------
        ndarray, shape (N,)
            θ̂ [rad].
        """
        return self._filter.run(current)
