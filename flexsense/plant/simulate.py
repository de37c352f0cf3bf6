"""Sampled-data simulation of the rig, with ground truth.

Timing model (docs/conventions.md, "What the paper leaves out", 5): row k of a log is taken at ``t_k = k·dt``. The
position is sampled at ``t_k``; the current of row k is the one applied (held, zero-order
hold) over ``[t_k, t_k+1)``; external torques are held over the same interval at their
value at ``t_k``. The linear part is discretised exactly (matrix exponential), so the
simulation is exact for held inputs; Coulomb friction is a held torque chosen implicitly
(per direction when it differs; a direction-dependent viscous friction adds its
asymmetric part as a torque held at its start-of-interval value, first order in dt)
(see :func:`flexsense.plant.symbolic.sampled_loop`).

The per-sample recursion runs over blocks of samples (``Function.mapaccum``), not as a
Python loop, through CasADi's copy-free buffer interface: in CasADi's virtual machine for
a short simulation, compiled by its JIT where the virtual machine would take longer than
:data:`COMPILE_ABOVE` (the compile is paid once per rig and process).
"""

from __future__ import annotations

import math
import os
from collections import OrderedDict
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from ..errors import ConfigError, DataError, NumericalError
from ..records import Record
from .linear import discretize_state_space, output_matrix, state_matrices
from .parameters import Plant, check_finite, check_nonnegative, check_positive
from .symbolic import BlockRunner, LoopLaw, sampled_loop

__all__ = [
    "Measurement",
    "PositionLoop",
    "TorqueProfile",
    "SimulationResult",
    "simulate",
    "check_simulation_size",
]

_BLOCK = 8192
#: The virtual machine's estimated time [s] above which the block function is compiled,
#: and its cost per sample [s] (a fixed part and one per state², fitted to its timings).
COMPILE_ABOVE = 0.5


def _vm_seconds(n_samples: int, n_states: int) -> float:
    return n_samples * (1.0e-6 + 9e-9 * n_states**2)


#: The compiled block functions of this process, by rig (the last few): a batch or a
#: study that simulates one rig many times compiles it once.
_COMPILED: OrderedDict[tuple[object, ...], BlockRunner] = OrderedDict()
_COMPILED_KEEP = 8


def _block_runner(ad: np.ndarray, bd: np.ndarray, bm: np.ndarray, law: LoopLaw, dt: float,
                  block: int, n_samples: int) -> BlockRunner:
    """The block function, compiled (and kept) where the virtual machine would take longer
    than :data:`COMPILE_ABOVE`."""
    if _vm_seconds(n_samples, ad.shape[0]) <= COMPILE_ABOVE:
        return BlockRunner(sampled_loop(ad, bd, bm, law, dt, block), compiled=False)
    key = (ad.tobytes(), bd.tobytes(), bm.tobytes(), ad.shape, bd.shape, law, dt, block)
    if key in _COMPILED:
        _COMPILED.move_to_end(key)
        return _COMPILED[key]
    runner = BlockRunner(sampled_loop(ad, bd, bm, law, dt, block), compiled=True)
    _COMPILED[key] = runner
    while len(_COMPILED) > _COMPILED_KEEP:
        _COMPILED.popitem(last=False)
    return runner


#: Default encoder quantum [rad]: 16384 counts per revolution (the simulator's encoder, and
#: the estimators' measurement model unless told otherwise).
ENCODER_COUNTS_PER_REV = 16384
DEFAULT_ENCODER_RESOLUTION = 2.0 * math.pi / ENCODER_COUNTS_PER_REV
#: Default current-sensor noise σ [A].
DEFAULT_CURRENT_NOISE = 1e-3


