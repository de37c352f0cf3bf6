"""Disturbance observer on the actuator (the paper's eq. 14, eq. 15 and eq. 20; eq. 8 and
eq. 25 are the same observer on the beam and on the unloaded motor).

flexsense's sign (:mod:`flexsense.plant.parameters`): ``d = J_mo θ̈_m − k_to i_m`` (eq. 14), the torque the motor
loses to everything its nominal model does not hold: the reflected torque, friction and
the parameter variations. The observer low-passes it with ``G = g/(s + g)``:

- acceleration form (eq. 15): ``d̂ = G [J_mo θ̈_m − k_to i_m]``;
- velocity form (eq. 20, which avoids differentiating the velocity):
  ``d̂ = g J_mo θ̇_m − G [k_to i_m + g J_mo θ̇_m]``, i.e. ``J_mo g s/(s+g)`` on the
  velocity and ``−k_to G`` on the current. (The paper prints eq. 8, eq. 20 and eq. 25 with the
  opposite overall sign, ``d = k_t i − J θ̈``; the algebra is the same.)

Discretisation: the current path is exact zero-order hold (the drive holds the current
over each sample, so ``d̂[k]`` sees currents up to k−1); the velocity/acceleration path
is a first-order hold (exact for a velocity linear between samples, as it is for a
held current). The estimation error obeys eq. 18, ``d/dt d̃ + g d̃ = ξ``: a step disturbance
is tracked with time constant 1/g.
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from ..dsp import DiscreteFilter, check_gain, check_sample
from ..errors import ObserverDesignError

__all__ = ["DisturbanceObserver"]


class DisturbanceObserver:
    """Disturbance observer with a streaming and a batch face.

    Parameters
    ----------
    inertia : float
        Nominal rotor inertia J_mo [kg·m²].
    torque_constant : float
        Nominal torque constant k_to [N·m/A].
    g_dist : float
        Cut-off [rad/s].
    dt : float
        Sample interval [s].
    form : {"velocity", "acceleration"}
        Which motor signal the observer takes besides the current.

    Raises
    ------
    ObserverDesignError
        An unknown ``form``, an inertia or torque constant that is not > 0, a ``dt`` that
        is not > 0, or a cut-off too fast for ``dt``.
    """

    def __init__(self, inertia: float, torque_constant: float, g_dist: float, dt: float,
                 form: Literal["velocity", "acceleration"] = "velocity") -> None:
        g = check_gain("g_dist", g_dist, dt, limit=1.0)
        for name, value in (("inertia", inertia), ("torque_constant", torque_constant)):
            if isinstance(value, bool) or not isinstance(value, (int, float, np.integer,
                                                                 np.floating)) \
                    or not (np.isfinite(value) and value > 0):
                raise ObserverDesignError(f"{name}: expected a number > 0, found {value!r}")
        if form not in ("velocity", "acceleration"):
            raise ObserverDesignError(f"form: expected 'velocity' or 'acceleration', found {form!r}")
        self.form = form
        self.g_dist = g
        self._current = DiscreteFilter.from_tf([-torque_constant * g], [1.0, g], dt, "zoh")
        num = [inertia * g, 0.0] if form == "velocity" else [inertia * g]
        self._motion = DiscreteFilter.from_tf(num, [1.0, g], dt, "foh")

    def reset(self) -> None:
        """Return to rest: zero state, as at construction.
        """
        self._current.reset()
        self._motion.reset()

    @property
    def order(self) -> int:
        """Total order of the discrete filters."""
        return self._current.order + self._motion.order

    @property
    def filters(self) -> tuple[DiscreteFilter, DiscreteFilter]:
        """The current's and the motion's filters, whose outputs add up to d̂ (for the C
        export)."""
        return self._current, self._motion

    def step(self, current: float, motion: float) -> float:
        """d̂ at this sample [N·m] from the current [A] and θ̇_m [rad/s] (or θ̈_m [rad/s²]).

        Parameters
        ----------
        current : float
            i_m [A], held over the interval that follows.
        motion : float
            θ̇_m [rad/s] (velocity form) or θ̈_m [rad/s²] (acceleration form).

        Returns
        -------
        float
            d̂ [N·m].
        """
        check_sample(current=current, motion=motion)
        return self._current.step(current) + self._motion.step(motion)

    def update(self, motion: float) -> float:
        """d̂ at this sample from θ̇_m (or θ̈_m) before this sample's current is chosen: the
        held-current path is strictly proper, so d̂[k] depends on currents up to k−1 only.
        The first half of a closed-loop step; :meth:`hold` is the second.

        Parameters
        ----------
        motion : float
            θ̇_m [rad/s] (or θ̈_m [rad/s²]).

        Returns
        -------
        float
            d̂ [N·m].
        """
        return float(self._current.state[0] + self._motion.step(motion))

    def hold(self, current: float) -> None:
        """Feed the current [A] applied over this interval (after :meth:`update`).

        Parameters
        ----------
        current : float
            [A].
        """
        self._current.step(current)

    def run(self, current: np.ndarray, motion: np.ndarray) -> np.ndarray:
        """d̂ over arrays of shape (N,) [N·m].

        Parameters
        ----------
        current, motion : ndarray, shape (N,)
            i_m [A]; θ̇_m [rad/s] or θ̈_m [rad/s²].

        Returns
        -------
        ndarray, shape (N,)
            d̂ [N·m].
        """
        return np.asarray(self._current.run(current) + self._motion.run(motion))
