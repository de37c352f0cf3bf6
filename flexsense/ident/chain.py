"""Experiment 2: stiffness and damping from a rigid-mode log.

The paper balances the chain's torque (eq. 31), assumes the masses move together
(eq. 32), integrates τ̂_ref twice for that common motion (eq. 33), writes the twist
regression (eq. 34) in matrix form (eq. 35) and solves it by pseudo-inverse (eq. 36);
τ̂_ref is the reflected-torque estimate of eq. 29 from the identified actuator.

``paper``
    Eq. 35 as written: ``τ̂_ref = k (θ_m − θ̂) + c (θ̇_m − θ̂̇)`` with the rigid motion of
    eq. 33, ``θ̂ = ∬ τ̂_ref/ΣJ + c_1 t + c_2``. The unknown integration constants are
    estimated in the same least squares (docs/conventions.md, "What the paper leaves out", 3): with ``Φ = ∬ τ̂_ref/ΣJ``,
    ``τ̂_ref = k (θ_m − Φ) + c (θ̇_m − Φ̇) + β_1 t + β_0`` is linear in (k, c, β_1, β_0),
    and ``c_1 = −β_1/k``, ``c_2 = −(β_0 + c c_1)/k``. k > 0 and c >= 0 are constraints.
    τ̂_ref comes from the log's current and motion and the plant's actuator
    (experiment 1): ``τ̂_ref = k_t i − J_m θ̈ − B_m θ̇ − F_c sign θ̇ − offset``.

``corrected``
    The same fit measures the compliance between the motor and the chain's centre of
    inertia, not the first spring (docs/conventions.md, "What the paper leaves out", 2).
    The symbolic model's quasi-static
    compliance ``C_k(p)`` turns it into the chain's stiffness: with the plant's relative
    stiffness profile ``r`` (uniform by default), ``k_1 = k_fit · C_k(r)`` and the same for
    the damping (factor ≈ 1.61 on Table I inertias). That factor is exact as ω → 0; at the
    log's own frequencies the chain does not quite move quasi-statically, so the same fit
    is run once more on the exact response of the corrected chain to the log's motor
    motion (:func:`chain_response`), and the ratio true/fitted is applied as a second,
    dynamic factor.

    It also fits only in the band the excitation occupies: both sides of eq. 35 pass the
    same zero-phase high-pass, which removes the random walk that the double integral of
    eq. 33 makes of sensor noise (the regressors ``t``, ``1`` absorb only its linear part).
    What remains is an errors-in-variables bias: Φ integrates the same noise τ̂_ref
    carries, so plain least squares biases k low by roughly the noise-to-signal power
    ratio in the band. ``corrected`` therefore solves eq. 35 by instrumental variables
    (two-stage least squares, :func:`.lsq.compress_instrumented`, bounds as before): the
    twist's instrument is the motor's acceleration (quasi-statically the twist is
    ΣJ θ̈/k, and θ̈ comes from the encoder alone), the damping column is its own (the
    figures that decided it are in CHANGELOG.md). The damping (at 1 rad/s its torque is a
    fraction of a percent of τ_ref) stays poorly determined at realistic noise; ``model``
    has neither problem.

Both check the excitation first: the fraction of τ̂_ref's energy above the first
resonance (motor clamped, the lowest flexible frequency) must stay below 1 %, else the
rigid-body assumption of eq. 32 does not hold and the fit is refused (exit 4) with the
band to excite in; the fraction above a fifth of that resonance (where the quasi-static
error reaches ≈ 4 %) is reported.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import scipy.integrate
import scipy.signal

from ..dsp import zero_phase_highpass
from ..errors import ConfigError, IdentificationError
from ..io.log import Log
from ..plant.linear import mass_damping_stiffness, modes, parameter_vector
from ..plant.parameters import Actuator, Chain, Plant, require_chain
from ..plant.symbolic import SymbolicPlant
from ..records import Finding
from .agreement import agreement
from .diagnostics import FitFigures, diagnose, frf_check, reversal_check
from .frf import spectral_lines
from .lsq import (
    LeastSquaresSolution,
    block_length,
    compress,
    compress_instrumented,
    solve_bounded,
    with_residuals_of,
)
from .regressors import MotorSignals, default_bandwidth, motor_signals
from .results import FitSeries, IdentificationResult, SolverInfo

__all__ = ["identify_chain", "rigid_fit", "reflected_torque", "excitation_report",
           "rigid_mode_report", "chain_method", "AUTO_ROWS", "correction_factors",
           "chain_response", "MAX_RESONANT_ENERGY",
           "require_free_chain"]

MAX_RESONANT_ENERGY = 0.01


def reflected_torque(plant: Plant, sig: MotorSignals) -> np.ndarray:
    """τ̂_ref from the motor signals and the (identified) actuator [N·m], shape (M,).

    Parameters
    ----------
    plant : Plant
        Its actuator gives k_t, J_m, B_m, F_c and the offset.
    sig : MotorSignals

    Returns
    -------
    ndarray, shape (M,)
        ``k_t i − J_m θ̈ − B_m θ̇ − F_c sign θ̇ − offset`` (eq. 30 without the low-pass);
        with friction per direction, B_m± and F_c± on the same filtered regressors as
        the actuator's fit (:func:`flexsense.ident.identify_actuator`).
    """
    a = plant.actuator
    base = a.torque_constant * sig.current - a.inertia * sig.acceleration - a.offset
    if a.is_symmetric:
        return np.asarray(base - a.viscous_friction * sig.velocity - a.coulomb_friction * sig.friction_sign)
    w, up = sig.velocity, sig.moving_positive
    b, f = a.viscous, a.coulomb
    return np.asarray(base - b.positive * np.where(w > 0, w, 0.0)
                      - b.negative * np.where(w < 0, w, 0.0)
                      - f.positive * up + f.negative * (up - sig.friction_sign))


def excitation_report(tau: np.ndarray, dt: float, omega_1: float) -> dict[str, float]:
    """Energy fractions of ``tau`` (mean removed) above ω_1 and above ω_1/5.

    Parameters
    ----------
    tau : ndarray, shape (M,)
        A reflected torque [N·m].
    dt : float
        Sample interval [s].
    omega_1 : float
        The first clamped resonance [rad/s].

    Returns
    -------
    dict of str to float
        ``first_resonance``, ``energy_above_resonance``, ``quasi_static_limit`` (ω_1/5)
        and ``energy_above_quasi_static_limit``.
    """
    x = tau - tau.mean()
    spec = np.abs(np.fft.rfft(x)) ** 2
    w = 2 * math.pi * np.fft.rfftfreq(x.size, dt)
    total = float(spec.sum())

    def share(above: float) -> float:  # NaN for a τ̂_ref without content
        return float(spec[w >= above].sum()) / total if total > 0 else math.nan

    return {"first_resonance": omega_1, "energy_above_resonance": share(omega_1),
            "quasi_static_limit": omega_1 / 5,
            "energy_above_quasi_static_limit": share(omega_1 / 5)}


def _profile(chain: Chain) -> tuple[np.ndarray, np.ndarray]:
    k = np.asarray(chain.stiffness)
    c = np.asarray(chain.damping)
    return k / k[0], (c / c[0] if c[0] > 0 else np.ones_like(c))


def correction_factors(plant: Plant, chain: Chain) -> tuple[float, float]:
    """(k_1/k_fit, c_1/c_fit) from the symbolic quasi-static compliance of ``plant``
    whose chain is ``chain``.

    Parameters
    ----------
    plant : Plant
    chain : Chain
        Its chain (the inertias and the relative stiffness/damping profile).

    Returns
    -------
    (float, float)
        The stiffness and damping factors (≈ 1.61 on Table I inertias).
    """
    rk, rc = _profile(chain)
    unit = dataclasses.replace(plant, chain=Chain(chain.inertias, tuple(rk), tuple(rc)))
    ck, cc = SymbolicPlant(plant.n_masses).compliance(parameter_vector(unit))
    return float(ck), float(cc)


def _detrend(cols: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Residuals of each column after its least-squares line in t, and the lines'
    coefficients (slope, intercept), computed with centred t (exact, well conditioned)."""
    tm = t.mean()
    tc = t - tm
    means = cols.mean(axis=0)
    slope = tc @ (cols - means) / (tc @ tc)
    resid = cols - means - np.outer(tc, slope)
    return resid, np.vstack([slope, means - slope * tm])


