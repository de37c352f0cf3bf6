"""Sensorless torque control at the last mass: the environment, the controller, its design.

The loop, per sample k, from the motor current and the encoder alone:

1. the causal Kalman filter (:class:`flexsense.observers.SteadyStateKalman`) corrects its
   state with the encoder sample: θ̂, ω̂ of motor and chain, τ̂_ref, and τ̂_ext on the last
   mass; the contact torque fed back is ``τ̂_c = −τ̂_ext`` (the environment pushes back);
2. the disturbance observer (eq. 20, velocity form on ω̂_m) gives d̂ from past currents.
   It holds the reflected torque and the actuator's own disturbance (friction, parameter
   errors); ``d̂ + τ̂_ref`` is the latter alone, and the current cancels it: the inner
   robust loop makes the motor an ideal torque source;
3. the torque command is the shaped reference (first-order filter at
   ``reference_filter``) plus the integral of the torque error, less an injected motor
   damping ``b ω̂_m`` that damps the chain's modes (no effect at rest):
   ``i = (τ_d,f + K_p e + K_i ∫e − b ω̂_m − d̂ − τ̂_ref)/k_to``, ``e = τ_d,f − τ̂_c``;
4. the current, limited to ±i_max (the integral stops while it is), is held over the
   interval; the estimators advance with the measured current.

Statically every spring carries the same torque, so the static contact torque equals the
motor's torque whatever the chain's stiffness and inertias, and the static estimate is
``k_t i`` less friction: errors in k and J_i change the transient only, and the integral
removes what the friction compensation leaves.

Why this structure (``tests/test_control.py`` shows it on Table I): a DOB that makes the
motor follow an *acceleration* command fails here, because the chain's inertia is many
times the motor's — below g_dist the DOB's residual ``(1 − G) J_L θ̈`` dominates and the
velocity loop comes out far slower than designed; with the rigid body's inertia as the
DOB's nominal inertia the loop goes unstable. A proportional term on the *estimated* torque destabilises
the loop (the estimate's own dynamics are in it), so ``K_p = 0`` by default.

Design (:meth:`TorqueController.for_plant`): ``K_i = bandwidth`` [rad/s] (default 2),
``b = 0.65 √(k_1 J_1)``, reference filter at 2.5 × bandwidth. On the Table I, 2-mass and
5-mass rigs, over nine plants with k and J_i off by up to ±20 %, a 2 k_t N·m step settles
within 2 % in under 1.5 s with less than 4 % overshoot.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError
from ..observers import DisturbanceObserver, SteadyStateKalman, TorqueModel, kalman_design
from ..plant import (
    DEFAULT_CURRENT_NOISE,
    DEFAULT_ENCODER_RESOLUTION,
    Plant,
    check_nonnegative,
    check_positive,
    output_matrix,
    require_chain,
)

__all__ = ["Contact", "TorqueController", "SensorlessTorqueLoop", "step_response_figures"]


@dataclass(frozen=True)
class Contact:
    """A contact stiffness to ground on the last mass that engages at a position.

    ``τ_ext,n = −K_e (θ_n − θ_c) − C_e θ̇_n`` while ``θ_n > θ_c``, zero otherwise (a
    unilateral contact: it pushes, never pulls). The contact torque is ``τ_c = −τ_ext,n``.

    Parameters
    ----------
    stiffness : float
        K_e [N·m/rad].
    damping : float
        C_e [N·m·s/rad].
    position : float
        θ_c [rad], where the last mass touches.
    """

    stiffness: float
    damping: float = 0.0
    position: float = 0.0

    def __post_init__(self) -> None:
        check_positive("contact", "stiffness", self.stiffness)
        check_nonnegative("contact", "damping", self.damping)
        if not (isinstance(self.position, (int, float)) and math.isfinite(self.position)):
            raise ConfigError(f"contact.position: expected a finite number, found {self.position!r}")

    def torque(self, theta: float, omega: float) -> float:
        """Contact torque τ_c ≥ 0 [N·m] at the last mass's angle [rad] and speed [rad/s].

        Parameters
        ----------
        theta : float
            Angle of the last mass [rad].
        omega : float
            Its speed [rad/s].

        Returns
        -------
        float
            τ_c [N·m], zero off the contact and never negative (the contact only pushes).
        """
        if theta <= self.position:
            return 0.0
        return max(self.stiffness * (theta - self.position) + self.damping * omega, 0.0)


@dataclass(frozen=True)
class TorqueController:
    """Gains of the torque loop over the DOB (see the module notes).

    Parameters
    ----------
    integral_gain : float
        K_i [1/s] on the torque error.
    proportional_gain : float
        K_p [-] on the torque error (0 by default: on the estimate it destabilises).
    damping : float
        b [N·m·s/rad]: motor-side damping injected on ω̂_m (damps the chain's modes; no
        effect at rest).
    reference_filter : float
        Corner [rad/s] of the first-order filter that shapes the torque reference.
    i_max : float
        Current limit [A].
    """

    integral_gain: float
    proportional_gain: float = 0.0
    damping: float = 0.0
    reference_filter: float = 10.0
    i_max: float = 5.0

    def __post_init__(self) -> None:
        for name in ("integral_gain", "reference_filter", "i_max"):
            check_positive("controller", name, getattr(self, name))
        for name in ("proportional_gain", "damping"):
            check_nonnegative("controller", name, getattr(self, name))

    @classmethod
    def for_plant(cls, plant: Plant, *, bandwidth: float = 2.0, i_max: float = 5.0
                  ) -> TorqueController:
        """Gains for a torque loop of ``bandwidth`` [rad/s] on ``plant`` (the model)."""
        ch = require_chain(plant, "torque control at the last mass")
        check_positive("controller", "bandwidth", bandwidth)
        damping = 0.65 * math.sqrt(ch.stiffness[0] * ch.inertias[0])
        return cls(bandwidth, 0.0, damping, 2.5 * bandwidth, i_max)


class SensorlessTorqueLoop:
    """The controller of the module notes as a streaming, real-time object.

    Parameters
    ----------
    model : Plant
        The identified plant (actuator, chain, observer gains).
    controller : TorqueController
    dt : float
        Sample interval [s].
    torque_model : TorqueModel, optional
        The Kalman filter's model of the external torque on the last mass (default:
        integrated random walk).
    current_noise, encoder_resolution : float
        Sensor models of the Kalman filter [A], [rad].
    """

    def __init__(self, model: Plant, controller: TorqueController, dt: float,
                 torque_model: TorqueModel = TorqueModel(), *, current_noise: float = DEFAULT_CURRENT_NOISE,
                 encoder_resolution: float = DEFAULT_ENCODER_RESOLUTION) -> None:
        require_chain(model, "torque control at the last mass", name="model")
        self.model, self.controller, self.dt = model, controller, dt
        design = kalman_design(model, dt, model=torque_model, current_noise=current_noise,
                               encoder_resolution=encoder_resolution)
        self._kalman = SteadyStateKalman(model, design)
        self._row = design.torque_rows[-1]
        act = model.actuator
        self._dob = DisturbanceObserver(act.inertia, act.torque_constant, model.observer.g_dist, dt)
        self._speed_index = model.n_dof  # ω_m in (q, q̇)
        self._tau_ref_row = np.concatenate([output_matrix(model)[2],
                                            np.zeros(design.a.shape[0] - 2 * model.n_dof)])
        self._alpha = 1.0 - math.exp(-controller.reference_filter * dt)
        self.reset()

    def reset(self) -> None:
        """Return the estimators and the controller's integrator to rest.
        """
        self._kalman.reset()
        self._dob.reset()
        self._sign = 0.0
        self._integral = 0.0
        self._shaped = 0.0

    def command(self, position: float, reference: float, feedback: float | None = None
                ) -> tuple[float, float]:
        """The current [A] for this sample, and the contact torque estimate [N·m].

        Parameters
        ----------
        position : float
            Encoder sample θ_m at sample k [rad].
        reference : float
            Torque asked at the last mass, τ_d at sample k [N·m].
        feedback : float, optional
            A measured contact torque (an ideal sensor) to use instead of the estimate;
            the estimators run either way.

        Returns
        -------
        current : float
            The motor current to apply over the next interval [A].
        estimate : float
            The contact-torque estimate τ̂_c at sample k [N·m].
        """
        c = self.controller
        x = self._kalman.correct(position)
        omega = float(x[self._speed_index])
        estimate = -float(x[self._row])
        tau_fb = estimate if feedback is None else float(feedback)
        tau_ref_hat = float(self._tau_ref_row @ x)
        d_hat = self._dob.update(omega)
        self._shaped += self._alpha * (reference - self._shaped)
        err = self._shaped - tau_fb
        command = (self._shaped + c.proportional_gain * err + self._integral
                   - c.damping * omega)
        # the DOB removes the actuator's own disturbance (friction, parameter errors):
        # d̂ less the reflected torque it also contains
        current = (command - (d_hat + tau_ref_hat)) / self.model.actuator.torque_constant
        limited = min(max(current, -c.i_max), c.i_max)
        if limited == current:  # anti-windup: integrate only while not saturated
            self._integral += c.integral_gain * err * self.dt
        self._sign = math.copysign(1.0, omega) if omega != 0 else 0.0
        return limited, estimate

    def measured(self, current: float) -> None:
        """Feed the measured current [A] of the interval that follows the last
        :meth:`command` to the estimators (the second half of the step).

        Parameters
        ----------
        current : float
            The current actually applied over the interval [A] (after saturation).
        """
        self._dob.hold(current)
        self._kalman.advance(current, self._sign)


def step_response_figures(time: np.ndarray, response: np.ndarray, target: float,
                          t_step: float) -> dict[str, float]:
    """Steady-state error (mean of the last 20 % after the step, relative), overshoot
    (relative) and 2 % settling time [s] of a step of size ``target`` at ``t_step``.

    Parameters
    ----------
    time : ndarray, shape (N,)
        [s].
    response : ndarray, shape (N,)
        The quantity that should follow the step.
    target : float
        The step's size (its final value), non-zero.
    t_step : float
        When the step happens [s].

    Returns
    -------
    dict of str to float
        ``steady_state_error`` and ``overshoot`` (relative to ``target``) and
        ``settling_time`` [s] (``inf`` when the response never settles in the log).
    """
    after = time >= t_step
    t, y = time[after], response[after]
    tail = y[int(0.8 * y.size):]
    err = float(np.mean(tail) / target - 1.0)
    overshoot = float(max(np.max(y) / target - 1.0, 0.0))
    outside = np.flatnonzero(np.abs(y / target - 1.0) > 0.02)
    if not outside.size:
        settle = 0.0
    elif outside[-1] + 1 < t.size:  # the first sample after the last one outside the band
        settle = float(t[outside[-1] + 1] - t_step)
    else:
        settle = math.inf
    return {"steady_state_error": err, "overshoot": overshoot, "settling_time": settle}
