"""A rig that is not flexsense's model: the verdict corpus's generator.

Written from the equations of motion, not from ``flexsense.plant``, and different from
the model the way a bench is:

- a finer integrator: the linear part advanced exactly over ``substeps`` sub-intervals of
  each sample, the friction re-evaluated on every one (the model holds it over a sample);
- Coulomb friction with stiction and a Stribeck dip (Karnopp: the motor sticks while the
  rest of its torque stays below the breakaway torque);
- a delay of the logged current behind the applied one (a fraction of a sample or more);
- AR(1) coloured current-sensor noise beside white noise; a floor-quantised encoder; the
  current sensor clipped at a level;
- a PD position loop, and external torques on chain masses.

Signs and units are those of flexsense's README: ``J_m θ̈_m = k_t i − B_m θ̇_m − friction −
τ_ref``, spring i joins mass i−1 (0 the motor) to mass i.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence

import numpy as np
import scipy.linalg
import scipy.signal


@dataclasses.dataclass(frozen=True)
class Rig:
    """A motor and a chain of ``len(inertias)`` masses (no chain: an axis alone)."""

    j_m: float
    k_t: float
    b_m: float = 0.0
    f_c: float = 0.0
    f_s: float = 0.0  # breakaway torque (>= f_c; 0: no stiction)
    v_s: float = 0.01  # Stribeck speed [rad/s]
    inertias: tuple[float, ...] = ()
    stiffness: tuple[float, ...] = ()
    damping: tuple[float, ...] = ()
    ground_damping: tuple[float, ...] = ()

    @property
    def n(self) -> int:
        return len(self.inertias)

    def matrices(self) -> tuple[np.ndarray, np.ndarray]:
        """Continuous A (2(n+1) square; angles then speeds) and the input columns
        (motor torque, then one per chain mass), linear friction included."""
        m = self.n + 1
        mass = np.diag([self.j_m, *self.inertias])
        stiff, damp = np.zeros((m, m)), np.zeros((m, m))
        for i in range(self.n):
            for mat, v in ((stiff, self.stiffness[i]), (damp, self.damping[i])):
                mat[i, i] += v
                mat[i + 1, i + 1] += v
                mat[i, i + 1] -= v
                mat[i + 1, i] -= v
        damp[0, 0] += self.b_m
        for i, g in enumerate(self.ground_damping):
            damp[i + 1, i + 1] += g
        inv = np.linalg.inv(mass)
        a = np.block([[np.zeros((m, m)), np.eye(m)], [-inv @ stiff, -inv @ damp]])
        b = np.vstack([np.zeros((m, m)), inv])
        return a, b


@dataclasses.dataclass(frozen=True)
class Sensors:
    """What the bench's logger does to the signals."""

    counts_per_rev: int = 16384
    white_noise: float = 1e-3  # A RMS
    coloured_noise: float = 0.0  # A RMS of an AR(1) noise
    pole: float = 0.95
    delay: float = 0.0  # s the logged current lags the applied one
    clip: float = math.inf  # A: the current sensor's range


def _friction(rig: Rig, v: float, drive: float, band: float) -> tuple[float, bool]:
    """Nonlinear motor friction (viscous B_m is in the linear part) and whether the motor
    sticks (Karnopp: within ``band`` of standstill while ``drive``, the motor's other
    torques, stays below the breakaway torque)."""
    breakaway = max(rig.f_s, rig.f_c)
    if abs(v) < band:
        if abs(drive) <= breakaway:
            return drive, True
        return math.copysign(rig.f_c, drive), False
    level = rig.f_c + (breakaway - rig.f_c) * math.exp(-(v / rig.v_s) ** 2)
    return math.copysign(level, v), False


