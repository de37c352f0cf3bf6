"""Experiment 2 by output error: the chain's k and c from its simulated reflected torque.

The chain alone, driven by the measured motor motion, is simulated and its reflected
torque matched to the one observed from the current (:func:`.chain.reflected_torque`).
Twist coordinates ``δ_i = θ_i − θ_m`` make this stable and well scaled: the chain is
anchored to the motor (no rigid-body drift) and driven by the motor's acceleration,
``J_i (δ̈_i + θ̈_m) = τ_i − τ_{i+1}``, ``τ_i = k_i (δ_{i−1} − δ_i) + c_i (δ̇_{i−1} − δ̇_i)``,
``δ_0 = 0``, ``τ_ref = τ_1``. No double integral of a noisy torque is formed, so neither the
drift nor the errors-in-variables bias of eq. 33 arise, and the resonances may be excited
(broadband logs work, and inform the fit best).

The motion is integrated with one classical Runge–Kutta step per sample, the motor
acceleration at the half step interpolated to fourth order like the integrator (a linear
interpolation biases k where the log has energy near ω·dt ≈ 0.5; see CHANGELOG.md); both
logs and model pass through the same zero-phase low-pass, so the comparison is
consistent. The unknowns are ``log k`` and ``log c`` (uniform: one scale on the plant's
relative profile; ``per_spring``: one per spring), so they stay positive, plus the
initial twist state. They are found by Levenberg–Marquardt (Gauss–Newton with damping)
on CasADi's forward-mode derivatives of the simulated torque, started from the
``corrected`` fit when the log allows it and from the plant file's values otherwise.
Samples where the motor stands still are left out of the residual: the Coulomb friction
of a stuck motor is not F_c·sign(θ̇).
"""

from __future__ import annotations

import dataclasses
import math
import time as _time
from collections.abc import Callable

import casadi as ca
import numpy as np

from ..errors import IdentificationError
from ..io.log import Log
from ..plant.parameters import Plant, require_chain
from .chain import (
    MAX_RESONANT_ENERGY,
    reflected_torque,
    require_free_chain,
    rigid_fit,
    rigid_mode_report,
)
from .regressors import default_bandwidth, motor_signals
from .results import FitSeries, IdentificationResult, SolverInfo

__all__ = ["identify_chain_model", "chain_torque_function", "midpoints"]

#: Levenberg–Marquardt: accepted iterations at most (the progress bar's length).
MAX_ITERATIONS = 40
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
#: Samples slower than this fraction of the top speed count as stuck (with Coulomb
#: friction their friction torque is unknown) and are left out of the residual.
_STANDSTILL_FRACTION = 0.02
#: Floor of the starting damping relative to the stiffness (log c needs c > 0).
_MIN_DAMPING_RATIO = 1e-6


