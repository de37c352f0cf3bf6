"""Experiment 1: the unloaded actuator's parameters.

Model (DESIGN.md signs): ``k_t i_m = J_m θ̈_m + B_m θ̇_m + F_c sign(θ̇_m) + offset``: the
unloaded motor of eq. 22 with Coulomb friction and an offset added. The paper goes through
the disturbance of eq. 23 to eq. 26 to the regressor of eq. 27, ``[Δk_t, −B, −ΔJ_m] H = d̂_par``;
flexsense fits the same motor equation directly to the current (no observer lag in the
regressors), as the bounded least squares that replaces the pseudo-inverse of eq. 28.

Identifiability (DESIGN.md, point 1). From current and motion alone the five numbers
are known only up to one common factor: scaling all of them leaves every log unchanged,
so the regressor ``[θ̈, θ̇, sign θ̇, 1, i]`` of the homogeneous problem is rank-deficient up
to noise. The fit reports that condition number (``details["scale_condition"]``) and
resolves the ambiguity explicitly:

- by default k_t is anchored at the plant file's value and ``(J_m, B_m, F_c, offset)`` are
  fitted to ``k_t i``;
- with a second run taken with a known added inertia J_add
  (``k_t i = (J_m + J_add) θ̈ + …``), the stacked runs determine k_t too. They are posed
  with the current as the output, ``i = (J_m/k_t) θ̈ + … + J_add (1/k_t) θ̈``, linear in
  the ratios and 1/k_t, so that the current sensor's noise stays output noise (a
  homogeneous stacking would shrink every parameter towards zero).

The paper's variations ``Δk_t = k_t − k_to`` and ``ΔJ_m = J_m − J_mo`` (eq. 28) are
reported against the plant file's nominal values. Bounds: J_m >= 0, B_m >= 0, F_c >= 0
(and k_t >= 0) as cvxpy constraints.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ..dsp import DEFAULT_CHUNK
from ..errors import ConfigError, IdentificationError
from ..io import LogSource
from ..plant.parameters import Plant
from .lsq import Compressed, compress, condition_number, solve_bounded
from .regressors import MotorSignals, default_bandwidth, motor_signal_chunks
from .results import FitSeries, IdentificationResult, SolverInfo

__all__ = ["identify_actuator"]


#: Most samples kept in the fit series of a result (for plots): a longer log is shown
#: every m-th sample.
SERIES_POINTS = 1_000_000


def _columns_names(coulomb: bool, offset: bool) -> list[str]:
    return ["inertia", "viscous_friction"] + ["coulomb_friction"] * coulomb + ["offset"] * offset


def _columns(sig: MotorSignals, coulomb: bool, offset: bool) -> list[np.ndarray]:
    """The regressor columns of :func:`_columns_names`."""
    return ([sig.acceleration, sig.velocity] + [sig.friction_sign] * coulomb
            + [np.ones(sig.n_samples)] * offset)


@dataclass
class _Pass:
    """One run's regressors added up over its chunks, and every m-th row for the series."""

    data: Compressed | None = None
    time: list[np.ndarray] = field(default_factory=list)
    current: list[np.ndarray] = field(default_factory=list)
    rows: list[np.ndarray] = field(default_factory=list)


def _whole(one: _Pass) -> Compressed:
    assert one.data is not None  # motor_signal_chunks yields at least one chunk
    return one.data


def _gather(run: LogSource, bw: float, coulomb: bool, offset: bool, chunk: int,
            build: Callable[[MotorSignals, list[np.ndarray]], Compressed]) -> _Pass:
    step = max(1, math.ceil(run.n_samples / SERIES_POINTS))
    out = _Pass()
    for sig in motor_signal_chunks(run, bw, chunk=chunk):
        cols = _columns(sig, coulomb, offset)
        part = build(sig, cols)
        out.data = part if out.data is None else out.data + part
        keep = slice((-sig.first) % step, None, step)
        # copies: a view would keep the whole chunk alive
        out.time.append(sig.time[keep].copy())
        out.current.append(sig.current[keep].copy())
        out.rows.append(np.column_stack([c[keep] for c in cols]))
    return out