@dataclass(frozen=True)
class Measurement:
    """Sensor models of the actuator.

    Parameters
    ----------
    encoder_resolution : float
        Position quantum [rad] (2π / counts per revolution); 0 for exact positions.
    current_noise : float
        Standard deviation of white current-sensor noise [A].
    current_offset : float
        Constant current-sensor offset [A] (the log shows true current + offset + noise).
    """

    encoder_resolution: float = DEFAULT_ENCODER_RESOLUTION
    current_noise: float = DEFAULT_CURRENT_NOISE
    current_offset: float = 0.0

    def __post_init__(self) -> None:
        for name in ("encoder_resolution", "current_noise"):
            check_nonnegative("measurement", name, getattr(self, name))
        check_finite("measurement", "current_offset", self.current_offset)

    @classmethod
    def exact(cls) -> Measurement:
        """No quantization, no noise, no offset (``--noise none``)."""
        return cls(encoder_resolution=0.0, current_noise=0.0, current_offset=0.0)

    @classmethod
    def encoder(cls, counts_per_rev: int, *, current_noise: float = DEFAULT_CURRENT_NOISE
                ) -> Measurement:
        """An encoder of ``counts_per_rev`` counts and white current noise [A]."""
        if isinstance(counts_per_rev, bool) or not isinstance(counts_per_rev, int) or counts_per_rev < 1:
            raise ConfigError(
                f"measurement.counts_per_rev: must be an integer >= 1, found {counts_per_rev!r}"
            )
        return cls(encoder_resolution=2.0 * math.pi / counts_per_rev, current_noise=current_noise)


@dataclass(frozen=True)
class PositionLoop:
    """PD position loop on the motor, with current saturation.

    The loop tracks the rigid-body trajectory of the feed-forward current
    (``θ_ref'' = k_t i_ff / (J_m + Σ J_i)``), so the excitation keeps its spectrum while the
    loop removes drift from friction and offsets, as on a real rig.

    Parameters
    ----------
    kp : float
        [A/rad], >= 0.
    kd : float
        [A·s/rad], >= 0, acting on the backward-difference encoder velocity filtered by a
        first-order low-pass of cut-off ``velocity_filter``.
    i_max : float
        Saturation of the commanded current [A], > 0.
    velocity_filter : float
        Cut-off of the velocity filter [rad/s], > 0.
    velocity_bias : float
        Constant speed added to the reference [rad/s] (a constant-speed run with the
        excitation on top keeps the motor from reversing, so Coulomb friction never
        sticks: the usual way to run a rigid-mode identification). It is reached smoothly,
        along a raised-cosine speed ramp of ``bias_ramp`` seconds.
    bias_ramp : float
        Duration of that run-up [s], > 0.
    """

    kp: float
    kd: float
    i_max: float = 5.0
    velocity_filter: float = 200.0
    velocity_bias: float = 0.0
    bias_ramp: float = 2.0

    def __post_init__(self) -> None:
        check_finite("position_loop", "velocity_bias", self.velocity_bias)
        for name in ("kp", "kd"):
            check_nonnegative("position_loop", name, getattr(self, name))
        for name in ("i_max", "velocity_filter", "bias_ramp"):
            check_positive("position_loop", name, getattr(self, name))

    @classmethod
    def for_plant(
        cls,
        plant: Plant,
        *,
        bandwidth: float = 5.0,
        damping_ratio: float = 0.7,
        i_max: float = 5.0,
        velocity_filter: float = 200.0,
        velocity_bias: float = 0.0,
        bias_ramp: float = 2.0,
    ) -> PositionLoop:
        """Gains that give the rigid-body mode a given bandwidth [rad/s] and damping ratio."""
        if not bandwidth > 0 or not damping_ratio > 0:
            raise ConfigError("position_loop: bandwidth and damping_ratio must be > 0")
        jt, kt = plant.total_inertia, plant.actuator.torque_constant
        return cls(
            kp=jt * bandwidth**2 / kt,
            kd=2.0 * damping_ratio * jt * bandwidth / kt,
            i_max=i_max,
            velocity_filter=velocity_filter,
            velocity_bias=velocity_bias,
            bias_ramp=bias_ramp,
        )