# its options are keyword-only, as scipy's
def run(rig: Rig, current: np.ndarray, fs: float, *, sensors: Sensors = Sensors(),  # noqa: PLR0913
        external: Callable[[float], Sequence[float]] | None = None,
        loop: tuple[float, float, float] | None = None, substeps: int = 16,
        v0: float = 0.0, seed: int = 0) -> dict[str, np.ndarray]:
    """Simulate and log. ``loop`` = (kp [A/rad], kd [A s/rad], i_max [A]): a PD loop on
    the motor tracking the rigid trajectory of ``current`` (the feed-forward); ``v0``: a
    start at speed (every mass). Returns the log's columns (``time``, ``current``,
    ``position``) and the truth (``true_*``)."""
    a, b = rig.matrices()
    h = 1.0 / (fs * substeps)
    m = rig.n + 1
    big = scipy.linalg.expm(np.block([[a, b], [np.zeros((b.shape[1], a.shape[0] + b.shape[1]))]]) * h)
    ad, bd = big[:a.shape[0], :a.shape[0]], big[:a.shape[0], a.shape[0]:]
    n = current.size
    x = np.zeros(2 * m)
    x[m:] = v0
    total = rig.j_m + sum(rig.inertias)
    theta_ref = np.concatenate([[0.0], np.cumsum(np.cumsum(current * rig.k_t / total) / fs) / fs])[:n]
    theta_ref += v0 * np.arange(n) / fs
    applied, pos, ext_log = np.empty(n), np.empty((n, m)), np.zeros((n, max(rig.n, 1)))
    u = np.zeros(m)
    stiff_row = a[m, :] * rig.j_m  # -(k x) - (c v) row of the motor, times J_m
    band = max(rig.f_s, rig.f_c) / rig.j_m * h  # the speed friction changes in a sub-step
    for k in range(n):
        t = k / fs
        i_k = current[k]
        if loop is not None:
            kp, kd, i_max = loop
            v_ref = (theta_ref[min(k + 1, n - 1)] - theta_ref[max(k - 1, 0)]) * fs / 2
            i_k = float(np.clip(i_k + kp * (theta_ref[k] - x[0]) + kd * (v_ref - x[m]), -i_max, i_max))
        applied[k] = i_k
        pos[k] = x[:m]
        tau = list(external(t)) if external is not None else []
        if tau:
            ext_log[k, :len(tau)] = tau
        for _ in range(substeps):
            speed = float(x[m])
            # the drive decides only near standstill (and costs a product per sub-step)
            drive = (rig.k_t * i_k + float(stiff_row @ x) + rig.b_m * speed
                     if abs(speed) < band else 0.0)
            friction, stuck = _friction(rig, speed, drive, band)
            if stuck:
                x[m] = 0.0
            u[0] = rig.k_t * i_k - friction
            for j, v in enumerate(tau):
                u[j + 1] = v
            x = ad @ x + bd @ u
    return _logged(rig, applied, pos, ext_log, fs, sensors, seed)


def _logged(rig: Rig, applied: np.ndarray, pos: np.ndarray, ext: np.ndarray, fs: float,
            sensors: Sensors, seed: int) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    n = applied.size
    t = np.arange(n) / fs
    shift = sensors.delay * fs  # the logged current at t_k is the applied one at t_k - delay
    logged = np.interp(np.arange(n) - shift, np.arange(n), applied) if shift else applied.copy()
    logged = logged + sensors.white_noise * rng.standard_normal(n)
    if sensors.coloured_noise:
        e = scipy.signal.lfilter([1.0], [1.0, -sensors.pole], rng.standard_normal(n))
        logged = logged + sensors.coloured_noise * e / e.std()
    logged = np.clip(logged, -sensors.clip, sensors.clip)
    q = 2 * math.pi / sensors.counts_per_rev
    out = {"time": t, "current": logged, "position": np.floor(pos[:, 0] / q) * q,
           "true_current": applied}
    for i in range(rig.n):
        out[f"true_theta_{i + 1}"] = pos[:, i + 1]
        out[f"true_tau_ext_{i + 1}"] = ext[:, i]
    return out
