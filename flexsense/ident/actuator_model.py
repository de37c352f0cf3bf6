"""Experiment 1 by output error: the motor simulated from its current and matched to its
encoder (``identify actuator --method model``).

The regression of :mod:`.actuator` differentiates the encoder twice: a coarse encoder's
quantization noise then sits in the acceleration, a regressor, and least squares shrinks
J by ``var(θ̈)/(var(θ̈) + var(noise))`` (errors in variables). Its default band avoids that
by lowering the low-pass (:func:`.regressors.quantum_bandwidth`), which also cuts away the
fast transients that carry most of the information about J. Here nothing is
differentiated: the motor ``J θ̈ = k_t i − B θ̇ − F_c s − offset`` (the unloaded motor of
eq. 22 with Coulomb friction and an offset; ``s`` the filtered sign of the measured
velocity, a known input as in the chain's output-error fit) is integrated from the current
(classical Runge–Kutta, the current held over each sample or — for a sampled current —
interpolated between samples) and its position matched to the encoder's, whose
quantization is then output noise, which least squares does not bias.

The log is cut into segments of :data:`SEGMENT_SECONDS`, each with its own initial
position and velocity, so an unmodelled slow drift cannot accumulate over the log. The
position is linear in those initial states, so they are solved for by least squares inside
every evaluation (variable projection, Kaufman's Jacobian); Levenberg–Marquardt
(:mod:`.levenberg`) runs over log J, log B, log F_c and the offset only, whatever the log's
length. Samples where the motor stands still are left out (a stuck motor's friction is not
F_c·s), and a segment with more than :data:`MAX_STUCK_SHARE` of them is dropped. k_t is
anchored at the plant's value, as in the regression. The standard errors are the
delete-one-segment jackknife (:func:`.lsq.jackknife`): the segments differ widely in what
they say about J (a transient or none), and the sandwich of their scores, blind to that
leverage, is then optimistic.
"""

from __future__ import annotations

import dataclasses
import math
import time as _time
from collections.abc import Callable, Sequence

import casadi as ca
import numpy as np

from ..dsp import friction_sign, zero_phase_lowpass
from ..errors import ConfigError, IdentificationError
from ..io import Log, LogSource
from ..plant.parameters import Actuator, Plant
from ..records import Finding
from .agreement import agreement
from .diagnostics import FitFigures, diagnose, frf_check
from .frf import spectral_lines
from .levenberg import levenberg_marquardt, refuse_unidentifiable, residuals_of, scaled_inverse
from .lsq import MIN_BLOCKS, covariance_note, jackknife
from .results import FitSeries, IdentificationResult, SolverInfo

__all__ = ["identify_actuator_model", "actuator_remedy", "SEGMENT_SECONDS", "MAX_STUCK_SHARE"]

#: Length of the segments with their own initial state [s].
SEGMENT_SECONDS = 0.5
#: Fewest samples per segment.
MIN_SEGMENT_SAMPLES = 50
#: Samples slower than this fraction of the top speed count as stuck.
STUCK_FRACTION = 0.02
#: A segment with a larger share of stuck samples is dropped.
MAX_STUCK_SHARE = 0.1
#: Low-pass of the velocity whose sign drives the Coulomb term [fraction of fs, rad/s].
SIGN_BAND = 2 * math.pi / 50



#: ``identify actuator``'s options for a parameter its log does not determine.
_ACTUATOR_REMEDIES = {"coulomb_friction": "leave it out (--no-coulomb)",
                      "offset": "leave it out (--no-offset)"}


def actuator_remedy(label: str) -> str:
    """What ``identify actuator`` can do about a parameter its log does not determine: an
    option it has.

    Parameters
    ----------
    label : str
        The parameter (``inertia``, ``viscous_friction``, ``coulomb_friction``, ``offset``).

    Returns
    -------
    str
    """
    return _ACTUATOR_REMEDIES.get(label, "give the motor a richer current (flexsense excite "
                                         "--kind actuator)")

