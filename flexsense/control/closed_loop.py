"""Closed-loop simulation of torque control against a contact (the rig as the truth).

The rig is simulated as :func:`flexsense.plant.simulate` does it — exact zero-order hold
of the current over each sample, Coulomb friction as the held torque in [−F_c, F_c] that
brings the motor speed at the end of the interval closest to zero, encoder quantization,
white current-sensor noise — with the contact as a second linear model (the contact
spring and damper added to the last mass), chosen at each sample by whether the last mass
is past the contact position.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import ConfigError, DataError
from ..plant import Measurement, Plant
from ..plant.linear import discretize_state_space, state_matrices
from ..records import Record
from .torque import Contact, SensorlessTorqueLoop, step_response_figures

__all__ = ["TorqueControlResult", "simulate_torque_control"]


@dataclass(frozen=True)
class TorqueControlResult(Record):
    """A closed-loop run (time on axis 0).

    Attributes
    ----------
    time : ndarray, shape (N,)
        [s].
    reference : ndarray, shape (N,)
        τ_d [N·m].
    contact_torque : ndarray, shape (N,)
        True τ_c at the last mass [N·m].
    estimate : ndarray, shape (N,)
        The controller's estimate τ̂_c [N·m] (computed in both modes).
    current : ndarray, shape (N,)
        Applied motor current [A].
    theta : ndarray, shape (N, n+1)
        True angles of motor and chain [rad].
    feedback : {"estimate", "sensor"}
        What the controller was fed.
    """

    time: np.ndarray
    reference: np.ndarray
    contact_torque: np.ndarray
    estimate: np.ndarray
    current: np.ndarray
    theta: np.ndarray
    feedback: str

    def step_figures(self, t_step: float) -> dict[str, float]:
        """Steady-state error, overshoot and 2 % settling time of the true contact torque
        for a reference step at ``t_step`` [s] (relative to the final reference).

        Parameters
        ----------
        t_step : float
            Time of the reference step [s].

        Returns
        -------
        dict of str to float
            ``steady_state_error``, ``overshoot`` (both relative) and ``settling_time`` [s]
            (see :func:`~flexsense.control.step_response_figures`).
        """
        return step_response_figures(self.time, self.contact_torque, float(self.reference[-1]),
                                     t_step)


def _modes(plant: Plant, contact: Contact, dt: float) -> tuple[Any, Any]:
    """Discrete (A, B) for inputs (current, motor torque, 1), free and in contact."""
    a, b = state_matrices(plant)
    n = plant.n_masses
    size = plant.n_dof
    ext = b[:, n]  # external torque on the last mass (input 0 is the current)
    motor = b[:, 0] / plant.actuator.torque_constant
    free = discretize_state_space(a, np.column_stack([b[:, 0], motor, np.zeros_like(motor)]), dt)
    row = np.zeros(a.shape[0])
    row[n] = -contact.stiffness
    row[size + n] = -contact.damping
    a_c = a + np.outer(ext, row)
    preload = ext * contact.stiffness * contact.position
    touch = discretize_state_space(a_c, np.column_stack([b[:, 0], motor, preload]), dt)
    return free, touch


# its options are keyword-only, as scipy's
def simulate_torque_control(plant: Plant, loop: SensorlessTorqueLoop, contact: Contact,  # noqa: PLR0913
                            reference: np.ndarray, fs: float, *, sensor: bool = False,
                            measurement: Measurement = Measurement(), seed: int | None = None,
                            x0: np.ndarray | None = None) -> TorqueControlResult:
    """Run ``loop`` on the rig ``plant`` (the truth) pressing against ``contact``.

    Parameters
    ----------
    plant : Plant
        The true rig (it may differ from the loop's model: robustness studies).
    loop : SensorlessTorqueLoop
        The controller (its model, gains and estimators); reset before the run.
    contact : Contact
    reference : ndarray, shape (N,)
        τ_d per sample [N·m].
    fs : float
        Sampling rate [Hz]; must match the loop's.
    sensor : bool
        Feed the controller the true contact torque (an ideal torque sensor) instead of
        its estimate.
    measurement : Measurement
        Encoder quantum and current-sensor noise of the rig.
    seed : int, optional
        Seed of the current noise.
    x0 : ndarray, shape (2(n+1),), optional
        Initial state (rest at zero by default).

    Returns
    -------
    TorqueControlResult

    Raises
    ------
    DataError
        A reference that is not a finite array of shape (N,), N >= 2.
    ConfigError
        A sampling rate or a chain length other than the loop's model.
    """
    ref = np.asarray(reference, dtype=float)
    if ref.ndim != 1 or ref.size < 2 or not np.all(np.isfinite(ref)):
        raise DataError(f"reference: expected a finite array of shape (N,), N >= 2, got shape "
                        f"{ref.shape}")
    dt = 1.0 / fs
    if not math.isclose(dt, loop.dt, rel_tol=1e-9):
        raise ConfigError(f"fs: the loop was designed for {1 / loop.dt:g} Hz, found {fs:g}")
    if plant.n_masses != loop.model.n_masses:
        raise ConfigError(f"plant: {plant.n_masses} masses, the loop's model has "
                          f"{loop.model.n_masses}")
    (af, bf), (ac, bc) = _modes(plant, contact, dt)
    size = plant.n_dof
    n = plant.n_masses
    x = np.zeros(2 * size) if x0 is None else np.asarray(x0, dtype=float).copy()
    if x.shape != (2 * size,):
        raise DataError(f"x0: expected shape ({2 * size},), got {x.shape}")
    fc, offset = plant.actuator.coulomb_friction, plant.actuator.offset
    q = measurement.encoder_resolution
    rng = np.random.default_rng(seed)
    noise = rng.normal(0.0, measurement.current_noise, ref.size)
    loop.reset()
    n_s = ref.size
    theta = np.empty((n_s, size))
    tau_c = np.empty(n_s)
    est = np.empty(n_s)
    cur = np.empty(n_s)
    for k in range(n_s):
        theta[k] = x[:size]
        tau_c[k] = contact.torque(x[n], x[size + n])
        y = q * math.floor(x[0] / q + 0.5) if q > 0 else x[0]
        i, est[k] = loop.command(y, ref[k], tau_c[k] if sensor else None)
        cur[k] = i
        ad, bd = (ac, bc) if x[n] > contact.position else (af, bf)
        drive = ad @ x + bd[:, 0] * i + bd[:, 2] - bd[:, 1] * offset
        if fc > 0:  # the held friction torque that stops the motor, within ±F_c
            stop = drive[size] / bd[size, 1]
            friction = min(max(stop, -fc), fc)
            drive = drive - bd[:, 1] * friction
        x = drive
        loop.measured(i + measurement.current_offset + noise[k])
    return TorqueControlResult(np.arange(n_s) * dt, ref, tau_c, est, cur, theta,
                               "sensor" if sensor else "estimate")
