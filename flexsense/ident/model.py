"""Experiment 2 by output error: the chain's parameters from its simulated outputs.

The chain alone, driven by the measured motor motion, is simulated and its outputs matched
to the log's: always the reflected torque observed from the current
(:func:`.chain.reflected_torque`), and every chain sensor the log has — the twist of an
encoder ``position_j`` against the motor (``θ_j − θ_m/R_j``) and the torque of a transducer
``shaft_torque_j``. Twist coordinates ``δ_i = θ_i − θ_m/R_i`` make this stable and well
scaled: the chain is anchored to the motor (no rigid-body drift) and driven by the motor's
acceleration and velocity,

``J_i (δ̈_i + θ̈_m/R_i) = τ_i − τ_{i+1}/r_{i+1} − g_i (δ̇_i + θ̇_m/R_i) + u_i``,
``τ_i = k_i (δ_{i−1}/r_i − δ_i) + c_i (δ̇_{i−1}/r_i − δ̇_i)``, ``δ_0 = 0``,
``τ_ref = τ_1 / r_1``,

with ``g_i`` the friction of mass i to the frame and ``u_i`` the known torques on it (a
logged ``load_torque_i``). No double integral of a noisy torque is formed, so neither the
drift nor the errors-in-variables bias of eq. 33 arise, and the resonances may be excited
(broadband logs work, and inform the fit best).

The motion is integrated by classical Runge–Kutta, one step per sample or more where the
chain's fastest mode needs them (``ω_max h ≤ 1``), the inputs between samples
interpolated to fourth order like the integrator (a linear interpolation biases k where
the log has energy near ω·dt ≈ 0.5; see CHANGELOG.md); the logs and the model pass
through the same zero-phase low-pass, so the comparison is consistent.

The unknowns (``free``) are log-scales of ``stiffness``, ``damping`` and, on request,
``ground_damping`` and ``inertias`` (uniform: one scale on the plant's relative profile;
``per_spring``: one per spring or mass), so they stay positive, plus the initial twist
state; the other parameters are taken from the plant as known. They are found by
Levenberg–Marquardt (Gauss–Newton with damping) on CasADi's forward-mode derivatives,
started from the ``corrected`` fit when the log allows it and from the plant file's values
otherwise. With several outputs each is weighted by the inverse of its own residual RMS,
re-estimated until the weights settle (maximum likelihood with an unknown noise level per
sensor). What the log does not determine — a scaled Jacobian with a condition number above
``MAX_CONDITION``, or a standard error above ``MAX_RELATIVE_ERROR`` (100 %) of the value —
is refused, naming the parameter (a fit that stalls far from the truth on a parameter the
log hardly informs otherwise returns the other parameters wrong with tight intervals:
measured with three per-mass ground dampings free, k_3 −89 % ± 0.7 %). Samples where the motor stands still
are left out of the residual: the Coulomb friction of a stuck motor is not F_c·sign(θ̇).
"""

from __future__ import annotations

import dataclasses
import math
import time as _time
from collections.abc import Callable, Sequence

import casadi as ca
import numpy as np

from ..dsp import zero_phase_lowpass
from ..errors import ConfigError, IdentificationError
from ..io.log import Log, sensor_targets
from ..plant.parameters import Chain, Plant, require_chain
from .chain import (
    MAX_RESONANT_ENERGY,
    reflected_torque,
    require_free_chain,
    rigid_fit,
    rigid_mode_report,
)
from .regressors import MotorSignals, default_bandwidth, motor_signals
from .results import FitSeries, IdentificationResult, SolverInfo

__all__ = ["identify_chain_model", "midpoints", "parse_free", "FREE_PARAMETERS", "DEFAULT_FREE"]

