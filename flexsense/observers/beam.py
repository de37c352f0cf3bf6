"""A distributed flexible link: a cantilever beam on the actuator (the paper's sec. II.A).

The beam (eq. 1, ``EI y_xxxx + c y_t + ρA y_tt = f(x, t)``) is clamped to the motor hub
at x = 0 and its bending moment at the root acts on the motor (eq. 4,
``J_m θ̈_m + B θ̇_m = k_t i_m + M(0, t)``). In flexsense's sign convention M(0, t) is
``−τ_ref``, so the bending-moment estimate of eq. 9,
``M̂ = d̂ + ΔJ_m θ̈_m − Δk_t i_m + B θ̇_m``, is the reflected-torque observer's output with
its sign turned: :class:`CantileverObserver` reuses
:class:`~flexsense.observers.DisturbanceObserver` and
:class:`~flexsense.observers.ReflectedTorqueObserver`.

From M̂, for slowly varying loads (no shear from the beam's own inertia):

- a tip force f on the root-clamped cantilever gives ``M(0) = f l``, hence
  ``f̂ = M̂ / l`` and the deflection relative to the hub
  ``ŷ(x) = f̂ x² (3l − x) / (6 EI)`` (:func:`cantilever_deflection`);
- once the tip is held by the environment (the clamped-tip case of eq. 10) and the beam
  carries the moment M̂ throughout, ``ŷ(x) = M̂ (x²/2 − l x + l²/2) / EI``
  (:func:`clamped_tip_deflection`, eq. 10 as printed): zero displacement and slope at the
  clamped tip.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..dsp import check_sample
from ..errors import ConfigError
from ..plant.parameters import Actuator
from ..records import Record
from .disturbance import DisturbanceObserver
from .reflected import ActuatorVariations, ReflectedTorqueObserver

__all__ = ["BeamEstimate", "CantileverObserver", "cantilever_deflection", "clamped_tip_deflection"]


def _beam(length: float, flexural_rigidity: float) -> None:
    for name, v in (("length", length), ("flexural_rigidity", flexural_rigidity)):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not v > 0:
            raise ConfigError(f"beam.{name}: must be a number > 0, found {v!r}")


def cantilever_deflection(tip_force: np.ndarray, x: np.ndarray, length: float,
                          flexural_rigidity: float) -> np.ndarray:
    """Static deflection of a root-clamped cantilever under a tip force.

    Parameters
    ----------
    tip_force : ndarray, shape (N,)
        [N].
    x : ndarray, shape (m,)
        Positions along the beam [m], 0 <= x <= length.
    length, flexural_rigidity : float
        l [m], EI [N·m²].

    Returns
    -------
    ndarray, shape (N, m)
        ``f x² (3l − x) / (6 EI)`` [m].
    """
    _beam(length, flexural_rigidity)
    x = np.asarray(x, dtype=float)
    shape = x**2 * (3 * length - x) / (6 * flexural_rigidity)
    return np.asarray(np.multiply.outer(np.asarray(tip_force, dtype=float), shape))


def clamped_tip_deflection(moment: np.ndarray, x: np.ndarray, length: float,
                           flexural_rigidity: float) -> np.ndarray:
    """Eq. 10: ``M (x²/2 − l x + l²/2) / EI`` [m], shape (N, m), for moments of shape (N,).

    Parameters
    ----------
    moment : ndarray, shape (N,)
        Root bending moment [N·m].
    x : ndarray, shape (m,)
        Positions along the beam [m].
    length : float
        l [m].
    flexural_rigidity : float
        EI [N·m²].

    Returns
    -------
    ndarray, shape (N, m)
    """
    _beam(length, flexural_rigidity)
    x = np.asarray(x, dtype=float)
    shape = (x**2 / 2 - length * x + length**2 / 2) / flexural_rigidity
    return np.asarray(np.multiply.outer(np.asarray(moment, dtype=float), shape))


@dataclass(frozen=True)
class BeamEstimate(Record):
    """Root bending moment M̂ [N·m] and tip force f̂ [N], each shape (N,).

    Attributes
    ----------
    moment : ndarray, shape (N,)
        M̂ [N·m].
    tip_force : ndarray, shape (N,)
        f̂ [N].
    """

    moment: np.ndarray
    tip_force: np.ndarray


class CantileverObserver:
    """Bending moment (eq. 9) and tip force of a cantilever on the actuator.

    Parameters
    ----------
    actuator : Actuator
        Best knowledge of the motor (identified values).
    length : float
        Beam length l [m].
    g_dist, g_ref : float
        Observer cut-offs [rad/s].
    dt : float
        Sample interval [s].
    nominal : Actuator, optional
        Nominal motor of the disturbance observer (default ``actuator``).
    """

    def __init__(self, actuator: Actuator, length: float, g_dist: float, g_ref: float,
                 dt: float, nominal: Actuator | None = None) -> None:
        _beam(length, 1.0)
        nominal = actuator if nominal is None else nominal
        self.length = float(length)
        self.dob = DisturbanceObserver(nominal.inertia, nominal.torque_constant, g_dist, dt)
        self.rtob = ReflectedTorqueObserver(ActuatorVariations.between(nominal, actuator),
                                            g_ref, dt)

    def reset(self) -> None:
        """Return to rest: zero state, as at construction.
        """
        self.dob.reset()
        self.rtob.reset()

    def step(self, current: float, velocity: float) -> tuple[float, float]:
        """(M̂, f̂) at this sample from i_m [A] and θ̇_m [rad/s].

        Parameters
        ----------
        current : float
            i_m [A].
        velocity : float
            θ̇_m [rad/s].

        Returns
        -------
        moment, tip_force : float
            [N·m], [N].
        """
        check_sample(current=current, velocity=velocity)
        m = -self.rtob.step(current, velocity, self.dob.step(current, velocity))
        return m, m / self.length

    def run(self, current: np.ndarray, velocity: np.ndarray) -> BeamEstimate:
        """M̂ and f̂ over arrays of shape (N,).

        Parameters
        ----------
        current, velocity : ndarray, shape (N,)
            i_m [A], θ̇_m [rad/s].

        Returns
        -------
        BeamEstimate
        """
        m = -self.rtob.run(current, velocity, self.dob.run(current, velocity))
        return BeamEstimate(moment=m, tip_force=m / self.length)