@dataclass(frozen=True)
class TorqueProfile:
    """An external torque on one chain mass.

    Parameters
    ----------
    mass : int
        Mass index 1..n.
    kind : {"sine", "step"}
    amplitude : float
        [N·m].
    parameter : float
        Angular frequency [rad/s] for ``sine`` (``A sin(ω t)``), start time [s] for
        ``step`` (``A`` for ``t >= t_start``).
    """

    mass: int
    kind: Literal["sine", "step"]
    amplitude: float
    parameter: float

    def __post_init__(self) -> None:
        if isinstance(self.mass, bool) or not isinstance(self.mass, int) or self.mass < 1:
            raise ConfigError(f"ext_torque.mass: must be an integer >= 1, found {self.mass!r}")
        if self.kind not in ("sine", "step"):
            raise ConfigError(f"ext_torque.kind: expected 'sine' or 'step', found {self.kind!r}")
        for name in ("amplitude", "parameter"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ConfigError(f"ext_torque.{name}: expected a finite number, found {v!r}")

    def evaluate(self, t: np.ndarray) -> np.ndarray:
        """The torque at times ``t`` [s], shape like ``t``.

        Parameters
        ----------
        t : ndarray
            Times [s].

        Returns
        -------
        ndarray, same shape as ``t``
            [N·m].
        """
        if self.kind == "sine":
            return np.asarray(self.amplitude * np.sin(self.parameter * t))
        return np.where(t >= self.parameter, self.amplitude, 0.0)


@dataclass(frozen=True)
class SimulationResult(Record):
    """A simulated log with its ground truth (time on axis 0).

    Attributes
    ----------
    time : ndarray, shape (N,)
        [s].
    current : ndarray, shape (N,)
        Measured current [A] (sensor noise and offset included).
    position : ndarray, shape (N,)
        Measured motor position [rad] (encoder quantization included).
    true_current : ndarray, shape (N,)
        Current applied over ``[t_k, t_k+1)`` [A].
    theta, omega : ndarray, shape (N, n+1)
        True positions [rad] and velocities [rad/s] of (motor, mass 1..n) at ``t_k``.
    tau_ref : ndarray, shape (N,)
        True reflected torque ``k_1(θ_m − θ_1) + c_1(θ̇_m − θ̇_1)`` at ``t_k`` [N·m].
    tau_ext : ndarray, shape (N, n)
        External torque on each mass held over ``[t_k, t_k+1)`` [N·m].
    friction : ndarray, shape (N,)
        Coulomb torque on the motor held over ``[t_k, t_k+1)`` [N·m], with the
        direction-dependent part of the viscous friction when there is one.
    plant : Plant
    fs : float
        Sampling rate [Hz].
    """

    time: np.ndarray
    current: np.ndarray
    position: np.ndarray
    true_current: np.ndarray
    theta: np.ndarray
    omega: np.ndarray
    tau_ref: np.ndarray
    tau_ext: np.ndarray
    friction: np.ndarray
    plant: Plant = field(repr=False)
    fs: float = 1000.0

    def shaft_torques(self) -> np.ndarray:
        """The torque each spring transmits, ``k_i (θ_{i−1}/r_i − θ_i) + c_i (θ̇_{i−1}/r_i −
        θ̇_i)`` at t_k [N·m, in mass i's units] (spring 1's is ``tau_ref`` without a gear).

        Returns
        -------
        ndarray, shape (N, n)
            Empty (N, 0) for the actuator alone.
        """
        chain = self.plant.chain
        if chain is None:
            return np.zeros((self.time.size, 0))
        k, c = np.asarray(chain.stiffness), np.asarray(chain.damping)
        g = 1.0 / np.asarray(chain.gear_ratios)
        return np.asarray(k * (g * self.theta[:, :-1] - self.theta[:, 1:])
                          + c * (g * self.omega[:, :-1] - self.omega[:, 1:]))

    def truth(self) -> dict[str, np.ndarray]:
        """Ground-truth columns named as in the log contract (``true_*``).

        Returns
        -------
        dict of str to ndarray
            ``true_current``, ``true_theta_m``, ``true_omega_m``, ``true_tau_ref`` and per mass
            ``true_theta_i``, ``true_omega_i``, ``true_tau_ext_i``.
        """
        out = {"true_current": self.true_current, "true_theta_m": self.theta[:, 0],
               "true_omega_m": self.omega[:, 0]}
        for i in range(1, self.theta.shape[1]):
            out[f"true_theta_{i}"] = self.theta[:, i]
            out[f"true_omega_{i}"] = self.omega[:, i]
        out["true_tau_ref"] = self.tau_ref
        for i in range(self.tau_ext.shape[1]):
            out[f"true_tau_ext_{i + 1}"] = self.tau_ext[:, i]
        out["true_friction"] = self.friction
        return out


def _external_array(
    external: np.ndarray | Sequence[TorqueProfile] | None, t: np.ndarray, n: int
) -> np.ndarray:
    if isinstance(external, np.ndarray):
        arr = np.asarray(external, dtype=float)
        if arr.ndim == 1 and n == 1:
            arr = arr[:, None]
        if arr.shape != (t.size, n):
            raise DataError(f"external: expected shape ({t.size}, {n}), got {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise DataError("external: contains NaN or inf")
        return arr
    out = np.zeros((t.size, n))
    if external is None:
        return out
    if not isinstance(external, Sequence):
        raise ConfigError(f"external: expected an array of shape ({t.size}, {n}) or a sequence "
                          f"of TorqueProfile, found {type(external).__name__}")
    for prof in external:
        if not isinstance(prof, TorqueProfile):
            raise ConfigError(f"external: expected TorqueProfile items, found {prof!r}")
        if prof.mass > n:
            raise ConfigError(
                f"ext_torque.mass: the plant has {n} chain mass(es), found mass {prof.mass}"
            )
        out[:, prof.mass - 1] += prof.evaluate(t)
    return out


def _rigid_reference(i_ff: np.ndarray, gain: float, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact ZOH double integration of ``gain · i_ff`` from rest: (θ_ref, ω_ref)."""
    acc = gain * i_ff
    omega = np.concatenate(([0.0], np.cumsum(acc[:-1]) * dt))
    theta = np.concatenate(([0.0], np.cumsum(omega[:-1] * dt + 0.5 * acc[:-1] * dt**2)))
    return theta, omega


def _speed_ramp(t: np.ndarray, speed: float, ramp: float) -> tuple[np.ndarray, np.ndarray]:
    """Position and speed of a raised-cosine run-up to ``speed`` over ``ramp`` seconds
    (the cosine computed over the run-up alone)."""
    up = int(np.searchsorted(t, ramp))
    r = t[:up] / ramp
    omega = np.full(t.size, float(speed))
    omega[:up] = speed * 0.5 * (1.0 - np.cos(np.pi * r))
    theta = speed * ramp * 0.5 + speed * (t - ramp)
    theta[:up] = speed * ramp * 0.5 * (r - np.sin(np.pi * r) / np.pi)
    return theta, omega


def _physical_memory() -> float | None:
    """This machine's memory [bytes], where the system says it."""
    try:
        return float(os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (AttributeError, ValueError, OSError):
        return None


def check_simulation_size(plant: Plant, n_samples: float) -> None:
    """Refuse a simulation whose arrays would not fit in this machine's memory, before any
    is allocated (``simulate --fs 1e9`` ran into a MemoryError after allocating gigabytes).

    The simulator holds about ``8 (4 n_dof + 14)`` bytes per sample (states, inputs and
    the log's columns; measured 236 bytes per row for Table I, 4 degrees of freedom:
    ``python benchmarks/bench_memory.py``); more than 80 % of the machine's memory is
    refused.

    Parameters
    ----------
    plant : Plant
    n_samples : float
        Samples asked for (duration × rate).

    Raises
    ------
    ConfigError
        With the samples, the memory they need and the machine's.
    """
    need = float(n_samples) * 8.0 * (4 * plant.n_dof + 14)
    have = _physical_memory()
    if have is not None and need > 0.8 * have:
        raise ConfigError(f"simulation: {n_samples:.4g} samples need about {need / 1e9:.3g} GB, "
                          f"this machine has {have / 1e9:.3g} GB; shorten the duration or "
                          f"lower the rate")


def _checked_current(plant: Plant, current: ArrayLike, fs: float) -> np.ndarray:
    """The feed-forward current as a float array, refused by name where the plant, the
    rate or the current is not one the simulator takes."""
    if not isinstance(plant, Plant):
        raise ConfigError(f"plant: expected a Plant, found {type(plant).__name__}")
    if isinstance(fs, bool) or not isinstance(fs, (int, float)) or not (math.isfinite(fs) and fs > 0):
        raise ConfigError(f"fs: must be a finite number > 0, found {fs!r}")
    i_ff = np.asarray(current, dtype=float)
    if i_ff.ndim != 1:
        raise DataError(f"current: expected shape (N,), got {i_ff.shape}")
    if i_ff.size < 2:
        raise DataError(f"current: expected at least 2 samples, got {i_ff.size}")
    if not np.all(np.isfinite(i_ff)):
        raise DataError("current: contains NaN or inf")
    return i_ff


def _loop_law(plant: Plant, loop: PositionLoop | None, measurement: Measurement,
              i_ff: np.ndarray, t: np.ndarray) -> tuple[LoopLaw, np.ndarray, np.ndarray]:
    """The per-sample law (the loop's gains, the encoder's quantum, the friction outside
    the linear model) and the loop's position and speed references: the rigid body's
    response to the feed-forward current, plus the loop's speed ramp (zero references
    open loop)."""
    act, dt = plant.actuator, float(t[1] - t[0])
    ground = () if plant.chain is None else plant.chain.ground_coulomb
    friction = (act.coulomb_friction, act.offset, act.coulomb_asymmetry, act.viscous_asymmetry,
                ground)
    if loop is None:
        zero = np.zeros(t.size)
        return (LoopLaw(0.0, 0.0, math.inf, 0.0, measurement.encoder_resolution, *friction),
                zero, zero)
    law = LoopLaw(loop.kp, loop.kd, loop.i_max, math.exp(-loop.velocity_filter * dt),
                  measurement.encoder_resolution, *friction)
    theta_ref, omega_ref = _rigid_reference(i_ff, act.torque_constant / plant.total_inertia, dt)
    if loop.velocity_bias:
        bias_theta, bias_omega = _speed_ramp(t, loop.velocity_bias, loop.bias_ramp)
        theta_ref, omega_ref = theta_ref + bias_theta, omega_ref + bias_omega
    return law, theta_ref, omega_ref


def _run_blocks(ad: np.ndarray, bd: np.ndarray, bm: np.ndarray, law: LoopLaw, dt: float,
                state: np.ndarray, inputs: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The simulation block by block (:func:`_block_runner`): ``inputs`` per sample are
    the feed-forward current, the position and speed references and the external
    torques; the states after each sample (row k + 1: after sample k; the row's last two
    the quantised position and the loop's filtered speed), the current applied and the
    friction, each of N rows."""
    n_samples, nx = inputs.shape[0], state.size
    block = min(_BLOCK, n_samples)
    run_block = _block_runner(ad, bd, bm, law, dt, block, n_samples)
    n_blocks = -(-n_samples // block)
    # time on axis 0 throughout: a block of rows is CasADi's matrix of columns, in place
    w = np.zeros((n_blocks * block, inputs.shape[1]))
    w[:n_samples] = inputs
    q = law.quantum
    theta0_q = q * np.floor(state[0] / q + 0.5) if q > 0 else state[0]
    z = np.empty((n_blocks * block + 1, nx + 2))
    z[0] = np.concatenate([state, [theta0_q, 0.0]])
    applied = np.empty(n_blocks * block)
    fric = np.empty(n_blocks * block)
    for kb in range(n_blocks):
        sl = slice(kb * block, (kb + 1) * block)
        run_block(z[kb * block], w[sl], z[1 + kb * block:1 + (kb + 1) * block], applied[sl],
                  fric[sl])
    return z, applied[:n_samples], fric[:n_samples]


def simulate(
    plant: Plant,
    current: np.ndarray,
    fs: float,
    *,
    external: np.ndarray | Sequence[TorqueProfile] | None = None,
    loop: PositionLoop | None = None,
    measurement: Measurement = Measurement(),
    seed: int | None = None,
    x0: np.ndarray | None = None,
) -> SimulationResult:
    """Simulate the rig sample by sample (exact ZOH) and return the log with its truth.

    Parameters
    ----------
    plant : Plant
    current : ndarray, shape (N,)
        Open-loop motor current [A], or with ``loop`` the feed-forward current, one value
        per sample held over the interval that follows it.
    fs : float
        Sampling rate [Hz].
    external : ndarray of shape (N, n) or sequence of TorqueProfile, optional
        External torque on each chain mass [N·m] (None: none).
    loop : PositionLoop, optional
        Close a PD position loop on the motor (None = open loop).
    measurement : Measurement, optional
        Sensor models; ``Measurement.exact()`` for noise-free data. Default: 16384
        counts/rev encoder and 1 mA current noise.
    seed : int, optional
        Seed of the current-noise generator (``numpy.random.default_rng``).
    x0 : ndarray, shape (2(n+1),), optional
        Initial state (q, q̇); rest by default.

    Returns
    -------
    SimulationResult

    Raises
    ------
    ConfigError
        A plant that is not a Plant, a sampling rate that is not a finite number > 0, or a
        seed that is not an integer in [0, 2^63).
    DataError
        A current that is not a finite array of shape (N,), N >= 2, or external torques of
        the wrong shape.

    Examples
    --------
    >>> import numpy as np
    >>> from flexsense import PositionLoop, preset, simulate
    >>> plant = preset("table1")
    >>> run = simulate(plant, np.zeros(1000), 1000.0, loop=PositionLoop.for_plant(plant), seed=0)
    >>> run.theta.shape
    (1000, 4)
    """
    i_ff = _checked_current(plant, current, fs)
    if seed is not None and not (isinstance(seed, (int, np.integer)) and not isinstance(
            seed, bool) and 0 <= seed < 2**63):  # numpy's generator refuses it, less clearly
        raise ConfigError(f"seed: expected an integer in [0, 2^63), found {seed!r}")
    n_samples = i_ff.size
    check_simulation_size(plant, n_samples)
    dt = 1.0 / fs
    t = np.arange(n_samples) * dt
    n = plant.n_masses
    nx = 2 * plant.n_dof
    tau = _external_array(external, t, n)

    a, b = state_matrices(plant)
    ad, bd = discretize_state_space(a, b, dt)
    bm = bd[:, 0] / plant.actuator.torque_constant  # a unit torque on the motor, held
    law, theta_ref, omega_ref = _loop_law(plant, loop, measurement, i_ff, t)
    if x0 is None:
        state = np.zeros(nx)
    else:
        state = np.asarray(x0, dtype=float)
        if state.shape != (nx,):
            raise DataError(f"x0: expected shape ({nx},), got {state.shape}")

    z, applied, fric = _run_blocks(ad, bd, bm, law, dt, state,
                                   np.column_stack([i_ff, theta_ref, omega_ref, tau]))
    states = z[:n_samples, :nx]
    q = law.quantum
    # a state that overflows stays non-finite (A x carries it on): the last state and the
    # sums tell, and only then is the first such sample looked for
    if not (np.isfinite(z[n_samples - 1]).all() and math.isfinite(float(applied.sum()))
            and math.isfinite(float(fric.sum()))):  # checked before anything is built on it
        diverged = ~(np.isfinite(states).all(axis=1) & np.isfinite(applied) & np.isfinite(fric))
        k = int(np.argmax(diverged))
        raise NumericalError(f"the simulation diverged at sample {k} (t = {t[k]:.6g} s): the "
                             f"state is not finite; the plant at {fs:g} Hz overflows (check "
                             f"its inertias, stiffnesses and the current's amplitude)")

    size = plant.n_dof
    theta, omega = states[:, :size], states[:, size:]
    tau_ref = states @ output_matrix(plant)[2]  # zero for the unloaded actuator
    position = q * np.floor(theta[:, 0] / q + 0.5) if q > 0 else theta[:, 0].copy()
    rng = np.random.default_rng(seed)
    measured = applied + measurement.current_offset
    if measurement.current_noise > 0:
        measured = measured + rng.normal(0.0, measurement.current_noise, n_samples)
    return SimulationResult(
        time=t, current=measured, position=position, true_current=applied,
        theta=theta, omega=omega, tau_ref=tau_ref, tau_ext=tau, friction=fric,
        plant=plant, fs=float(fs),
    )