#: Chain parameters the model fit can estimate (``--free``), and those it does by default.
FREE_PARAMETERS = ("stiffness", "damping", "ground_damping", "inertias")
DEFAULT_FREE = ("stiffness", "damping")
#: Levenberg–Marquardt: accepted iterations at most per pass (the progress bar's length).
MAX_ITERATIONS = 40
#: Passes of output re-weighting at most (several outputs only).
_MAX_PASSES = 4
#: The weights have settled when none moves by more than this fraction.
_WEIGHT_TOL = 0.05
#: Trust region: the largest step of a log-parameter per iteration (a factor e^0.5).
_MAX_LOG_STEP = 0.5
#: Damping λ of the normal equations: start, factor per rejected/accepted step, range.
_LM_LAMBDA0 = 1e-3
_LM_FACTOR = 10.0
_LM_LAMBDA_MIN, _LM_LAMBDA_MAX = 1e-12, 1e10
#: Convergence: relative decrease of the cost, or every step within this fraction of the
#: parameter's own standard error (a direction the log does not inform stops there).
_REL_TOL = 1e-10
_STEP_IN_STDERR = 0.1
#: A scaled Jacobian worse conditioned than this does not determine its parameters; nor
#: does a fit whose standard error of a parameter exceeds this fraction of its value.
MAX_CONDITION = 1e8
MAX_RELATIVE_ERROR = 1.0
#: Samples slower than this fraction of the top speed count as stuck (with Coulomb
#: friction their friction torque is unknown) and are left out of the residual.
_STANDSTILL_FRACTION = 0.02
#: Floor of the starting damping relative to the stiffness (log c needs c > 0).
_MIN_DAMPING_RATIO = 1e-6
#: Runge–Kutta sub-steps: at most this ω_max·h per sub-step.
_MAX_OMEGA_H = 1.0

_SINGULAR = {"stiffness": "stiffness", "damping": "damping",
             "ground_damping": "ground_damping", "inertias": "inertia"}


@dataclasses.dataclass(frozen=True)
class _Family:
    """One kind of chain parameter in the fit: its values ``base @ exp(q)`` when free."""

    name: str
    values: np.ndarray          # the plant's (or start's) values, shape (n,)
    base: np.ndarray | None     # (n, nq) when free, None when known

    @property
    def size(self) -> int:
        return 0 if self.base is None else self.base.shape[1]


