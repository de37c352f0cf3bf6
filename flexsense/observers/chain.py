"""Recursive chain observer and the external torque (eq. 49).

The paper writes mass 1's spring equation (eq. 38) and its solution (eq. 39), mass 2's
(eq. 40, eq. 41), and mass i's solution (eq. 42).

Spring i carries ``τ_i = k_i(θ_{i−1} − θ_i) + c_i(θ̇_{i−1} − θ̇_i)`` with ``τ_1 = τ_ref``
and θ_0 = θ_m (eq. 38 solved for θ_1, as eq. 39 does), so mass by mass::

    θ̂_i     = θ̂_{i−1} − τ̂_i / (c_i s + k_i)           (eq. 39, eq. 41, eq. 42)
    θ̈̂_i     = s² L(s) θ̂_i                              (proper differentiation)
    τ̂_{i+1} = τ̂_i − J_i θ̈̂_i                            (mass i, no external torque)

and the external torque of eq. 49 is ``τ̂_ext = Σ J_i θ̈̂_i − τ̂_ref = −τ̂_{n+1}``: the
torque the last mass needs beyond what its spring gives it. It is exact for a torque on
the last mass; a torque on an inner mass j makes the masses beyond j wrong and
``τ̂_ext`` is then the estimate of the total external torque only at low frequency.

The causal observer uses ``L(s) = (ω_f/(s + ω_f))^r`` (first-order hold), r = 2 by default; the
zero-phase variant lives in :mod:`flexsense.observers.paper`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..dsp import DiscreteFilter, check_gain, check_sample, proper_derivative
from ..errors import ConfigError
from ..plant.parameters import Chain
from ..records import Record

__all__ = ["ChainEstimate", "ChainObserver", "spring_filter", "check_ungeared"]


@dataclass(frozen=True)
class ChainEstimate(Record):
    """Output of the chain observer over a log (time on axis 0).

    Attributes
    ----------
    theta : ndarray, shape (N, n)
        θ̂_1..θ̂_n [rad].
    acceleration : ndarray, shape (N, n)
        θ̈̂_1..θ̈̂_n [rad/s²].
    tau_ext : ndarray, shape (N,)
        Eq. 49 [N·m].
    """

    theta: np.ndarray
    acceleration: np.ndarray
    tau_ext: np.ndarray


def spring_filter(stiffness: float, damping: float, dt: float) -> DiscreteFilter:
    """``1/(c s + k)`` (first-order hold): twist of a spring from the torque it carries.

    Parameters
    ----------
    stiffness : float
        k [N·m/rad].
    damping : float
        c [N·m·s/rad].
    dt : float
        Sample interval [s].

    Returns
    -------
    DiscreteFilter
    """
    if damping == 0.0:
        return DiscreteFilter([1.0 / stiffness], [1.0])
    return DiscreteFilter.from_tf([1.0], [damping, stiffness], dt, "foh")


def check_ungeared(chain: Chain, name: str, instead: str) -> None:
    """Refuse a chain with gears: the paper's chain observer models springs joined one to
    one (its τ̂_ext would come out as the gears' reflection left out).

    Parameters
    ----------
    chain : Chain
    name : str
        The plant's name, for the message.
    instead : str
        The methods to use instead, for the message (``"--method smoother or kalman"``).

    Raises
    ------
    ConfigError
        When the chain has a gear ratio other than 1.
    """
    if chain.is_geared:
        raise ConfigError(f"{name}: the paper's method models a chain without gears "
                          f"(gear_ratios {list(chain.gear_ratios)}); use {instead}")


class ChainObserver:
    """Causal recursive chain observer with a streaming and a batch face.

    Parameters
    ----------
    chain : Chain
        Inertias and the (identified) stiffness and damping of every spring.
    dt : float
        Sample interval [s].
    bandwidth : float
        ω_f of the proper second derivative [rad/s].
    order : int
        Order r >= 2 of its low-pass.
    """

    def __init__(self, chain: Chain, dt: float, bandwidth: float, order: int = 2) -> None:
        check_gain("bandwidth", bandwidth, dt, limit=1.0)
        self.chain = chain
        # refused by step and run, not here: PaperEstimator builds one beside the motor-side
        # observers that `export --method dob` uses, which model no spring
        self._geared = chain.is_geared
        self.bandwidth = float(bandwidth)
        self.derivative_order = order
        self._springs = [spring_filter(k, c, dt) for k, c in zip(chain.stiffness, chain.damping)]
        self._diff = [proper_derivative(2, bandwidth, order, dt) for _ in chain.inertias]

    def reset(self) -> None:
        """Return to rest: zero state, as at construction.
        """
        for f in self._springs + self._diff:
            f.reset()

    @property
    def filters(self) -> tuple[list[DiscreteFilter], list[DiscreteFilter]]:
        """Each spring's filter (twist from torque) and each mass's second derivative, in
        the order :meth:`step` runs them (for the C export)."""
        return self._springs, self._diff

    @property
    def order(self) -> int:
        """Total order of the discrete filters."""
        return sum(f.order for f in self._springs + self._diff)

    def step(self, theta_m: float, tau_ref: float) -> tuple[np.ndarray, np.ndarray, float]:
        """One sample: (θ̂ (n,), θ̈̂ (n,), τ̂_ext) from θ_m [rad] and τ̂_ref [N·m].

        Parameters
        ----------
        theta_m : float
            Motor angle [rad].
        tau_ref : float
            Reflected-torque estimate [N·m].

        Returns
        -------
        theta : ndarray, shape (n,)
        acceleration : ndarray, shape (n,)
        tau_ext : float

        Raises
        ------
        ConfigError
            A chain with gears (:func:`check_ungeared`): the observer's springs join the
            masses one to one.
        """
        if self._geared:
            check_ungeared(self.chain, "chain", "the Kalman filter or the smoother")
        check_sample(theta_m=theta_m, tau_ref=tau_ref)
        n = self.chain.n
        theta = np.empty(n)
        acc = np.empty(n)
        prev, tau = float(theta_m), float(tau_ref)
        for i in range(n):
            prev = prev - self._springs[i].step(tau)
            theta[i] = prev
            acc[i] = self._diff[i].step(prev)
            tau = tau - self.chain.inertias[i] * acc[i]
        return theta, acc, -tau

    def run(self, theta_m: np.ndarray, tau_ref: np.ndarray) -> ChainEstimate:
        """The observer over arrays of shape (N,).

        Parameters
        ----------
        theta_m, tau_ref : ndarray, shape (N,)
            Motor angle [rad], reflected-torque estimate [N·m].

        Returns
        -------
        ChainEstimate

        Raises
        ------
        ConfigError
            A chain with gears (:func:`check_ungeared`), as :meth:`step`.
        """
        if self._geared:
            check_ungeared(self.chain, "chain", "the Kalman filter or the smoother")
        n = self.chain.n
        theta_m = np.asarray(theta_m, dtype=float)
        theta = np.empty((theta_m.size, n))
        acc = np.empty((theta_m.size, n))
        prev, tau = theta_m, np.asarray(tau_ref, dtype=float)
        for i in range(n):
            prev = prev - self._springs[i].run(tau)
            theta[:, i] = prev
            acc[:, i] = self._diff[i].run(prev)
            tau = tau - self.chain.inertias[i] * acc[:, i]
        return ChainEstimate(theta=theta, acceleration=acc, tau_ext=-tau)