def chain_torque_function(inertias: tuple[float, ...], dt: float, n_samples: int,
                          k_map: np.ndarray, c_map: np.ndarray, *,
                          gear_ratios: tuple[float, ...] | None = None) -> ca.Function:
    """CasADi function ``(q, x0, a, a_mid) -> (τ_ref (1, N), ∂τ_ref/∂[q; x0] (N, nq + 2n))``.

    ``q = (log k-scales, log c-scales)``; ``k = k_map @ exp(q_k)``, ``c = c_map @ exp(q_c)``
    with ``k_map`` (n, nq_k) and ``c_map`` (n, nq_c). ``a`` (1, N+1) is the motor
    acceleration at the samples, ``a_mid`` (1, N) half way between them. With gears the
    twist coordinates are ``δ_i = θ_i − θ_m / R_i`` (R_i the product of the ratios up to
    spring i), spring i twists by ``δ_{i−1}/r_i − δ_i`` and τ_ref is ``τ_1 / r_1``.

    Parameters
    ----------
    inertias : tuple of float
        J_1..J_n [kg·m²].
    dt : float
        Sample interval [s].
    n_samples : int
        N, the samples simulated.
    k_map, c_map : ndarray
        Maps from the scales to the per-spring stiffness and damping.
    gear_ratios : tuple of float, optional
        r_1..r_n (default none).

    Returns
    -------
    casadi.Function
    """
    n = len(inertias)
    gears = None if gear_ratios is None or all(r == 1.0 for r in gear_ratios) else gear_ratios
    # 1 / R_i, R_i the product of the ratios up to spring i (all 1 without gears)
    inv_reach = 1.0 / np.cumprod(gears) if gears is not None else np.ones(n)
    nqk, nqc = k_map.shape[1], c_map.shape[1]
    q = ca.SX.sym("q", nqk + nqc)
    k = ca.DM(k_map) @ ca.exp(q[:nqk])
    c = ca.DM(c_map) @ ca.exp(q[nqk:])
    x = ca.SX.sym("x", 2 * n)

    def spring_torques(xx: ca.SX) -> ca.SX:
        d, v = xx[:n], xx[n:]
        d_prev = ca.vertcat(0, *[d[i] for i in range(n - 1)])
        v_prev = ca.vertcat(0, *[v[i] for i in range(n - 1)])
        if gears is not None:  # the twist through each spring's gear
            g = ca.DM([1.0 / r for r in gears])
            return k * (d_prev * g - d) + c * (v_prev * g - v)
        return k * (d_prev - d) + c * (v_prev - v)

    def rhs(xx: ca.SX, a: ca.SX) -> ca.SX:
        tau = spring_torques(xx)
        if gears is not None:  # mass i−1 gets τ_i / r_i back
            tau_next = ca.vertcat(*[tau[i] / gears[i] for i in range(1, n)], 0)
            motor = a * ca.DM(inv_reach)
        else:
            tau_next = ca.vertcat(*[tau[i] for i in range(1, n)], 0)
            motor = a
        acc = (tau - tau_next) / ca.DM(inertias) - motor
        return ca.vertcat(xx[n:], acc)

    a0, am, a1 = ca.SX.sym("a0"), ca.SX.sym("am"), ca.SX.sym("a1")
    k1 = rhs(x, a0)
    k2 = rhs(x + dt / 2 * k1, am)
    k3 = rhs(x + dt / 2 * k2, am)
    k4 = rhs(x + dt * k3, a1)
    x_next = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    out = spring_torques(x)[0] / (gears[0] if gears is not None else 1.0)
    step = ca.Function("step", [x, a0, am, a1, q], [x_next, out])
    sim = step.mapaccum("sim", n_samples, [0], [0])
    qm = ca.MX.sym("q", q.shape[0])
    x0 = ca.MX.sym("x0", 2 * n)
    acc = ca.MX.sym("a", 1, n_samples + 1)
    mid = ca.MX.sym("m", 1, n_samples)
    _, tau = sim(x0, acc[:, :-1], mid, acc[:, 1:], ca.repmat(qm, 1, n_samples))
    z = ca.vertcat(qm, x0)
    return ca.Function("chain_torque", [qm, x0, acc, mid], [tau, ca.jacobian(tau.T, z)],
                       ["q", "x0", "a", "a_mid"], ["tau", "jac"])


def midpoints(a: np.ndarray) -> np.ndarray:
    """Values half way between samples, 4th-order (cubic) interpolation, shape (N−1,).

    Parameters
    ----------
    a : ndarray, shape (N,)

    Returns
    -------
    ndarray, shape (N−1,)
    """
    p = np.concatenate([[2 * a[0] - a[1]], a, [2 * a[-1] - a[-2]]])
    return (-p[:-3] + 9 * p[1:-2] + 9 * p[2:-1] - p[3:]) / 16


