"""The paper's whole sensorless estimation chain, causal and zero-phase.

``PaperEstimator`` (causal, real time; streaming ``step`` and batch ``run``)
    encoder position → proper velocity ``s ω_v/(s + ω_v)`` → disturbance observer
    (velocity form, eq. 20) → reflected-torque observer (eq. 30) → recursive chain
    observer with proper second derivatives (:mod:`.chain`) → external torque (eq. 49).
    A velocity column, when logged, replaces the differentiated position.

:func:`paper_offline` (zero phase, for logs; what ``flexsense estimate --method paper``
uses)
    The same equations without the observers' lag: current and position are low-passed
    once by a zero-phase Butterworth filter of order p at ω_f (``sosfiltfilt``), then the
    chain (eq. 14, eq. 21, the recursion of :mod:`.chain`, eq. 49) is evaluated with exact
    central differences, the
    current aligned to them (mean of currents k−1 and k; docs/conventions.md, "What the
    paper leaves out", 5). Everything
    downstream of the filter is linear except the friction sign, so one filter on the
    inputs is the same as filtering every stage. The stages differentiate the spring twists
    (small numbers) rather than the angles, and low-pass each twist's second derivative
    again, so that 2n + 2 differentiations do not amplify rounding.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ..dsp import (
    DiscreteFilter,
    align_current,
    central_derivatives,
    check_gain,
    check_sample,
    proper_derivative,
    zero_phase_lowpass,
)
from ..errors import ConfigError, DataError
from ..plant.parameters import Actuator, Chain, Plant, require_chain
from ..records import Record
from .chain import ChainObserver, check_ungeared, spring_filter
from .disturbance import DisturbanceObserver
from .reflected import ActuatorVariations, ReflectedTorqueObserver

__all__ = ["PaperEstimate", "PaperEstimator", "paper_offline"]


@dataclass(frozen=True)
class PaperEstimate(Record):
    """Estimates of the paper's chain over a log (time on axis 0).

    Attributes
    ----------
    velocity : ndarray, shape (N,)
        Motor velocity used [rad/s].
    disturbance : ndarray, shape (N,)
        d̂ = J_mo θ̈_m − k_to i_m (eq. 14) [N·m].
    tau_ref : ndarray, shape (N,)
        τ̂_ref [N·m].
    theta : ndarray, shape (N, n)
        θ̂_1..θ̂_n [rad].
    acceleration : ndarray, shape (N, n)
        θ̈̂_1..θ̈̂_n [rad/s²].
    tau_ext : ndarray, shape (N,)
        τ̂_ext of eq. 49 [N·m].
    causal : bool
        True for the real-time observers, False for the zero-phase variant.
    """

    velocity: np.ndarray
    disturbance: np.ndarray
    tau_ref: np.ndarray
    theta: np.ndarray
    acceleration: np.ndarray
    tau_ext: np.ndarray
    causal: bool

    def to_dict(self) -> dict[str, Any]:
        """The estimate's arrays as lists (``theta_i`` one column each).

        Returns
        -------
        dict of str to list
        """
        out = {"velocity": self.velocity, "disturbance": self.disturbance,
               "tau_ref": self.tau_ref, "tau_ext": self.tau_ext}
        for i in range(self.theta.shape[1]):
            out[f"theta_{i + 1}"] = self.theta[:, i]
        return {k: np.asarray(v).tolist() for k, v in out.items()}


def _chain_of(plant: Plant) -> Chain:
    return require_chain(plant, "the paper's estimator")



class PaperEstimator:
    """The causal estimation chain with a streaming ``step`` and a batch ``run``.

    Parameters
    ----------
    plant : Plant
        Best knowledge of the rig (identified actuator and chain, observer gains).
    dt : float
        Sample interval [s].
    nominal : Actuator, optional
        Nominal J_mo, k_to of the disturbance observer; the difference to
        ``plant.actuator`` goes to the reflected-torque observer (eq. 30). Default:
        ``plant.actuator`` itself (all variations zero).
    velocity_bandwidth : float, optional
        ω_v of the velocity differentiator [rad/s]; default ``min(10 g_dist, 0.5/dt)``.
    chain_bandwidth : float, optional
        ω_f of the chain's second derivatives [rad/s]; default g_ref.
    chain_order : int
        Low-pass order of those derivatives (>= 2).
    """

    def __init__(self, plant: Plant, dt: float, nominal: Actuator | None = None,
                 velocity_bandwidth: float | None = None, chain_bandwidth: float | None = None,
                 chain_order: int = 2) -> None:
        chain = _chain_of(plant)
        nominal = plant.actuator if nominal is None else nominal
        g = plant.observer
        self.dt = float(dt)
        wv = min(10 * g.g_dist, 0.5 / dt) if velocity_bandwidth is None else velocity_bandwidth
        self._velocity = proper_derivative(1, wv, 1, dt)
        self.dob = DisturbanceObserver(nominal.inertia, nominal.torque_constant, g.g_dist, dt)
        self.rtob = ReflectedTorqueObserver(ActuatorVariations.between(nominal, plant.actuator),
                                            g.g_ref, dt)
        wf = g.g_ref if chain_bandwidth is None else chain_bandwidth
        self.chain = ChainObserver(chain, dt, wf, chain_order)

    def reset(self) -> None:
        """Return to rest: zero state, as at construction.
        """
        for part in (self._velocity, self.dob, self.rtob, self.chain):
            part.reset()

    @property
    def velocity_filter(self) -> DiscreteFilter:
        """θ̇_m from θ_m: the proper derivative the chain starts with (for the C export)."""
        return self._velocity

    @property
    def order(self) -> int:
        """Total order of the discrete filters of the chain."""
        return sum(part.order for part in (self._velocity, self.dob, self.rtob, self.chain))

    def step(self, current: float, position: float, velocity: float | None = None
             ) -> tuple[float, float, np.ndarray, float]:
        """One sample: (d̂, τ̂_ref, θ̂ (n,), τ̂_ext) from i_m [A], θ_m [rad] (and θ̇_m).

        Parameters
        ----------
        current : float
            i_m [A].
        position : float
            θ_m [rad].
        velocity : float, optional
            θ̇_m [rad/s] when logged (default: the proper derivative of ``position``).

        Returns
        -------
        disturbance, tau_ref : float
            d̂, τ̂_ref [N·m].
        theta : ndarray, shape (n,)
            θ̂_1..n [rad].
        tau_ext : float
            τ̂_ext [N·m].
        """
        check_sample(current=current, position=position, velocity=0.0 if velocity is None else velocity)
        w = self._velocity.step(position) if velocity is None else float(velocity)
        d = self.dob.step(current, w)
        tau = self.rtob.step(current, w, d)
        theta, _, ext = self.chain.step(position, tau)
        return d, tau, theta, ext

    def run(self, current: np.ndarray, position: np.ndarray,
            velocity: np.ndarray | None = None) -> PaperEstimate:
        """The chain over arrays of shape (N,).

        Parameters
        ----------
        current, position : ndarray, shape (N,)
            i_m [A], θ_m [rad].
        velocity : ndarray, shape (N,), optional
            θ̇_m [rad/s] when logged.

        Returns
        -------
        PaperEstimate
        """
        current, position = _check_inputs(current, position, velocity)
        w = self._velocity.run(position) if velocity is None else np.asarray(velocity, float)
        d = self.dob.run(current, w)
        tau = self.rtob.run(current, w, d)
        ch = self.chain.run(position, tau)
        return PaperEstimate(velocity=w, disturbance=d, tau_ref=tau, theta=ch.theta,
                             acceleration=ch.acceleration, tau_ext=ch.tau_ext, causal=True)


def _check_inputs(current: ArrayLike, position: ArrayLike, velocity: ArrayLike | None = None
                  ) -> tuple[np.ndarray, np.ndarray]:
    current = np.asarray(current, dtype=float)
    position = np.asarray(position, dtype=float)
    for name, arr in (("current", current), ("position", position)) + (
            (("velocity", np.asarray(velocity, dtype=float)),) if velocity is not None else ()):
        if arr.ndim != 1:
            raise DataError(f"{name}: expected shape (N,), got {arr.shape}")
        if arr.shape != current.shape:
            raise DataError(f"{name}: expected shape {current.shape}, got {arr.shape}")
    return current, position


def paper_offline(plant: Plant, current: np.ndarray, position: np.ndarray, dt: float, *,
                  nominal: Actuator | None = None, bandwidth: float | None = None,
                  order: int | None = None, current_timing: str = "held") -> PaperEstimate:
    """The paper's estimation chain, zero phase, over a whole log.

    Parameters
    ----------
    plant : Plant
    current, position : ndarray, shape (N,)
        Motor current [A] (held over each sample) and encoder position [rad].
    dt : float
        Sample interval [s].
    nominal : Actuator, optional
        Nominal J_mo, k_to for the reported disturbance d̂ (default ``plant.actuator``);
        τ̂_ref does not depend on the split between nominal and variation.
    bandwidth : float, optional
        ω_f of the zero-phase low-pass [rad/s]; default ``plant.observer.g_ref``.
    order : int, optional
        Butterworth order p; default n + 2.
    current_timing : {"held", "sampled"}
        ``held`` (current k applied over [t_k, t_k+1)): aligned to the central
        differences as the mean of currents k−1 and k; ``sampled`` (measured at t_k
        with the position): used as logged.

    Returns
    -------
    PaperEstimate
        With ``causal=False``.

    Raises
    ------
    DataError
        Arrays of different shapes.
    ConfigError
        A plant without a chain, a chain with gears (the chain observer's springs join
        the masses one to one) or an unknown current timing.

    Examples
    --------
    >>> import numpy as np
    >>> from flexsense import paper_offline, preset
    >>> from flexsense.plant import interaction_run
    >>> plant = preset("table1")
    >>> run = interaction_run(plant, 2.0, n_samples=10000)
    >>> est = paper_offline(plant, run.current, run.position, 1e-3)
    >>> err = est.tau_ext[2000:-2000] - run.tau_ext[2000:-2000, 2]
    >>> bool(np.sqrt(np.mean(err**2)) < 0.05 * 0.05)
    True
    """
    chain = _chain_of(plant)
    check_ungeared(chain, "plant", "the Kalman filter or the smoother")
    current, position = _check_inputs(current, position)
    wf = plant.observer.g_ref if bandwidth is None else bandwidth
    check_gain("bandwidth", wf, dt, limit=0.9 * math.pi)
    p = chain.n + 2 if order is None else order
    nominal = plant.actuator if nominal is None else nominal
    act = plant.actuator
    if current_timing not in ("held", "sampled"):
        raise ConfigError(f"current_timing: expected 'held' or 'sampled', found {current_timing!r}")
    i_in = align_current(current) if current_timing == "held" else current
    filt = zero_phase_lowpass(np.column_stack([i_in, position]), wf, dt, order=p)
    i_f, theta_f = filt[:, 0], filt[:, 1]
    w, a = central_derivatives(theta_f, dt)
    d = nominal.inertia * a - nominal.torque_constant * i_f
    tau_ref = (act.torque_constant * i_f - act.inertia * a - act.viscous_friction * w
               - act.friction_torque(w) - act.offset)
    # Differentiate the small spring twists, not the absolute angles: eight differences of
    # a position of a few rad would amplify its rounding (1e-16 rad) beyond the signal.
    # Each twist's second derivative is low-passed again by the same zero-phase filter,
    # which is flat to (ω/ω_f)^(2p) in the band of interest.
    n = chain.n
    theta = np.empty((current.size, n))
    acc = np.empty((current.size, n))
    prev, acc_prev, tau = theta_f, a, tau_ref
    for i in range(n):
        twist = spring_filter(chain.stiffness[i], chain.damping[i], dt).run(tau)
        prev = prev - twist
        acc_prev = acc_prev - zero_phase_lowpass(central_derivatives(twist, dt)[1], wf, dt, order=p)
        theta[:, i] = prev
        acc[:, i] = acc_prev
        tau = tau - chain.inertias[i] * acc_prev
    return PaperEstimate(velocity=w, disturbance=d, tau_ref=tau_ref, theta=theta,
                         acceleration=acc, tau_ext=-tau, causal=False)