def _highpass_corner(tau: np.ndarray, dt: float) -> float:
    """Half the frequency below which 2 % of τ̂_ref's (detrended) energy lies [rad/s]."""
    spec = np.abs(np.fft.rfft(tau)) ** 2
    w = 2 * math.pi * np.fft.rfftfreq(tau.size, dt)
    if not spec[1:].sum() > 0:  # a constant τ̂_ref: nothing to keep above a corner
        return 0.0
    cum = np.cumsum(spec[1:]) / spec[1:].sum()
    return float(w[1:][np.searchsorted(cum, 0.02)] / 2)


def _checked_chain(plant: Plant, method: str) -> Chain:
    """The plant's chain, checked once per identification, and the method."""
    if method not in ("paper", "corrected"):
        raise ConfigError(f"method: expected 'paper' or 'corrected', found {method!r}")
    return require_chain(plant, "chain identification")


def identify_chain(plant: Plant, run: Log, *, method: str = "corrected",
                   bandwidth: float | None = None,
                   highpass: float | None = None) -> IdentificationResult:
    """Identify the chain's stiffness and damping (``paper`` or ``corrected``; for
    ``model`` see :func:`flexsense.ident.model.identify_chain_model`).

    Parameters
    ----------
    plant : Plant
        The actuator as identified in experiment 1, the chain's inertias (and, for a
        non-uniform chain, its relative stiffness/damping profile).
    run : Log
        A rigid-mode log.
    method : {"paper", "corrected"}
    bandwidth : float, optional
        Zero-phase low-pass [rad/s] (default :func:`.regressors.default_bandwidth`).
    highpass : float, optional
        ``corrected`` only: corner of the zero-phase high-pass applied to both sides of
        eq. 35 [rad/s]; 0 for none; default half the frequency below which 2 % of the
        reflected torque's energy lies.

    Returns
    -------
    IdentificationResult
        ``kind="chain"``, stiffness and damping per spring (tuples; ``is_uniform`` for a
        uniform chain), the identified plant, and in ``details`` the raw fit (``k_fit``,
        ``c_fit``), the integration constants c1, c2 of eq. 33 and the correction factors.

    Raises
    ------
    IdentificationError
        The log excites the resonances, the regressors are rank-deficient, the solver
        fails, or the chain has friction to the frame or gears (not modelled here).

    Examples
    --------
    >>> from flexsense import (PositionLoop, identify_chain, log_from_simulation, preset,
    ...                        rigid_excitation, simulate)
    >>> true = preset("table1")
    >>> current, _ = rigid_excitation(true, 30.0, 1000.0, 2.0)
    >>> loop = PositionLoop.for_plant(true, velocity_bias=80.0)
    >>> log = log_from_simulation(simulate(true, current, 1000.0, loop=loop, seed=1))[3000:]
    >>> result = identify_chain(true, log, method="corrected")
    >>> bool(abs(result.parameters["stiffness"][0] / 1.2 - 1) < 0.01)
    True
    """
    require_free_chain(plant)
    default = default_bandwidth(run.fs, plant=plant)
    if bandwidth is not None and bandwidth < default:
        # a narrower band would filter the resonances out of the check, not out of the log:
        # the log is judged at the default band
        wide = motor_signals(run, default)
        report = rigid_mode_report(plant, reflected_torque(plant, wide), wide.dt)
        _refuse_resonant(report)
    sig = motor_signals(run, default if bandwidth is None else bandwidth)
    result = rigid_fit(plant, sig, method=method, highpass=highpass)
    # the identified plant's response against the log's (catches a wrong inertia profile)
    error = agreement(result.plant, run.current, run.motor_position("the chain's fit"), run.dt,
                      held=run.current_timing == "held")
    return dataclasses.replace(result, diagnostics=result.diagnostics.with_check(
        frf_check(error)))


