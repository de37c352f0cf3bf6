"""Rigid-motion estimate (the paper's eq. 33).

``θ̂(t) = (1/Σ J_i) ∬ τ̂_ref + c_1 t + c_2``: under an excitation that leaves the flexible
modes alone, the whole chain moves as one body driven by the reflected torque. The
double integral is trapezoidal (Tustin ``dt²/4 (1+z⁻¹)²/(1−z⁻¹)²``), from rest at the
first sample; ``c_1`` [rad/s] and ``c_2`` [rad] are the integration constants, which the
chain identification estimates (docs/conventions.md, "What the paper leaves out", 3). As its
point 2 explains, what this integrates to is the angle of the chain's centre of inertia.
"""

from __future__ import annotations

import numpy as np

from ..dsp import DiscreteFilter, check_sample
from ..errors import ConfigError

__all__ = ["RigidMotion"]


class RigidMotion:
    """Double integration of τ̂_ref / ΣJ with a streaming and a batch face.

    Parameters
    ----------
    total_inertia : float
        Σ J_i of the chain [kg·m²].
    dt : float
        Sample interval [s].
    c1, c2 : float
        Integration constants [rad/s], [rad].

    Raises
    ------
    ConfigError
        A total inertia that is not > 0.
    """

    def __init__(self, total_inertia: float, dt: float, c1: float = 0.0, c2: float = 0.0) -> None:
        if not total_inertia > 0:
            raise ConfigError(f"total_inertia: must be > 0, found {total_inertia!r}")
        self.dt, self.c1, self.c2 = float(dt), float(c1), float(c2)
        h = dt * dt / 4.0 / total_inertia
        # h (1 + z⁻¹)² / (1 − z⁻¹)²
        self._filter = DiscreteFilter([h, 2 * h, h], [1.0, -2.0, 1.0])
        self._k = 0

    def reset(self) -> None:
        """Return to rest: zero state, as at construction.
        """
        self._filter.reset()
        self._k = 0

    def step(self, tau_ref: float) -> float:
        """θ̂ at this sample [rad].

        Parameters
        ----------
        tau_ref : float
            τ̂_ref [N·m].

        Returns
        -------
        float
            θ̂ [rad].
        """
        check_sample(tau_ref=tau_ref)
        t = self._k * self.dt
        self._k += 1
        return self._filter.step(tau_ref) + self.c1 * t + self.c2

    def run(self, tau_ref: np.ndarray) -> np.ndarray:
        """θ̂ over an array of shape (N,) [rad].

        Parameters
        ----------
        tau_ref : ndarray, shape (N,)
            τ̂_ref [N·m].

        Returns
        -------
        ndarray, shape (N,)
            θ̂ [rad].
        """
        tau_ref = np.asarray(tau_ref, dtype=float)
        t = (self._k + np.arange(tau_ref.size)) * self.dt
        self._k += tau_ref.size
        return np.asarray(self._filter.run(tau_ref) + self.c1 * t + self.c2)