def _segment_function(length: int, dt: float, kt: float, names: Sequence[str]
                      ) -> ca.Function:
    """CasADi ``(x0, U, z) -> (θ (1, L), ∂θ/∂z (L, nz), ∂θ/∂x0 (L, 2))`` of one segment;
    ``U`` rows: the current at the sample, half-way and at the next sample, and the sign."""
    z = ca.SX.sym("z", len(names))
    value = {nm: (ca.exp(z[i]) if nm != "offset" else z[i]) for i, nm in enumerate(names)}
    j, b = value["inertia"], value["viscous_friction"]
    f_c = value.get("coulomb_friction", 0.0)
    off = value.get("offset", 0.0)
    x = ca.SX.sym("x", 2)
    u = ca.SX.sym("u", 4)

    def rhs(xx: ca.SX, i: ca.SX) -> ca.SX:
        return ca.vertcat(xx[1], (kt * i - b * xx[1] - f_c * u[3] - off) / j)

    k1 = rhs(x, u[0])
    k2 = rhs(x + dt / 2 * k1, u[1])
    k3 = rhs(x + dt / 2 * k2, u[1])
    k4 = rhs(x + dt * k3, u[2])
    step = ca.Function("step", [x, u, z], [x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4), x[0]])
    sim = step.mapaccum("sim", length, [0], [0])
    x0 = ca.MX.sym("x0", 2)
    um = ca.MX.sym("u", 4, length)
    zm = ca.MX.sym("z", len(names))
    _, y = sim(x0, um, ca.repmat(zm, 1, length))
    return ca.Function("segment", [x0, um, zm],
                       [y, ca.jacobian(y.T, zm), ca.jacobian(y.T, x0)])