def require_free_chain(plant: Plant, *, gears: bool = False, ground: bool = False) -> None:
    """Refuse a chain with friction to the frame or gears: the chain identifications of eq.
    33–35 model the paper's free, ungeared chain, and a mass's ground friction would come
    out in its k and c (the output-error fit models both).

    Parameters
    ----------
    plant : Plant
    gears : bool, optional
        Gears are allowed (the output-error fit models them).
    ground : bool, optional
        Friction to the frame is allowed (the output-error fit models it).

    Raises
    ------
    IdentificationError
        When a chain mass has ``ground_damping`` (unless ``ground``), or a spring a gear
        (unless ``gears``).
    """
    if plant.chain is not None and not plant.chain.is_free and not ground:
        raise IdentificationError(
            f"the plant's chain has friction to the frame (ground_damping "
            f"{list(plant.chain.ground_damping)}), which the paper's and the corrected "
            f"identifications do not model: its k and c would be biased; use --method model")
    if plant.chain is not None and plant.chain.is_geared and not gears:
        raise IdentificationError(
            f"the plant's chain has gears (gear_ratios {list(plant.chain.gear_ratios)}), which "
            f"the paper's and the corrected identifications do not model; use --method model")


def _regression(total: float, sig: MotorSignals, tau: np.ndarray, method: str, w_hp: float
                ) -> tuple[LeastSquaresSolution, np.ndarray, slice, np.ndarray]:
    """Eq. 35 on the motor signals and a reflected torque: the solution, the columns'
    trends, the samples kept and the (detrended, high-passed) columns."""
    t = sig.time - sig.time[0]
    phi_dot = scipy.integrate.cumulative_trapezoid(tau / total, t, initial=0.0)
    phi = scipy.integrate.cumulative_trapezoid(phi_dot, t, initial=0.0)
    cols = np.column_stack([sig.position - phi, sig.velocity - phi_dot, tau, sig.acceleration])
    # The regressors t and 1 of the integration constants are nearly collinear with the
    # trends of θ_m − Φ and θ̇_m − Φ̇; they are projected out exactly first (Frisch–Waugh:
    # the same least squares, without squaring that conditioning in the normal equations).
    resid, trend = _detrend(cols, t)
    edge = 0
    if method == "corrected" and w_hp > 0:
        resid = zero_phase_highpass(resid, w_hp, sig.dt)
        edge = min(int(math.ceil(3 * 2 * math.pi / (w_hp * sig.dt))), resid.shape[0] // 6)
    keep = slice(edge, resid.shape[0] - edge)
    names = ("stiffness", "damping")
    if method == "corrected":
        # instrument the twist θ_m − Φ by the motor's acceleration: quasi-statically the
        # twist is ΣJ θ̈/k, and θ̈ comes from the encoder alone, free of the current noise
        # that Φ integrates twice (the errors-in-variables bias of the plain fit)
        inst, plain = compress_instrumented(resid[keep, :2], resid[keep, 2],
                                            resid[keep][:, [3, 1]], names,
                                            block=block_length(resid[keep].shape[0],
                                                               sig.bandwidth, sig.dt))
        sol = with_residuals_of(solve_bounded(inst, [0.0, 0.0]), plain)
    else:
        sol = solve_bounded(compress(resid[keep, :2], resid[keep, 2], names,
                                     block=block_length(resid[keep].shape[0], sig.bandwidth,
                                                        sig.dt)),
                            [0.0, 0.0])
    return sol, trend, keep, resid


def chain_response(chain: Chain, acceleration: np.ndarray, dt: float) -> np.ndarray:
    """Reflected torque [N·m] of ``chain`` driven by the motor's acceleration (N,)
    [rad/s²] sampled every ``dt`` [s]: the chain alone, in coordinates relative to the
    motor, started at the quasi-static deflection of the first sample, the input linear
    between samples (exact first-order-hold discretisation, one ``lfilter`` per mode;
    ``scipy.signal.lsim`` gives the same to rounding, with a Python loop over samples).

    Parameters
    ----------
    chain : Chain
    acceleration : ndarray, shape (N,)
        Motor acceleration [rad/s²].
    dt : float
        Sample interval [s].

    Returns
    -------
    ndarray, shape (N,)
        τ_ref [N·m].
    """
    n = chain.n
    probe = Plant(Actuator(1.0, 1.0), chain)
    _, d, k = mass_damping_stiffness(probe)
    kc, dc = k[1:, 1:], d[1:, 1:]
    jinv = 1.0 / np.asarray(chain.inertias)
    a = np.zeros((2 * n, 2 * n))
    a[:n, n:] = np.eye(n)
    a[n:, :n] = -jinv[:, None] * kc
    a[n:, n:] = -jinv[:, None] * dc
    b = np.concatenate([np.zeros(n), -np.ones(n)])[:, None]
    c = np.zeros((1, 2 * n))
    c[0, 0], c[0, n] = -chain.stiffness[0], -chain.damping[0]
    u = np.asarray(acceleration, dtype=float)
    x0 = np.concatenate([-np.linalg.solve(kc, np.asarray(chain.inertias)) * u[0], np.zeros(n)])
    lam, v = np.linalg.eig(a)       # a clamped chain: every mode damped, none at 0
    g = np.linalg.solve(v, b[:, 0].astype(complex))
    z0 = np.linalg.solve(v, x0.astype(complex))
    cv = (c @ v)[0]
    e = np.exp(lam * dt)
    i0 = (e - 1.0) / lam                        # ∫ e^{λ(h−s)} ds
    i1 = (e - 1.0 - lam * dt) / (lam**2 * dt)   # ∫ e^{λ(h−s)} s/h ds
    out = np.zeros(u.size)
    for j in range(lam.size):
        bj = [g[j] * i1[j], g[j] * (i0[j] - i1[j])]
        zj, _ = scipy.signal.lfilter(bj, [1.0, -e[j]], u, zi=[z0[j] - bj[0] * u[0]])
        out += (cv[j] * zj).real
    return out


def _dynamic_factors(given: Chain, sig: MotorSignals, k1: float, c1: float, w_hp: float,
                     factors: tuple[float, float]) -> tuple[float, float]:
    """(true/fitted) for k and c when the same fit reads the exact response of a chain of
    (k1, c1) to this log's motor motion: the quasi-static model's error at the log's
    frequencies (about −0.6 % on k for the 5-mass rig's Fourier rigid-mode design). A
    damping fitted at its bound (0) stays there (factor 1)."""
    rk, rc = _profile(given)
    probe_c = c1 if c1 > 0 else 1e-3 * k1  # the fit needs some damping to read
    chain = Chain(given.inertias, tuple(k1 * rk), tuple(probe_c * rc))
    tau = chain_response(chain, sig.acceleration, sig.dt)
    sol = _regression(given.total_inertia, sig, tau, "corrected", w_hp)[0]
    fk, fc = factors  # the quasi-static ones (correction_factors)
    kf, cf = sol.x[0] * fk, sol.x[1] * fc
    if not kf > 0:
        raise IdentificationError("the dynamic correction of the rigid-mode fit failed (the "
                                  "chain's own response to this log shows no twist); excite "
                                  "harder below the resonance or use --method model")
    return k1 / kf, (probe_c / cf if c1 > 0 and cf > 0 else 1.0)


def rigid_mode_report(plant: Plant, tau: np.ndarray, dt: float) -> dict[str, float]:
    """:func:`excitation_report` of a reflected torque against the plant's first clamped
    resonance: a log is a rigid-mode log when ``energy_above_resonance`` is at most
    :data:`MAX_RESONANT_ENERGY`.

    Parameters
    ----------
    plant : Plant
        With a chain.
    tau : ndarray, shape (M,)
        A reflected torque [N·m].
    dt : float
        Sample interval [s].

    Returns
    -------
    dict of str to float
        As :func:`excitation_report`.
    """
    return excitation_report(tau, dt, float(modes(plant, boundary="clamped").omega[0]))


#: The rows of a log that the choice of ``auto`` looks at (the start of a long one).
AUTO_ROWS = 1 << 18


def chain_method(plant: Plant, run: Log) -> tuple[str, str]:
    """The method ``auto`` picks for a log, and why: ``corrected`` (the rigid-mode fit of
    eq. 35) on a rigid-mode log of a free, ungeared chain with the motor's encoder, the
    output-error fit ``model`` otherwise.

    Parameters
    ----------
    plant : Plant
        With a chain.
    run : Log
        The log, or its first :data:`AUTO_ROWS` rows.

    Returns
    -------
    method : {"corrected", "model"}
    why : str
        For the result's notes.
    """
    chain = require_chain(plant, "chain identification")
    if not run.has_motor_encoder:
        return "model", "the log has no motor encoder, which the rigid-mode fit needs"
    if chain.is_geared or not chain.is_free:
        return "model", ("the chain has gears or friction to the frame, which the rigid-mode "
                         "fit does not model")
    sig = motor_signals(run, default_bandwidth(run.fs, plant=plant))
    report = rigid_mode_report(plant, reflected_torque(plant, sig), sig.dt)
    share, first = report["energy_above_resonance"], report["first_resonance"]
    if share <= MAX_RESONANT_ENERGY:
        return "corrected", (f"a rigid-mode log: {100 * share:.2g} % of the reflected torque's "
                             f"energy above the first resonance, {first:.3g} rad/s")
    return "model", (f"{100 * share:.3g} % of the reflected torque's energy lies above the "
                     f"first resonance, {first:.3g} rad/s: not a rigid-mode log")


def _refuse_resonant(report: dict[str, float]) -> None:
    """A log that is not a rigid-mode log is refused, with the band to excite in."""
    if report["energy_above_resonance"] > MAX_RESONANT_ENERGY:
        raise IdentificationError(
            f"excite below {report['quasi_static_limit']:.3g} rad/s; the log has "
            f"{100 * report['energy_above_resonance']:.3g} % of its reflected-torque energy "
            f"above the first resonance ({report['first_resonance']:.3g} rad/s), so the chain "
            f"did not move as one body (use --method model for such logs; a narrower "
            f"--bandwidth does not change what the log holds)")


def rigid_fit(plant: Plant, sig: MotorSignals, *, method: str = "corrected",
              highpass: float | None = None, tau: np.ndarray | None = None,
              report: dict[str, float] | None = None) -> IdentificationResult:
    """The ``paper`` or ``corrected`` fit of :func:`identify_chain` on motor signals that
    are already filtered and aligned (:func:`.regressors.motor_signals`); ``tau`` and
    ``report`` are τ̂_ref and its :func:`rigid_mode_report` when the caller has them.

    Parameters
    ----------
    plant : Plant
        With a chain: the inertias and the stiffness/damping profile.
    sig : MotorSignals
        Filtered, differentiated and aligned motor signals.
    method : {"paper", "corrected"}, optional
        Eq. 35 as written, or with the centre-of-inertia and dynamic corrections (default).
    highpass : float, optional
        High-pass of eq. 35's columns [rad/s] (``corrected`` only; default from the log).
    tau : ndarray, shape (M,), optional
        τ̂_ref of ``sig`` (:func:`reflected_torque`), when the caller has it.
    report : dict, optional
        Its :func:`rigid_mode_report`, when the caller has it.

    Returns
    -------
    IdentificationResult

    Raises
    ------
    IdentificationError
        A log with more than :data:`MAX_RESONANT_ENERGY` of its reflected-torque energy
        above the first resonance, or one that shows no twist (a fitted stiffness of 0).
    ConfigError
        An unknown method or a plant without a chain.
    """
    given = _checked_chain(plant, method)
    bw = sig.bandwidth
    tau = reflected_torque(plant, sig) if tau is None else tau
    exc = rigid_mode_report(plant, tau, sig.dt) if report is None else report
    _refuse_resonant(exc)
    w_hp = 0.0
    if method == "corrected":
        detrended = _detrend(tau[:, None], sig.time - sig.time[0])[0][:, 0]
        w_hp = _highpass_corner(detrended, sig.dt) if highpass is None else float(highpass)
    sol, trend, keep, resid = _regression(given.total_inertia, sig, tau, method, w_hp)
    k_fit, c_fit = sol.x
    if not k_fit > 0:
        raise IdentificationError("the fitted stiffness is zero: the log shows no twist of the "
                                  "chain; excite harder (more acceleration) below the resonance")
    # τ = k ξ + c η + β1 t + β0  ⇒  β = trend(τ) − k trend(ξ) − c trend(η)
    b1, b0 = trend[:, 2] - k_fit * trend[:, 0] - c_fit * trend[:, 1]
    c1 = -b1 / k_fit
    c2 = -(b0 + c_fit * c1) / k_fit
    sk, sc = sol.stderr[0], sol.stderr[1]
    details = {"k_fit": k_fit, "c_fit": c_fit, "c1": c1, "c2": c2, "bandwidth": bw,
               "highpass": w_hp, **exc}
    notes = [Finding("quasi_static", f"{100 * exc['energy_above_quasi_static_limit']:.3g} % of "
                     f"the reflected-torque energy lies above {exc['quasi_static_limit']:.3g} "
                     f"rad/s, where the quasi-static assumption starts to cost accuracy")]
    if method == "corrected":
        fk, fc = correction_factors(plant, given)
        # then for what the quasi-static reading misses at this log's frequencies: the
        # same fit on the chain's exact response to the log's motor motion
        dk, dc = _dynamic_factors(given, sig, k_fit * fk, c_fit * fc, w_hp, (fk, fc))
        k1, c1_ = k_fit * fk * dk, c_fit * fc * dc
        sk, sc = sk * fk * dk, sc * fc * dc
        details.update({"stiffness_factor": fk, "damping_factor": fc,
                        "dynamic_stiffness_factor": dk, "dynamic_damping_factor": dc})
        notes.append(Finding(
            "correction",
            f"corrected for the centre-of-inertia compliance: k = {fk:.4g} x k_fit, "
            f"c = {fc:.4g} x c_fit, and for the chain's dynamics at the log's "
            f"frequencies: x {dk:.4g} on k, x {dc:.4g} on c"))
    else:
        k1, c1_ = k_fit, c_fit
        notes.append(Finding(
            "correction",
            "eq. 35 as written: this is the compliance between the motor and the "
            "chain's centre of inertia, not the first spring (see --method corrected)"))
    rk, rc = _profile(given)
    stiff = tuple(float(k1 * r) for r in rk)
    damp = tuple(float(c1_ * r) for r in rc)
    chain = dataclasses.replace(given, stiffness=stiff, damping=damp)
    uniform = given.is_uniform
    rms = math.sqrt(sol.rss / sol.n_rows)
    fit = 100.0 * (1.0 - math.sqrt(sol.rss / sol.b_norm2))
    return IdentificationResult(
        kind="chain", method=method,
        parameters={"stiffness": stiff, "damping": damp},
        stderr={"stiffness": tuple(float(sk * r) for r in rk),
                "damping": tuple(float(sc * r) for r in rc)},
        is_uniform=uniform,
        rms_residual=rms, fit_percent=fit, condition_number=sol.condition_number,
        n_samples=sol.n_rows, solver=SolverInfo("CLARABEL", sol.status, sol.solve_time),
        plant=dataclasses.replace(plant, chain=chain), details=details, notes=tuple(notes),
        series=FitSeries(sig.time[keep], resid[keep, 2], resid[keep, :2] @ sol.x,
                         "reflected torque, trend removed [N m]"),
        diagnostics=diagnose({"stiffness": stiff, "damping": damp},
                             {"stiffness": given.stiffness, "damping": given.damping},
                             FitFigures(resid[keep, 2], resid[keep, :2] @ sol.x,
                                        sol.condition_number, 4),
                             bounded=("damping",),
                             excitation=(spectral_lines(sig.current), 2)
                             ).with_check(reversal_check(sig.velocity)))