def _chain_outputs(chain: Chain, dt: float, n_samples: int, families: Sequence[_Family],
                          *, positions: Sequence[int] = (), shafts: Sequence[int] = (),
                          torques: Sequence[int] = (), ground: bool = False,
                          substeps: int = 1) -> ca.Function:
    """CasADi function ``(q, x0, u) -> (y (n_out, N), ∂vec(yᵀ)/∂[q; x0])``.

    ``q`` holds the free families' log-scales in ``families``' order. ``u`` has one column
    per sample: each input (the motor acceleration, then — with ``ground`` — the motor
    velocity, then the known torque on each mass of ``torques``) at the ``2 substeps + 1``
    instants ``t_k + j dt / (2 substeps)``. The outputs are the reflected torque, the twist
    of each mass of ``positions`` and the torque of each spring of ``shafts`` (1-based), at
    the samples.

    Parameters
    ----------
    chain : Chain
        Gears, and the known values of every family not free.
    dt : float
        Sample interval [s].
    n_samples : int
        N, the samples simulated.
    families : sequence of _Family
        ``stiffness``, ``damping``, ``ground_damping``, ``inertias``, in this order.
    positions, shafts, torques : sequence of int, optional
        Chain masses with an encoder, springs with a transducer, masses with a known torque.
    ground : bool, optional
        Whether the masses have friction to the frame (the motor velocity is an input).
    substeps : int, optional
        Runge–Kutta steps per sample.

    Returns
    -------
    casadi.Function
    """
    n = chain.n
    ratios = np.asarray(chain.gear_ratios)
    inv_reach = 1.0 / np.cumprod(ratios)  # 1 / R_i (all 1 without gears)
    q = ca.SX.sym("q", sum(f.size for f in families))
    values: dict[str, ca.SX] = {}
    at = 0
    for f in families:
        if f.base is None:
            values[f.name] = ca.SX(ca.DM(f.values))
        else:
            values[f.name] = ca.DM(f.base) @ ca.exp(q[at:at + f.size])
            at += f.size
    k, c, g, j = (values[name] for name in FREE_PARAMETERS)
    x = ca.SX.sym("x", 2 * n)
    n_in = 1 + ground + len(torques)
    width = 2 * substeps + 1
    u = ca.SX.sym("u", n_in * width)
    g_prev = ca.DM(1.0 / ratios)

    def spring_torques(xx: ca.SX) -> ca.SX:
        d, v = xx[:n], xx[n:]
        d_prev = ca.vertcat(0, *[d[i] for i in range(n - 1)])
        v_prev = ca.vertcat(0, *[v[i] for i in range(n - 1)])
        return k * (d_prev * g_prev - d) + c * (v_prev * g_prev - v)

    def rhs(xx: ca.SX, instant: int) -> ca.SX:
        inp = [u[s * width + instant] for s in range(n_in)]
        tau = spring_torques(xx)
        tau_next = ca.vertcat(*[tau[i] / ratios[i] for i in range(1, n)], 0)
        force = tau - tau_next
        if ground:
            force = force - g * (xx[n:] + inp[1] * ca.DM(inv_reach))
        for slot, mass in enumerate(torques):
            e = np.zeros(n)
            e[mass - 1] = 1.0
            force = force + ca.DM(e) * inp[1 + ground + slot]
        return ca.vertcat(xx[n:], force / j - inp[0] * ca.DM(inv_reach))

    h = dt / substeps
    xs = x
    for i in range(substeps):
        k1 = rhs(xs, 2 * i)
        k2 = rhs(xs + h / 2 * k1, 2 * i + 1)
        k3 = rhs(xs + h / 2 * k2, 2 * i + 1)
        k4 = rhs(xs + h * k3, 2 * i + 2)
        xs = xs + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    tau_x = spring_torques(x)
    out = ca.vertcat(tau_x[0] / ratios[0], *[x[m - 1] for m in positions],
                     *[tau_x[s - 1] for s in shafts])
    step = ca.Function("step", [x, u, q], [xs, out])
    sim = step.mapaccum("sim", n_samples, [0], [0])
    qm = ca.MX.sym("q", q.shape[0])
    x0 = ca.MX.sym("x0", 2 * n)
    um = ca.MX.sym("u", n_in * width, n_samples)
    _, y = sim(x0, um, ca.repmat(qm, 1, n_samples))
    z = ca.vertcat(qm, x0)
    return ca.Function("chain_outputs", [qm, x0, um], [y, ca.jacobian(ca.vec(y.T), z)],
                       ["q", "x0", "u"], ["y", "jac"])


def _interpolated(x: np.ndarray, substeps: int) -> np.ndarray:
    """``x`` (N+1 samples) at ``t_k + j dt/(2 substeps)``, j = 0..2·substeps, k < N, by the
    cubic through samples k−1..k+2 (ends extended linearly), shape (2 substeps + 1, N)."""
    p = np.concatenate([[2 * x[0] - x[1]], x, [2 * x[-1] - x[-2]]])
    rows = []
    for jj in range(2 * substeps + 1):
        f = jj / (2 * substeps)
        w = (-f * (f - 1) * (f - 2) / 6, (f + 1) * (f - 1) * (f - 2) / 2,
             -(f + 1) * f * (f - 2) / 2, (f + 1) * f * (f - 1) / 6)
        rows.append(w[0] * p[:-3] + w[1] * p[1:-2] + w[2] * p[2:-1] + w[3] * p[3:])
    return np.array(rows)


def midpoints(a: np.ndarray) -> np.ndarray:
    """Values half way between samples, 4th-order (cubic) interpolation, shape (N−1,).

    Parameters
    ----------
    a : ndarray, shape (N,)

    Returns
    -------
    ndarray, shape (N−1,)
    """
    return _interpolated(np.asarray(a, dtype=float), 1)[1]