def identify_actuator(plant: Plant, run: LogSource, *, second: LogSource | None = None,
                      coulomb: bool = True, offset: bool = True,
                      bandwidth: float | None = None,
                      chunk: int = DEFAULT_CHUNK) -> IdentificationResult:
    """Identify J_m, B_m, F_c and the offset (and k_t, given ``second``).

    Parameters
    ----------
    plant : Plant
        Its actuator gives the nominal J_mo, k_to (k_t is anchored there by default).
    run : Log or SpooledLog
        A log of the unloaded actuator (a spooled one is read in chunks: memory does not
        grow with its length, :func:`.motor_signal_chunks`).
    second : Log or SpooledLog, optional
        A second log with ``added_inertia > 0``: then k_t is identified too.
    coulomb, offset : bool
        Fit the Coulomb friction / the constant offset (both on by default).
    bandwidth : float, optional
        Zero-phase low-pass [rad/s]; default fs/10 (see :mod:`.regressors`).
    chunk : int, optional
        Rows per chunk of a long log (internal; the default suits it).

    Returns
    -------
    IdentificationResult
        ``kind="actuator"``, method ``"anchored"`` or ``"added-inertia"``; its fit series
        holds every m-th sample of a log longer than :data:`SERIES_POINTS`.

    Raises
    ------
    IdentificationError
        Rank-deficient excitation (e.g. constant velocity), solver failure.

    Examples
    --------
    >>> from flexsense import (Actuator, Plant, PositionLoop, identify_actuator,
    ...                        log_from_simulation, multisine, preset, simulate)
    >>> true = preset("table1-actuator")
    >>> current = multisine(10.0, 1000.0, 0.5, (2.0, 200.0))
    >>> run = simulate(true, current, 1000.0, loop=PositionLoop.for_plant(true), seed=0)
    >>> nominal = Plant(Actuator(true.actuator.inertia, true.actuator.torque_constant))
    >>> result = identify_actuator(nominal, log_from_simulation(run))
    >>> bool(abs(result.parameters["inertia"] / true.actuator.inertia - 1) < 0.01)
    True
    """
    nominal = plant.actuator
    bw = default_bandwidth(run.fs) if bandwidth is None else bandwidth
    names = _columns_names(coulomb, offset)
    notes = [f"current taken as {run.current_timing} (see flexsense.Log, current_timing)"]
    if second is None:
        kt = nominal.torque_constant
        one = _gather(run, bw, coulomb, offset, chunk,
                      lambda sig, cols: compress(np.column_stack(cols), kt * sig.current, names))
        data = _whole(one)
        # the Gram of [regressors, k_t i] is that of the homogeneous regressor [.., i]
        scale_cond = condition_number(data.gram)
        sol = solve_bounded(data, [0.0, 0.0] + [0.0] * coulomb + [None] * offset)
        values = dict(zip(names, sol.x))
        errs = dict(zip(names, sol.stderr))
        values["torque_constant"], errs["torque_constant"] = kt, 0.0
        method = "anchored"
        notes.append(
            f"k_t anchored at the plant's {kt:.6g} N m/A: from current and motion alone k_t, "
            f"J_m, B_m, F_c and the offset share one unknown scale (condition number of the "
            f"homogeneous regressor: {scale_cond:.3g}); give a second run with a known added "
            f"inertia to identify k_t")
    else:
        if not second.added_inertia > 0:
            raise ConfigError(f"{second.source}: the second run needs added_inertia > 0")
        added = second.added_inertia
        # the current stays the output (its sensor noise is the only output noise): with
        # u = 1/k_t, i = (J/k_t) θ̈ + (B/k_t) θ̇ + (F_c/k_t) s + offset/k_t (+ J_add u θ̈)
        ratio = [f"{nm}/k_t" for nm in names] + ["1/k_t"]
        one = _gather(run, bw, coulomb, offset, chunk, lambda sig, cols: compress(
            np.column_stack(cols + [np.zeros(sig.n_samples)]), sig.current, ratio))
        two = _gather(second, bw, coulomb, offset, chunk, lambda sig, cols: compress(
            np.column_stack(cols + [added * sig.acceleration]), sig.current, ratio))
        d1 = _whole(one)
        # run 1 alone, less its zero column: the homogeneous regressor [.., i]
        kept = [i for i in range(len(ratio) + 1) if i != len(names)]
        scale_cond = condition_number(d1.gram[np.ix_(kept, kept)])
        data = d1 + _whole(two)
        sol = solve_bounded(data, [0.0, 0.0] + [0.0] * coulomb + [None] * offset + [0.0])
        u = sol.x[-1]
        if not u > 0:
            raise IdentificationError("the added-inertia run does not determine k_t (its "
                                      "acceleration is too small); excite it harder")
        kt = 1.0 / u
        values = dict(zip(names, sol.x[:-1] * kt))
        values["torque_constant"] = kt
        # delta method: x_j = v_j / u, k_t = 1/u
        p_ = len(names)
        jac = np.zeros((p_ + 1, p_ + 1))
        jac[:p_, :p_] = np.eye(p_) / u
        jac[:p_, p_] = -sol.x[:-1] / u**2
        jac[p_, p_] = -1.0 / u**2
        cov = jac @ sol.covariance @ jac.T
        errs = dict(zip(names + ["torque_constant"], np.sqrt(np.maximum(np.diag(cov), 0))))
        method = "added-inertia"
        notes.append(f"k_t identified from a second run with {second.added_inertia:.6g} kg m^2 "
                     f"added (the scale ambiguity of one run: condition number {scale_cond:.3g})")
    for nm in ("coulomb_friction", "offset"):
        values.setdefault(nm, 0.0)
        errs.setdefault(nm, 0.0)
    if sol.active:
        notes.append(f"at a bound (the data push it below zero): {', '.join(sol.active)}")
    actuator = dataclasses.replace(
        nominal, inertia=max(values["inertia"], 1e-300), torque_constant=values["torque_constant"],
        viscous_friction=values["viscous_friction"], coulomb_friction=values["coulomb_friction"],
        offset=values["offset"])
    rms = math.sqrt(sol.rss / sol.n_rows)
    fit = 100.0 * (1.0 - math.sqrt(sol.rss / sol.b_norm2)) if sol.b_norm2 > 0 else float("nan")
    order = ["inertia", "viscous_friction", "coulomb_friction", "offset", "torque_constant"]
    measured = values["torque_constant"] * np.concatenate(one.current)
    model = np.concatenate(one.rows) @ np.array([values[nm] for nm in names])
    return IdentificationResult(
        kind="actuator", method=method,
        parameters={k: float(values[k]) for k in order},
        stderr={k: float(errs[k]) for k in order},
        rms_residual=rms, fit_percent=fit, condition_number=sol.condition_number,
        n_samples=sol.n_rows, solver=SolverInfo("CLARABEL", sol.status, sol.solve_time),
        plant=dataclasses.replace(plant, actuator=actuator),
        details={"delta_inertia": values["inertia"] - nominal.inertia,
                 "delta_torque_constant": values["torque_constant"] - nominal.torque_constant,
                 "scale_condition": scale_cond, "bandwidth": bw},
        notes=tuple(notes),
        series=FitSeries(np.concatenate(one.time), measured, model, "motor torque k_t i [N m]"),
    )