def identify_chain_model(plant: Plant, run: Log, *, per_spring: bool = False,
                         bandwidth: float | None = None,
                         progress: Callable[[int, float], None] | None = None
                         ) -> IdentificationResult:
    """Output-error identification of the chain's stiffness and damping (see module notes).

    Parameters
    ----------
    plant : Plant
        Identified actuator; chain inertias; the chain's k and c as relative profile and
        fallback starting point.
    run : Log
        Any log of the loaded actuator (rigid-mode or broadband).
    per_spring : bool
        One k and one c per spring instead of a scale on the plant's profile.
    bandwidth : float, optional
        Zero-phase low-pass [rad/s]; default :func:`.regressors.default_bandwidth`.
    progress : callable, optional
        Called after each accepted Levenberg–Marquardt iteration with its number and
        the residual sum of squares [N²·m²] (at most ``MAX_ITERATIONS`` = 40 calls).

    Returns
    -------
    IdentificationResult
        ``kind="chain"``, ``method="model"``: stiffness and damping per spring (tuples),
        their standard errors from the Gauss–Newton Jacobian, and the identified plant.

    Raises
    ------
    IdentificationError
        If the fit does not converge or the log does not inform the parameters, or a
        per-spring fit of a geared chain.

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
    require_free_chain(plant, gears=True)
    if per_spring and chain.is_geared:
        # measured on a 1:4 stage: k_2 +12 %, c_2 +48 %, with 95 % intervals excluding the truth
        raise IdentificationError(
            f"per spring, the springs behind a gear (gear_ratios {list(chain.gear_ratios)}) are "
            f"not told apart from the motor side: the fit would be wrong with tight intervals; "
            f"fit the uniform profile (no --per-spring)")
    n = chain.n
    bw = default_bandwidth(run.fs, plant=plant, current=run.current) if bandwidth is None else bandwidth
    sig = motor_signals(run, bw)
    tau_obs = reflected_torque(plant, sig)
    notes = []
    report = rigid_mode_report(plant, tau_obs, sig.dt)
    start = chain
    plain = not chain.is_geared  # the corrected fit's chain (friction to the frame refused)
    if plain and report["energy_above_resonance"] <= MAX_RESONANT_ENERGY:
        try:
            rigid = rigid_fit(plant, sig, method="corrected", tau=tau_obs, report=report)
            start = require_chain(rigid.plant, "the warm start")
            notes.append("started from the corrected rigid-mode fit")
        except IdentificationError:  # a rigid-mode log that shows no twist
            pass
    if start is chain:
        why = ("the log is not a rigid-mode log, so the corrected fit does not apply" if plain
               else "the corrected fit models no gears")
        notes.append(f"started from the plant file's stiffness and damping ({why})")
    if not plain:
        notes.append(f"the chain's gears {list(chain.gear_ratios)} are taken as known; k and "
                     f"c are in each spring's own (output) units")
    k0 = np.asarray(start.stiffness)
    c0 = np.maximum(np.asarray(start.damping), _MIN_DAMPING_RATIO * k0)
    if per_spring:
        k_map, c_map = np.diag(k0), np.diag(c0)
    else:
        k_map, c_map = k0[:, None], c0[:, None]
    nq = k_map.shape[1] + c_map.shape[1]

    n_s = sig.n_samples - 1
    fn = chain_torque_function(chain.inertias, sig.dt, n_s, k_map, c_map,
                               gear_ratios=chain.gear_ratios)
    acc = sig.acceleration[None, :]
    acc_mid = midpoints(sig.acceleration)[None, :]
    target = tau_obs[:n_s]
    speed = np.abs(sig.velocity[:n_s])
    stuck = _STANDSTILL_FRACTION * speed.max()
    mask = speed > stuck if plant.actuator.coulomb_friction > 0 else np.ones(n_s, bool)
    if mask.sum() < 10 * (nq + 2 * n):
        raise IdentificationError("the motor stands still for almost the whole log; excite it")

    q = np.zeros(nq)
    x0 = np.zeros(2 * n)
    dof = max(int(mask.sum()) - nq - 2 * n, 1)

    def evaluate(qv: np.ndarray, xv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        tau, jac = fn(qv, xv, acc, acc_mid)
        r = (np.asarray(tau).ravel() - target)[mask]
        return r, np.asarray(jac)[mask]

    t0 = _time.perf_counter()
    r, jac = evaluate(q, x0)
    cost = float(r @ r)
    lam = _LM_LAMBDA0
    status = "max_iter"
    iters = 0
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
            qn, xn = q + step[:nq], x0 + step[nq:]
            rn, jn = evaluate(qn, xn)
            cn = float(rn @ rn)
            if cn <= cost or lam > _LM_LAMBDA_MAX:
                break
            lam *= _LM_FACTOR
        if cn > cost:
            status = "stalled"
            break
        rel = (cost - cn) / max(cost, 1e-300)
        q, x0, r, jac, cost = qn, xn, rn, jn, cn
        lam = max(lam / _LM_FACTOR, _LM_LAMBDA_MIN)
        if progress is not None:
            progress(iters, cost)
        # converged when the step is insignificant against the parameters' own
        # uncertainty (so a direction the log does not inform stops, with a large stderr)
        se = np.sqrt(np.maximum(np.diag(np.linalg.pinv(jac.T @ jac)) * cost / dof, 0))[:nq]
        if rel < _REL_TOL or np.all(np.abs(step[:nq]) <= _STEP_IN_STDERR * se + 1e-9):
            status = "converged"
            break
    elapsed = _time.perf_counter() - t0
    if status != "converged":
        raise IdentificationError(
            f"the output-error fit did not converge ({status} after {iters} iterations); "
            f"start from better stiffness/damping values in the plant file or excite more")

    scale = np.sqrt(np.sum(jac**2, axis=0))
    js = jac / np.where(scale == 0, 1.0, scale)
    sv = np.linalg.svd(js, compute_uv=False)
    cond = float(sv[0] / sv[-1]) if sv[-1] > 0 else math.inf
    sigma2 = cost / dof
    cov_z = sigma2 * np.linalg.pinv(jac.T @ jac)
    k = k_map @ np.exp(q[:k_map.shape[1]])
    c = c_map @ np.exp(q[k_map.shape[1]:])
    # d value / d q = value (log parameters)
    sq = np.sqrt(np.maximum(np.diag(cov_z)[:nq], 0.0))
    k_err = k_map @ (np.exp(q[:k_map.shape[1]]) * sq[:k_map.shape[1]])
    c_err = c_map @ (np.exp(q[k_map.shape[1]:]) * sq[k_map.shape[1]:])
    uniform = not per_spring and chain.is_uniform
    fitted = dataclasses.replace(chain, stiffness=tuple(float(v) for v in k),
                                 damping=tuple(float(v) for v in c))
    rms = math.sqrt(cost / r.size)
    fit = 100.0 * (1.0 - math.sqrt(cost / float(target[mask] @ target[mask])))
    return IdentificationResult(
        kind="chain", method="model",
        parameters={"stiffness": tuple(map(float, k)), "damping": tuple(map(float, c))},
        stderr={"stiffness": tuple(map(float, k_err)), "damping": tuple(map(float, c_err))},
        is_uniform=uniform,
        rms_residual=rms, fit_percent=fit, condition_number=cond, n_samples=int(r.size),
        solver=SolverInfo("casadi-levenberg-marquardt", status, elapsed),
        plant=dataclasses.replace(plant, chain=fitted),
        details={"iterations": float(iters), "bandwidth": bw,
                 "start_stiffness": float(k0[0]), "start_damping": float(c0[0]),
                 "masked_samples": float((~mask).sum())},
        notes=tuple(notes),
        series=FitSeries(sig.time[:n_s][mask], target[mask], target[mask] + r,
                         "reflected torque [N m]"))