def _substeps(chain: Chain, dt: float) -> int:
    """Runge–Kutta steps per sample for the chain anchored to the motor (ω_max h ≤ 1)."""
    n = chain.n
    r = np.asarray(chain.gear_ratios)
    stiff = np.zeros((n, n))
    for i, ki in enumerate(chain.stiffness):  # spring i+1: twist θ_{i}/r − θ_{i+1}
        stiff[i, i] += ki
        if i > 0:
            stiff[i - 1, i - 1] += ki / r[i] ** 2
            stiff[i - 1, i] -= ki / r[i]
            stiff[i, i - 1] -= ki / r[i]
    scale = 1.0 / np.sqrt(np.asarray(chain.inertias))
    omega = math.sqrt(max(float(np.linalg.eigvalsh(scale[:, None] * stiff * scale).max()), 0))
    return max(1, math.ceil(omega * dt / _MAX_OMEGA_H))


def parse_free(names: str | Sequence[str]) -> tuple[str, ...]:
    """The ``--free`` list checked: names of :data:`FREE_PARAMETERS`, each once.

    Parameters
    ----------
    names : str or sequence of str
        ``"stiffness,damping"`` or a list.

    Returns
    -------
    tuple of str
        In :data:`FREE_PARAMETERS` order.

    Raises
    ------
    ConfigError
        An unknown or repeated name, or an empty list.
    """
    items = [s.strip() for s in names.split(",")] if isinstance(names, str) else list(names)
    if not items or any(not isinstance(s, str) for s in items):
        raise ConfigError(f"free: expected a list of {', '.join(FREE_PARAMETERS)}, found "
                          f"{names!r}")
    for s in items:
        if s not in FREE_PARAMETERS:
            extra = (" (the Coulomb friction to the frame is taken from the plant; the model "
                     "fit does not estimate it)" if s == "ground_coulomb" else "")
            raise ConfigError(f"free: expected names among {', '.join(FREE_PARAMETERS)}, "
                              f"found {s!r}{extra}")
    if len(set(items)) != len(items):
        raise ConfigError(f"free: each name once, found {items!r}")
    return tuple(s for s in FREE_PARAMETERS if s in items)


def _families(plant: Plant, start: Chain, free: tuple[str, ...], per_spring: bool
              ) -> list[_Family]:
    """The four families with their starting values, a base for each free one."""
    k0 = np.asarray(start.stiffness)
    start_values = {
        "stiffness": k0,
        "damping": np.maximum(np.asarray(start.damping), _MIN_DAMPING_RATIO * k0),
        "ground_damping": np.asarray(start.ground_damping),
        "inertias": np.asarray(start.inertias),
    }
    if "ground_damping" in free and not np.all(start_values["ground_damping"] > 0):
        # log g needs g > 0: start where unknown at the motor's own viscous friction
        b_m = plant.actuator.viscous.mean
        floor = b_m if b_m > 0 else float(_MIN_DAMPING_RATIO * k0.mean())
        start_values["ground_damping"] = np.where(start_values["ground_damping"] > 0,
                                                  start_values["ground_damping"], floor)
    out = []
    for name in FREE_PARAMETERS:
        v = start_values[name]
        base = None
        if name in free:
            base = np.diag(v) if per_spring else v[:, None]
        out.append(_Family(name, v, base))
    return out


def _sensor_outputs(run: Log, chain: Chain) -> tuple[list[int], list[int], list[int]]:
    """Chain masses with an encoder, springs with a transducer, masses with a known load."""
    targets = sensor_targets(run.sensor_names, chain.n, run.source)
    pick = {kind: sorted(i for name, (kd, i) in targets.items() if kd == kind)
            for kind in ("position", "shaft_torque", "load_torque")}
    return pick["position"], pick["shaft_torque"], pick["load_torque"]


def _filtered(x: np.ndarray, sig: MotorSignals) -> np.ndarray:
    """A log column through the motor signals' zero-phase low-pass, at their samples."""
    y = zero_phase_lowpass(x, sig.bandwidth, sig.dt, order=4)
    return y[sig.first:sig.first + sig.time.size]


