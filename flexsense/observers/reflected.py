"""Reflected-torque observer (the paper's eq. 21, eq. 29 and eq. 30).

With ``J_m = J_mo + ΔJ_m`` and ``k_t = k_to + Δk_t`` the motor equation of :mod:`flexsense.plant.parameters`
gives ``τ_ref = Δk_t i_m − ΔJ_m θ̈_m − B_m θ̇_m − F_c sign(θ̇_m) − offset − d``
(eq. 21 with friction kept; eq. 29 with the identified variations). The observer (eq. 30) low-passes it with its own
``G_ref = g_ref/(s + g_ref)`` and avoids differentiating the velocity the same way::

    τ̂_ref = G_ref[Δk_t i_m − d̂ − B_m θ̇_m − F_c sign(θ̇_m) − offset] − ΔJ_m g_ref s/(s+g_ref) θ̇_m

Current and the constant offset go through exact ZOH paths; the velocity, d̂ and the
friction sign through first-order-hold paths.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..dsp import DiscreteFilter, check_gain, check_sample
from ..plant.parameters import Actuator

__all__ = ["ActuatorVariations", "ReflectedTorqueObserver"]


@dataclass(frozen=True)
class ActuatorVariations:
    """Actual actuator minus the nominal one used by the disturbance observer.

    Attributes
    ----------
    delta_inertia : float
        ΔJ_m = J_m − J_mo [kg·m²].
    delta_torque_constant : float
        Δk_t = k_t − k_to [N·m/A].
    viscous_friction : float
        B_m [N·m·s/rad].
    coulomb_friction : float
        F_c [N·m].
    offset : float
        Constant load torque [N·m].
    """

    delta_inertia: float = 0.0
    delta_torque_constant: float = 0.0
    viscous_friction: float = 0.0
    coulomb_friction: float = 0.0
    offset: float = 0.0

    @classmethod
    def between(cls, nominal: Actuator, actual: Actuator) -> ActuatorVariations:
        """The variations of ``actual`` (identified) from ``nominal``."""
        return cls(
            delta_inertia=actual.inertia - nominal.inertia,
            delta_torque_constant=actual.torque_constant - nominal.torque_constant,
            viscous_friction=actual.viscous_friction,
            coulomb_friction=actual.coulomb_friction,
            offset=actual.offset,
        )


class ReflectedTorqueObserver:
    """Reflected-torque observer with a streaming and a batch face.

    Parameters
    ----------
    variations : ActuatorVariations
    g_ref : float
        Cut-off [rad/s].
    dt : float
        Sample interval [s].
    """

    def __init__(self, variations: ActuatorVariations, g_ref: float, dt: float) -> None:
        g = check_gain("g_ref", g_ref, dt, limit=1.0)
        v = variations
        self.variations = v
        self.g_ref = g
        self._current = DiscreteFilter.from_tf([v.delta_torque_constant * g], [1.0, g], dt, "zoh")
        self._offset = DiscreteFilter.from_tf([-v.offset * g], [1.0, g], dt, "zoh")
        self._dist = DiscreteFilter.from_tf([-g], [1.0, g], dt, "foh")
        self._velocity = DiscreteFilter.from_tf(
            [-v.delta_inertia * g, -v.viscous_friction * g], [1.0, g], dt, "foh")
        self._sign = DiscreteFilter.from_tf([-v.coulomb_friction * g], [1.0, g], dt, "foh")
        self._filters = (self._current, self._offset, self._dist, self._velocity, self._sign)

    def reset(self) -> None:
        """Return to rest: zero state, as at construction.
        """
        for f in self._filters:
            f.reset()

    @property
    def order(self) -> int:
        """Total order of the discrete filters."""
        return sum(f.order for f in self._filters)

    @property
    def filters(self) -> tuple[DiscreteFilter, ...]:
        """The filters of the current, the constant 1 (the offset), d̂, θ̇_m and sign θ̇_m,
        whose outputs add up to τ̂_ref (for the C export)."""
        return self._filters

    def step(self, current: float, velocity: float, disturbance: float) -> float:
        """τ̂_ref at this sample [N·m].

        Parameters
        ----------
        current : float
            i_m [A].
        velocity : float
            θ̇_m [rad/s].
        disturbance : float
            d̂ from the disturbance observer [N·m].

        Returns
        -------
        float
            τ̂_ref [N·m].
        """
        check_sample(current=current, velocity=velocity, disturbance=disturbance)
        return (self._current.step(current) + self._offset.step(1.0)
                + self._dist.step(disturbance) + self._velocity.step(velocity)
                + self._sign.step(float(np.sign(velocity))))

    def run(self, current: np.ndarray, velocity: np.ndarray, disturbance: np.ndarray) -> np.ndarray:
        """τ̂_ref over arrays of shape (N,) [N·m].

        Parameters
        ----------
        current, velocity, disturbance : ndarray, shape (N,)

        Returns
        -------
        ndarray, shape (N,)
            τ̂_ref [N·m].
        """
        velocity = np.asarray(velocity, dtype=float)
        return np.asarray(self._current.run(current) + self._offset.run(np.ones(velocity.shape))
                          + self._dist.run(disturbance) + self._velocity.run(velocity)
                          + self._sign.run(np.sign(velocity)))