def identify_actuator_model(plant: Plant, run: LogSource | Sequence[LogSource], *,
                            coulomb: bool = True, offset: bool = True,
                            segment: float = SEGMENT_SECONDS,
                            start: Actuator | None = None,
                            notes: Sequence[Finding] = ()) -> IdentificationResult:
    """Output-error identification of J_m, B_m, F_c and the offset (module notes).

    Parameters
    ----------
    plant : Plant
        Its actuator: k_t (anchored) and the start of J_m, B_m, F_c (any positive values
        within a factor of ten or so).
    run : Log or SpooledLog, or a sequence of them
        Logs of the unloaded actuator at one sampling rate (read into memory).
    coulomb, offset : bool, optional
        Fit the Coulomb friction / the constant offset (both on by default).
    segment : float, optional
        Seconds per segment with its own initial state (default :data:`SEGMENT_SECONDS`).
    start : Actuator, optional
        Where the fit starts (default the plant's actuator); :func:`.identify_actuator`
        passes its regression's result: a friction that starts near 0 on a log-scale
        hardly moves the position, and the fit would stop there.
    notes : sequence of Finding, optional
        Put first in the result's notes (why this fit was chosen).

    Returns
    -------
    IdentificationResult
        ``kind="actuator"``, ``method="model"``; the fit series is the position with each
        segment's straight line removed (what the dynamics explain).

    Raises
    ------
    IdentificationError
        Too few moving segments, a fit that does not converge, or parameters the log does
        not determine.
    ConfigError
        Logs of different sampling rates or inputs, or a segment shorter than
        :data:`MIN_SEGMENT_SAMPLES` samples.

    Examples
    --------
    >>> import numpy as np
    >>> from flexsense import log_from_simulation, preset, simulate
    >>> from flexsense.ident.actuator_model import identify_actuator_model
    >>> true = preset("table1-actuator")
    >>> t = np.arange(10_000) / 1000.0
    >>> log = log_from_simulation(simulate(true, 0.15 + 0.1 * np.sign(np.sin(np.pi * t)),
    ...                                    1000.0, seed=0))[500:]
    >>> got = identify_actuator_model(true, log, offset=False)
    >>> bool(abs(got.parameters["inertia"] / true.actuator.inertia - 1) < 0.01)
    True
    """
    logs = _same_rate(run)
    lead, dt = logs[0], logs[0].dt
    length = int(round(segment / dt))
    if length < MIN_SEGMENT_SAMPLES:
        raise ConfigError(f"segment: expected at least {MIN_SEGMENT_SAMPLES} samples "
                          f"({MIN_SEGMENT_SAMPLES * dt:.3g} s), found {segment:g} s")
    nominal = plant.actuator
    kt = 1.0 if lead.input == "torque" else nominal.torque_constant
    names = ["inertia", "viscous_friction"] + ["coulomb_friction"] * coulomb + ["offset"] * offset
    segs = _segments(logs, length, coulomb)
    if segs.n < 2:
        raise IdentificationError(
            f"the output-error fit needs at least 2 segments of {segment:g} s in which the "
            f"motor keeps moving, found {segs.n}; record a longer log or turn --method lsq")
    project = _projector(_segment_function(length, dt, kt, names).map(segs.n), segs, len(names))

    def evaluate(z_: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        res, jac, _ = project(z_)
        return res.reshape(1, -1), jac.reshape(1, segs.n * length, -1)

    t0 = _time.perf_counter()
    z = _start(nominal if start is None else start, names, kt)
    first = evaluate(z)
    if not np.isfinite(first[0]).all():  # a start whose motor runs away: the plant's instead
        z = _start(nominal, names, kt)
        first = evaluate(z)
    if not np.isfinite(first[0]).all():
        raise IdentificationError(
            f"the output-error fit's motor, simulated from the {lead.input} with the plant's "
            f"parameters, runs away on the log's segments: the log does not move as the "
            f"actuator alone (a chain's log?); check the plant, or turn --method lsq")
    dof = max(int(segs.mask.sum()) - len(names) - 2 * segs.n, 1)
    refuse_unidentifiable(first[1][0], names, "at the start", actuator_remedy)
    z, status, iters = levenberg_marquardt(lambda zz: residuals_of(*evaluate(zz)), z,
                                           np.ones(1), len(names) - offset, dof, None, 0)
    elapsed = _time.perf_counter() - t0
    if status != "converged":
        raise IdentificationError(f"the output-error actuator fit did not converge ({status} "
                                  f"after {iters} iterations); excite the motor more")
    res, jac, x0 = project(z)
    flat = jac.reshape(-1, len(names))
    cond = refuse_unidentifiable(flat, names, "at the optimum", actuator_remedy)
    scores = np.einsum("sl,slz->sz", res, jac)
    blocks = scores.shape[0] >= MIN_BLOCKS
    cov = (jackknife(np.einsum("slz,sly->szy", jac, jac), scores) if blocks else
           float(np.sum(res**2)) / dof * scaled_inverse(flat.T @ flat))
    fit = _Fit(names, z, np.sqrt(np.maximum(np.diag(cov), 0.0)), res, x0, cond, status,
               iters, elapsed)
    notes = [*notes, Finding(
        "method", f"output error: the motor simulated from the {lead.input} over {segs.n} "
        f"segments of {length * dt:.3g} s (each with its own initial state), its position "
        f"matched to the encoder's; nothing is differentiated, so the encoder's "
        f"quantization is output noise and does not shrink J"),
        Finding("timing", f"current taken as {lead.current_timing} (see flexsense.Log, "
                          f"current_timing)"),
        Finding("covariance", covariance_note("jackknife" if blocks else "white", length))]
    if lead.input != "torque":
        notes.append(Finding(
            "torque_constant",
            f"k_t anchored at the plant's {kt:.6g} N m/A (see --method lsq with a "
            f"second run to identify it)"))
    return _result(plant, lead, segs, fit, notes, coulomb)


def _same_rate(run: LogSource | Sequence[LogSource]) -> list[Log]:
    """The logs, read into memory, checked to share one sampling rate and one input."""
    runs = [run] if isinstance(run, Log) or not isinstance(run, Sequence) else list(run)
    if not runs:
        raise ConfigError("run: expected at least one log")
    logs = [r if isinstance(r, Log) else r[0:r.n_samples] for r in runs]
    lead = logs[0]
    for other in logs[1:]:
        if abs(other.fs / lead.fs - 1) > 1e-3 or other.input != lead.input:
            raise ConfigError(f"{other.source}: logs fitted together need one sampling rate "
                              f"and one input ({lead.source}: {lead.fs:.6g} Hz, "
                              f"{lead.input})")
    return logs


@dataclasses.dataclass(frozen=True)
class _Segments:
    """The logs cut into segments: measured position (n, L), inputs (4, n·L: the current at
    the sample, half-way and at the next sample, the friction's sign), the moving samples
    (n, L) and each segment's time."""

    theta: np.ndarray
    inputs: np.ndarray
    mask: np.ndarray
    times: list[np.ndarray]

    @property
    def n(self) -> int:
        return int(self.theta.shape[0])


def _segments(logs: Sequence[Log], length: int, coulomb: bool) -> _Segments:
    """Every log cut into segments of ``length`` samples; a segment with more than
    :data:`MAX_STUCK_SHARE` of its samples stuck is dropped (module notes)."""
    theta, inputs, masks, times = [], [], [], []
    for log in logs:
        dt = log.dt
        pos = log.motor_position("the output-error actuator fit")
        sign = friction_sign(pos, dt, SIGN_BAND / dt, causal=False)
        speed = np.abs(np.gradient(zero_phase_lowpass(pos, SIGN_BAND / dt, dt, order=4), dt))
        i = np.asarray(log.current, dtype=float)
        nxt = np.concatenate([i[1:], i[-1:]])
        mid, end = (i, i) if log.current_timing == "held" else (0.5 * (i + nxt), nxt)
        moving = speed > STUCK_FRACTION * speed.max() if coulomb else np.ones(i.size, bool)
        for s in range(0, i.size - length + 1, length):
            cut = slice(s, s + length)
            if np.mean(~moving[cut]) > MAX_STUCK_SHARE:
                continue
            theta.append(pos[cut])
            inputs.append(np.vstack([i[cut], mid[cut], end[cut], sign[cut]]))
            masks.append(moving[cut])
            times.append(log.time[cut])
    if not theta:
        return _Segments(np.zeros((0, length)), np.zeros((4, 0)), np.zeros((0, length), bool),
                         [])
    return _Segments(np.array(theta), np.hstack(inputs), np.array(masks), times)


def _projector(fn: ca.Function, segs: _Segments, nz: int
               ) -> Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """``project(z)``: the residual (n, L), its Jacobian (n, L, nz) with each segment's
    initial state projected out (variable projection, Kaufman's Jacobian), and those
    states (n, 2)."""
    n, length = segs.theta.shape

    def project(z_: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        zz = ca.repmat(ca.DM(z_), 1, n)
        free, _, phi = fn(np.zeros((2, n)), segs.inputs, zz)
        free = np.asarray(free).reshape(n, length)
        phi = np.asarray(phi).reshape(length, n, 2).transpose(1, 0, 2)
        x0 = np.zeros((n, 2))
        if not (np.isfinite(free).all() and np.isfinite(phi).all()):  # the motor ran away
            return np.full((n, length), np.inf), np.zeros((n, length, nz)), x0
        for k in range(n):
            m = segs.mask[k]
            x0[k] = np.linalg.lstsq(phi[k][m], (segs.theta[k] - free[k])[m], rcond=None)[0]
        y, jz, _ = fn(x0.T, segs.inputs, zz)
        y = np.asarray(y).reshape(n, length)
        jz = np.asarray(jz).reshape(length, n, nz).transpose(1, 0, 2)
        res = np.where(segs.mask, y - segs.theta, 0.0)
        jac = np.where(segs.mask[:, :, None], jz, 0.0)
        for k in range(n):  # Kaufman: the Jacobian orthogonal to the initial states
            q, _ = np.linalg.qr(np.where(segs.mask[k][:, None], phi[k], 0.0))
            jac[k] -= q @ (q.T @ jac[k])
        return res, jac, x0

    return project


def _start(first: Actuator, names: Sequence[str], kt: float) -> np.ndarray:
    """The fit's start in its unknowns (log J, log B, log F_c, the offset): a friction that
    starts near 0 on a log scale hardly moves the position, so it starts off zero."""
    values = {"inertia": first.inertia,
              "viscous_friction": max(first.viscous.mean, 1e-6 * first.inertia),
              "coulomb_friction": max(first.coulomb.mean, 1e-6 * kt), "offset": first.offset}
    return np.array([math.log(values[nm]) if nm != "offset" else values[nm] for nm in names])


@dataclasses.dataclass(frozen=True)
class _Fit:
    """The fit at its optimum: unknowns, their standard errors, residual, initial states."""

    names: list[str]
    z: np.ndarray
    se: np.ndarray
    res: np.ndarray
    x0: np.ndarray
    cond: float
    status: str
    iters: int
    elapsed: float


def _result(plant: Plant, lead: Log, segs: _Segments, fit: _Fit, notes: list[Finding],
            coulomb: bool) -> IdentificationResult:
    """The identification result of the fit (its fit series: each segment's position less
    its straight line, what the dynamics explain)."""
    nominal = plant.actuator
    values = {nm: (math.exp(fit.z[k]) if nm != "offset" else float(fit.z[k]))
              for k, nm in enumerate(fit.names)}
    errors = {nm: (values[nm] * fit.se[k] if nm != "offset" else float(fit.se[k]))
              for k, nm in enumerate(fit.names)}
    params = {nm: float(values.get(nm, 0.0)) for nm in
              ("inertia", "viscous_friction", "coulomb_friction", "offset")}
    stderr = {nm: float(errors.get(nm, 0.0)) for nm in params}
    params["torque_constant"], stderr["torque_constant"] = nominal.torque_constant, 0.0
    actuator = dataclasses.replace(
        nominal, inertia=params["inertia"], viscous_friction=params["viscous_friction"],
        coulomb_friction=params["coulomb_friction"], viscous_directions=None,
        coulomb_directions=None, offset=params["offset"])
    line = np.array([np.polyval(np.polyfit(t - t[0], th, 1), t - t[0])
                     for t, th in zip(segs.times, segs.theta)])
    keep = segs.mask.ravel()
    shown_meas = (segs.theta - line).ravel()[keep]
    shown_model = (segs.theta + fit.res - line).ravel()[keep]
    frf = agreement(Plant(actuator if lead.input != "torque" else dataclasses.replace(
        actuator, torque_constant=1.0)), lead.current, lead.motor_position("the fit"), lead.dt,
        held=lead.current_timing == "held")
    rss = float(np.sum(fit.res**2))
    spread = float(np.linalg.norm(shown_meas - shown_meas.mean()))
    return IdentificationResult(
        kind="actuator", method="model", parameters=dict(params), stderr=dict(stderr),
        rms_residual=math.sqrt(rss / max(int(keep.sum()), 1)),
        fit_percent=100.0 * (1.0 - math.sqrt(rss) / spread) if spread > 0 else math.nan,
        condition_number=fit.cond, n_samples=int(keep.sum()),
        solver=SolverInfo("casadi-levenberg-marquardt", fit.status, fit.elapsed),
        plant=dataclasses.replace(plant, actuator=actuator),
        details={"iterations": float(fit.iters), "segments": float(segs.n),
                 "segment_seconds": segs.theta.shape[1] * lead.dt,
                 "delta_inertia": params["inertia"] - nominal.inertia,
                 "initial_velocity_spread": float(np.std(fit.x0[:, 1]))},
        notes=tuple(notes),
        series=FitSeries(np.concatenate(segs.times)[keep], shown_meas, shown_model,
                         "motor position, each segment's straight line removed [rad]"),
        diagnostics=diagnose(params, {"inertia": nominal.inertia},
                             # the segments' initial states are solved in closed form
                             # (nuisance parameters): the check counts the model's own
                             FitFigures(shown_meas, shown_model, fit.cond, len(fit.names)),
                             bounded=("viscous_friction",) + (("coulomb_friction",)
                                                              if coulomb else ()),
                             frf=frf_check(frf), excitation=(spectral_lines(lead.current), 2),
                             log_scale_stderr=stderr))