def _refuse_unidentifiable(jac: np.ndarray, labels: list[str], when: str) -> float:
    """The scaled Jacobian's condition number; exit 4 naming the least-determined
    parameter when it exceeds :data:`MAX_CONDITION`."""
    scale = np.sqrt(np.sum(jac**2, axis=0))
    if np.any(scale == 0):
        worst = labels[int(np.argmin(scale))]
        raise IdentificationError(f"the log does not determine {worst} {when}: the outputs "
                                  f"do not depend on it; fix it in the plant (drop it from "
                                  f"--free) or add a sensor near it")
    _, sv, vt = np.linalg.svd(jac / scale, full_matrices=False)
    cond = float(sv[0] / sv[-1]) if sv[-1] > 0 else math.inf
    if cond > MAX_CONDITION:
        worst = labels[int(np.argmax(np.abs(vt[-1])))]
        raise IdentificationError(
            f"the log does not determine {worst} {when} (condition number {cond:.3g} > "
            f"{MAX_CONDITION:.0e}): fix it in the plant (drop it from --free), excite more or "
            f"add a sensor near it")
    return cond


def _weighted(jac: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """Per-output Jacobian (n_out, M, nz) weighted and stacked to (n_out M, nz)."""
    return (jac * weights[:, None, None]).reshape(-1, jac.shape[-1])


def _levenberg_marquardt(evaluate: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]],
                         z: np.ndarray, weights: np.ndarray, nq: int, dof: int,
                         progress: Callable[[int, float], None] | None, done: int
                         ) -> tuple[np.ndarray, str, int]:
    """Levenberg–Marquardt on the weighted residuals from ``z``: the end point, the status
    (``converged``, ``stalled``, ``max_iter``) and the accepted iterations."""
    def weighted(zz: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        raw, jac = evaluate(zz)
        r = (raw * weights[:, None]).ravel()
        return r, _weighted(jac, weights), float(r @ r)

    r, jac, cost = weighted(z)
    lam = _LM_LAMBDA0
    for iters in range(1, MAX_ITERATIONS + 1):
        scale = np.sqrt(np.sum(jac**2, axis=0))
        scale[scale == 0] = 1.0
        js = jac / scale
        h = js.T @ js
        g = js.T @ r
        while True:
            step = -np.linalg.solve(h + lam * np.diag(np.diag(h)), g) / scale
            big = np.max(np.abs(step[:nq]))
            if big > _MAX_LOG_STEP:  # trust region: at most a factor e^0.5 per iteration
                step = step * (_MAX_LOG_STEP / big)
            rn, jn, cn = weighted(z + step)
            if cn <= cost or lam > _LM_LAMBDA_MAX:
                break
            lam *= _LM_FACTOR
        if cn > cost:
            return z, "stalled", iters - 1
        rel = (cost - cn) / max(cost, 1e-300)
        z, r, jac, cost = z + step, rn, jn, cn
        lam = max(lam / _LM_FACTOR, _LM_LAMBDA_MIN)
        if progress is not None:
            progress(done + iters, cost)
        # converged when the step is insignificant against the parameters' own
        # uncertainty (so a direction the log does not inform stops, with a large stderr)
        se = np.sqrt(np.maximum(np.diag(np.linalg.pinv(jac.T @ jac)) * cost / dof, 0))[:nq]
        if rel < _REL_TOL or np.all(np.abs(step[:nq]) <= _STEP_IN_STDERR * se + 1e-9):
            return z, "converged", iters
    return z, "max_iter", MAX_ITERATIONS


def identify_chain_model(plant: Plant, run: Log, *, per_spring: bool = False,
                         bandwidth: float | None = None,
                         free: Sequence[str] = DEFAULT_FREE,
                         progress: Callable[[int, float], None] | None = None
                         ) -> IdentificationResult:
    """Output-error identification of the chain's parameters (see module notes).

    Parameters
    ----------
    plant : Plant
        Identified actuator; the chain's known parameters, and the relative profile and
        fallback starting point of the free ones.
    run : Log
        Any log of the loaded actuator (rigid-mode or broadband); its ``position_j`` and
        ``shaft_torque_j`` columns are fitted as further outputs, its ``load_torque_j``
        columns taken as known inputs.
    per_spring : bool
        One value per spring (or mass) of each free parameter instead of a scale on the
        plant's profile.
    bandwidth : float, optional
        Zero-phase low-pass [rad/s]; default :func:`.regressors.default_bandwidth`.
    free : sequence of str, optional
        The parameters estimated, among :data:`FREE_PARAMETERS` (default stiffness and
        damping; the rest are taken from the plant as known).
    progress : callable, optional
        Called after each accepted Levenberg–Marquardt iteration with its number and
        the weighted residual sum of squares (at most ``MAX_ITERATIONS`` = 40 calls per
        weighting pass).

    Returns
    -------
    IdentificationResult
        ``kind="chain"``, ``method="model"``: each free parameter per spring or mass
        (tuples), their standard errors from the Gauss–Newton Jacobian, and the identified
        plant; ``details`` holds the fit of every output (``fit_position_3`` …).

    Raises
    ------
    IdentificationError
        If the fit does not converge, the log does not determine a free parameter, or a
        per-spring fit of a geared chain without a sensor behind the gear.
    ConfigError
        A ``free`` name that is not a chain parameter.

    Examples
    --------
    >>> from flexsense import (PositionLoop, identify_chain_model, log_from_simulation,
    ...                        multisine, preset, simulate)
    >>> from flexsense.plant import starting_guess
    >>> true = preset("table1")
    >>> current = multisine(10.0, 1000.0, 0.3, (1.0, 300.0))
    >>> loop = PositionLoop.for_plant(true, velocity_bias=80.0)
    >>> log = log_from_simulation(simulate(true, current, 1000.0, loop=loop, seed=1))[3000:]
    >>> result = identify_chain_model(starting_guess(true), log)
    >>> bool(abs(result.parameters["stiffness"][0] / 1.2 - 1) < 0.005)
    True
    """
    chain = require_chain(plant, "chain identification")
    require_free_chain(plant, gears=True, ground=True)
    free = parse_free(free)
    n = chain.n
    positions, shafts, loads = _sensor_outputs(run, chain)
    first_gear = next((i + 1 for i, r in enumerate(chain.gear_ratios) if r != 1.0), 0)
    behind = [m for m in positions + shafts if first_gear and m >= first_gear]
    if per_spring and chain.is_geared and not behind:
        # measured on a 1:4 stage: k_2 +12 %, c_2 +48 %, with 95 % intervals excluding the truth
        raise IdentificationError(
            f"per spring, the springs behind a gear (gear_ratios {list(chain.gear_ratios)}) are "
            f"not told apart from the motor side: the fit would be wrong with tight intervals; "
            f"fit the uniform profile (no --per-spring), or log an encoder or a torque "
            f"transducer behind the gear")
    bw = default_bandwidth(run.fs, plant=plant, current=run.current) if bandwidth is None else bandwidth
    sig = motor_signals(run, bw)
    tau_obs = reflected_torque(plant, sig)
    notes = []
    report = rigid_mode_report(plant, tau_obs, sig.dt)
    start = chain
    plain = chain.is_free and not chain.is_geared  # the corrected fit's chain
    if plain and report["energy_above_resonance"] <= MAX_RESONANT_ENERGY:
        try:
            rigid = rigid_fit(plant, sig, method="corrected", tau=tau_obs, report=report)
            start = require_chain(rigid.plant, "the warm start")
            notes.append("started from the corrected rigid-mode fit")
        except IdentificationError:  # a rigid-mode log that shows no twist
            pass
    if start is chain:
        why = ("the log is not a rigid-mode log, so the corrected fit does not apply" if plain
               else "the corrected fit models neither gears nor friction to the frame")
        notes.append(f"started from the plant file's values ({why})")
    if chain.is_geared:
        notes.append(f"the chain's gears {list(chain.gear_ratios)} are taken as known; every "
                     f"parameter is in its own mass's (output) units")
    known = [f for f in FREE_PARAMETERS if f not in free
             and (f != "ground_damping" or any(chain.ground_damping))]
    known += ["ground_coulomb"] if chain.has_ground_coulomb else []
    notes.append(f"estimated: {', '.join(free)}; taken from the plant: {', '.join(known)}")
    if positions or shafts:
        notes.append("outputs fitted beside the reflected torque: " + ", ".join(
            [f"position_{m}" for m in positions] + [f"shaft_torque_{s}" for s in shafts]))
    if loads:
        notes.append("known inputs: " + ", ".join(f"load_torque_{m}" for m in loads))
    families = _families(plant, start, free, per_spring)
    labels = [f"{_SINGULAR[f.name]} {i + 1}" if f.size > 1 else f.name
              for f in families for i in range(f.size)]
    labels += [f"the initial state {i + 1}" for i in range(2 * n)]
    nq = sum(f.size for f in families)

    n_s = sig.time.size - 1
    ground = any(chain.ground_damping) or "ground_damping" in free
    substeps = _substeps(start, sig.dt)
    if substeps > 1:
        notes.append(f"{substeps} Runge-Kutta steps per sample (the chain's fastest mode)")
    # known torques: the logged loads, and the Coulomb friction to the frame in the motor's
    # direction (the sign through the same low-pass as every other signal)
    torques = sorted(set(loads) | {m for m, f in enumerate(chain.ground_coulomb, 1) if f > 0})
    fn = _chain_outputs(chain, sig.dt, n_s, families, positions=positions, shafts=shafts,
                        torques=torques, ground=ground, substeps=substeps)
    inputs = [sig.acceleration] + ([sig.velocity] if ground else [])
    inputs += [(_filtered(run.sensors[f"load_torque_{m}"], sig) if m in loads else 0.0)
               - chain.ground_coulomb[m - 1] * sig.friction_sign for m in torques]
    u = np.vstack([_interpolated(s, substeps) for s in inputs])
    reach = np.cumprod(chain.gear_ratios)
    targets = [tau_obs[:n_s]]
    for m in positions:  # the measured twist δ_m = θ_m − θ_motor / R_m
        twist = run.sensors[f"position_{m}"] - run.position / reach[m - 1]
        targets.append(_filtered(twist, sig)[:n_s])
    targets += [_filtered(run.sensors[f"shaft_torque_{s}"], sig)[:n_s] for s in shafts]
    target = np.array(targets)
    speed = np.abs(sig.velocity[:n_s])
    stuck = _STANDSTILL_FRACTION * speed.max()
    mask = speed > stuck if plant.actuator.coulomb.mean > 0 else np.ones(n_s, bool)
    if mask.sum() < 10 * (nq + 2 * n):
        raise IdentificationError("the motor stands still for almost the whole log; excite it")
    n_out = target.shape[0]
    q = np.zeros(nq)
    x0 = np.zeros(2 * n)
    for slot, m in enumerate(positions):  # start each measured twist where the log does
        x0[m - 1] = target[1 + slot, 0]
    dof = max(n_out * int(mask.sum()) - nq - 2 * n, 1)

    def evaluate(z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Raw residuals (n_out, M) and their Jacobian (n_out, M, nz) at z = [q; x0]."""
        y, jac = fn(z[:nq], z[nq:], u)
        res = (np.asarray(y) - target)[:, mask]
        return res, np.asarray(jac).reshape(n_out, n_s, -1)[:, mask]

    t0 = _time.perf_counter()
    z = np.concatenate([np.zeros(nq), x0])
    # the reflected torque alone first (the fit of one output, whose cost surface is the
    # smoothest), then every output, each weighted by its own residual RMS until settled
    weights = np.zeros(n_out)
    weights[0] = 1.0 / max(float(target[0, mask].std()), 1e-300)
    at_start = evaluate(z)
    _refuse_unidentifiable(_weighted(at_start[1], np.ones(n_out) / np.maximum(
        target[:, mask].std(axis=1), 1e-300)), labels, "at the start")
    total_iters = passes = 0
    status = "converged"
    for passes in range(1, (_MAX_PASSES if n_out > 1 else 1) + 1):
        z, status, iters = _levenberg_marquardt(evaluate, z, weights, nq, dof, progress,
                                                total_iters)
        total_iters += iters
        if status != "converged" or n_out == 1:
            break
        rms = np.sqrt(np.mean(evaluate(z)[0] ** 2, axis=1))
        new = 1.0 / np.maximum(rms, 1e-300)
        settled = passes > 1 and bool(np.all(np.abs(new / weights - 1) <= _WEIGHT_TOL))
        weights = new
        if settled:
            break
    elapsed = _time.perf_counter() - t0
    if status != "converged":
        raise IdentificationError(
            f"the output-error fit did not converge ({status} after {total_iters} "
            f"iterations); start from better values in the plant file or excite more")
    q = z[:nq]
    raw, raw_jac = evaluate(z)
    r = (raw * weights[:, None]).ravel()
    jac = _weighted(raw_jac, weights)
    cond = _refuse_unidentifiable(jac, labels, "at the optimum")

    cost = float(r @ r)
    cov_z = cost / dof * np.linalg.pinv(jac.T @ jac)
    sq = np.sqrt(np.maximum(np.diag(cov_z)[:nq], 0.0))
    if sq.size and sq.max() > MAX_RELATIVE_ERROR:  # the relative error of a log-parameter
        worst = int(np.argmax(sq))
        raise IdentificationError(
            f"the log does not determine {labels[worst]} (its standard error is "
            f"{100 * sq[worst]:.0f} % of its value): fix it in the plant (drop it from --free), "
            f"fit the uniform profile, excite more or add a sensor near it")
    estimates, errors, at = {}, {}, 0
    fitted_values = {}
    for f in families:
        if f.base is None:
            fitted_values[f.name] = f.values
            continue
        e = np.exp(q[at:at + f.size])
        fitted_values[f.name] = f.base @ e
        estimates[f.name] = tuple(map(float, fitted_values[f.name]))
        # d value / d q = value (log parameters)
        errors[f.name] = tuple(map(float, f.base @ (e * sq[at:at + f.size])))
        at += f.size
    fitted = Chain(inertias=tuple(map(float, fitted_values["inertias"])),
                   stiffness=tuple(map(float, fitted_values["stiffness"])),
                   damping=tuple(map(float, fitted_values["damping"])),
                   ground_damping=tuple(map(float, fitted_values["ground_damping"]
                                            if "ground_damping" in free
                                            else chain.ground_damping)),
                   gear_ratios=chain.gear_ratios)
    uniform = not per_spring and all(len(set(v)) == 1 for v in estimates.values())
    res = raw
    meas = target[:, mask]
    fits = 100.0 * (1.0 - np.sqrt(np.sum(res**2, axis=1) / np.sum(meas**2, axis=1)))
    names = ["reflected_torque"] + [f"position_{m}" for m in positions] + [
        f"shaft_torque_{s}" for s in shafts]
    details = {"iterations": float(total_iters), "bandwidth": bw,
               "start_stiffness": float(families[0].values[0]),
               "start_damping": float(families[1].values[0]),
               "masked_samples": float((~mask).sum()), "substeps": float(substeps),
               "weighting_passes": float(passes)}
    if n_out > 1:
        details.update({f"fit_{nm}": float(v) for nm, v in zip(names, fits)})
    return IdentificationResult(
        kind="chain", method="model", parameters=estimates, stderr=errors,
        is_uniform=uniform,
        rms_residual=math.sqrt(float(res[0] @ res[0]) / res.shape[1]),
        fit_percent=float(fits[0]), condition_number=cond, n_samples=int(mask.sum()),
        solver=SolverInfo("casadi-levenberg-marquardt", status, elapsed),
        plant=dataclasses.replace(plant, chain=fitted),
        details=details, notes=tuple(notes),
        series=FitSeries(sig.time[:n_s][mask], meas[0], meas[0] + res[0],
                         "reflected torque [N m]"))
