"""Experiment 1: the unloaded actuator's parameters.

Model (the signs of :mod:`flexsense.plant.parameters`): ``k_t i_m = J_m θ̈_m + B_m θ̇_m + F_c sign(θ̇_m) + offset``: the
unloaded motor of eq. 22 with Coulomb friction and an offset added. The paper goes through
the disturbance of eq. 23 to eq. 26 to the regressor of eq. 27, ``[Δk_t, −B, −ΔJ_m] H = d̂_par``;
flexsense fits the same motor equation directly to the current (no observer lag in the
regressors), as the bounded least squares that replaces the pseudo-inverse of eq. 28.

Identifiability (docs/conventions.md, "What the paper leaves out", 1). From current and motion alone the five numbers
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
import hashlib
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from ..dsp import DEFAULT_CHUNK
from ..errors import ConfigError, IdentificationError
from ..io import Log, LogSource, SpooledLog
from ..io.delay import delayed
from ..plant.parameters import Actuator, Directional, Plant
from ..records import Finding
from .actuator_model import actuator_remedy, identify_actuator_model
from .actuator_passes import (
    Pass,
    check_directions,
    column_names,
    gather,
    regressor_columns,
    reversal_width,
    whole,
)
from .agreement import agreement
from .choices import FRICTIONS, METHODS
from .diagnostics import Check, FitFigures, diagnose, direction_check, frf_check
from .frf import spectral_lines
from .input_delay import delay_check, regression_delay
from .lsq import (
    Compressed,
    LeastSquaresSolution,
    block_length,
    compress,
    condition_number,
    covariance_note,
    solve_bounded,
)
from .regressors import (
    ALLOWANCE_BAND,
    EIV_FRACTION,
    QUANTUM_ROWS,
    MotorSignals,
    allowance_note,
    default_bandwidth,
    quantum_bandwidth,
)
from .results import FitSeries, IdentificationResult, SolverInfo, Value

__all__ = ["identify_actuator", "reversal_width"]

#: ``auto`` chooses the output-error fit where the quantum's band is below this fraction of
#: fs/10 (the regression would lose most of the fast transients), on logs of at most
#: ``OUTPUT_ERROR_ROWS`` rows (it holds them in memory; longer ones keep the regression with
#: the band from the quantum).
OUTPUT_ERROR_BAND = 0.5
OUTPUT_ERROR_ROWS = 1 << 18


def _agreement(actuator: Actuator, part: Log) -> float | None:
    """The identified rigid axis's response against the measured one of ``part`` (the
    first rows of the first log)."""
    axis = actuator if part.input != "torque" else dataclasses.replace(actuator,
                                                                       torque_constant=1.0)
    return agreement(Plant(axis), part.current, part.motor_position("the actuator's fit"),
                     part.dt, held=part.current_timing == "held")


def _same_rig(run: LogSource | Sequence[LogSource]) -> list[LogSource]:
    """One log, or several at one sampling rate and of one input, as a list."""
    runs = [run] if isinstance(run, (Log, SpooledLog)) else list(run)
    if not runs:
        raise ConfigError("run: expected at least one log")
    first = runs[0]
    for other in runs[1:]:
        if abs(other.fs / first.fs - 1) > 1e-3:
            raise ConfigError(f"{other.source}: sampled at {other.fs:.6g} Hz, {first.source} at "
                              f"{first.fs:.6g} Hz: logs fitted together need one rate "
                              f"(--resample HZ)")
        if other.input != first.input:
            raise ConfigError(f"{other.source}: its input is the motor {other.input}, "
                              f"{first.source}'s the motor {first.input}: fit them apart")
    seen: dict[tuple[int, bytes], str] = {}
    for one in runs:  # the same samples twice would shrink the intervals by √2
        key = _fingerprint(one)
        if key in seen:
            raise ConfigError(f"{one.source}: the same samples as {seen[key]}: a log counts "
                              f"once in a fit")
        seen[key] = one.source
    return runs


def _fingerprint(log: LogSource) -> tuple[int, bytes]:
    """A log's length and a digest of its first rows' current and position (two logs with
    both equal are one log given twice)."""
    head = log[0:min(log.n_samples, 4096)]
    motion = head.motor_position("the actuator's identification")
    return log.n_samples, hashlib.sha1(np.ascontiguousarray(head.current).tobytes()
                                       + np.ascontiguousarray(motion).tobytes()).digest()


def _allowance(regress: Callable[[float, float], Pass], bw: float,
               lower: list[float | None], sol: LeastSquaresSolution, late: float,
               width: int, without: Compressed | None
               ) -> tuple[np.ndarray, tuple[Finding, ...]]:
    """The band's, the delay's and the reversals' allowances, in quadrature: how far each
    estimate moves with the band lowered to :data:`ALLOWANCE_BAND` of itself, with the
    current taken ``late`` samples later (the shift the ``input_delay`` check found the
    regression's residual least at; below the check's limit a delay is not undone, but it
    biases the fit), and with the samples around each reversal of the motor left out
    (:func:`without_reversals`, ``width`` samples either side; ``without``: the main
    pass's sums without them); and the notes that say what they hold. Each is zeros, said
    in its note, where its regression is refused."""
    notes: list[Finding] = []
    def moved(band: float, shift: float, sums: Compressed | None = None) -> np.ndarray:
        data = whole(regress(band, shift)) if sums is None else sums
        other = solve_bounded(data, lower, remedy=actuator_remedy)
        return np.asarray(np.abs(sol.x - other.x))
    try:
        lowered = moved(bw * ALLOWANCE_BAND, 0.0)
        notes.append(Finding("allowance", allowance_note(bw * ALLOWANCE_BAND)))
    except IdentificationError as exc:
        notes.append(Finding("allowance", allowance_note(bw * ALLOWANCE_BAND, exc)))
        lowered = np.zeros_like(sol.x)
    shifted = np.zeros_like(sol.x)
    if late:
        try:
            shifted = moved(bw, late)
            notes.append(Finding(
                "delay",
                f"standard errors hold the delay's allowance too: the change of each "
                f"estimate with the current taken {late:.3g} samples later, where "
                f"the regression's residual is least"))
        except IdentificationError as exc:
            notes.append(Finding(
                "delay",
                f"standard errors without the delay's allowance: the regression "
                f"with the current {late:.3g} samples later was refused ({exc})"))
    try:
        if without is None:  # the type's None: gather keeps them whenever width > 0
            raise IdentificationError("the main pass kept no sums without the reversals")
        reversed_ = moved(bw, 0.0, without)
        notes.append(Finding(
            "reversals",
            f"standard errors hold the reversals' allowance too: the change of each "
            f"estimate with the {width} samples either side of each reversal of "
            f"the motor left out (the friction across a reversal's sample is not "
            f"the model's)"))
    except IdentificationError as exc:
        reversed_ = np.zeros_like(sol.x)
        notes.append(Finding(
            "reversals",
            f"standard errors without the reversals' allowance: the regression "
            f"without the samples around the reversals was refused ({exc})"))
    return np.asarray(np.sqrt(lowered**2 + shifted**2 + reversed_**2)), tuple(notes)


def _split(value: Value) -> tuple[float, Directional | None]:
    """A friction as the Actuator's mean and per-direction values."""
    if isinstance(value, Directional):
        return value.mean, value
    return float(value) if not isinstance(value, tuple) else value[0], None


def _estimates(values: dict[str, float], errs: dict[str, float], nominal: Actuator
               ) -> tuple[dict[str, Value], dict[str, Value], Actuator]:
    """The regression's values and errors by TOML name (a friction per direction as a
    :class:`~flexsense.plant.Directional`), and the identified actuator."""
    params: dict[str, Value] = {}
    stderr: dict[str, Value] = {}
    for nm in ("inertia", "viscous_friction", "coulomb_friction", "offset", "torque_constant"):
        if f"{nm}+" in values:
            params[nm] = Directional(float(values[f"{nm}+"]), float(values[f"{nm}-"]))
            stderr[nm] = Directional(float(errs[f"{nm}+"]), float(errs[f"{nm}-"]))
        else:
            params[nm] = float(values.get(nm, 0.0))
            stderr[nm] = float(errs.get(nm, 0.0))
    viscous, dry = _split(params["viscous_friction"]), _split(params["coulomb_friction"])
    actuator = dataclasses.replace(
        nominal, inertia=max(values["inertia"], 1e-300), torque_constant=values["torque_constant"],
        viscous_friction=viscous[0], coulomb_friction=dry[0], viscous_directions=viscous[1],
        coulomb_directions=dry[1], offset=float(values.get("offset", 0.0)))
    return params, stderr, actuator


def _regression_start(plant: Plant, runs: list[LogSource], coulomb: bool, offset: bool
                      ) -> Actuator:
    """The regression's actuator (band from the quantum), where the output-error fit starts."""
    try:
        return identify_actuator(plant, runs, coulomb=coulomb, offset=offset,
                                 method="lsq").plant.actuator
    except IdentificationError:
        return plant.actuator


def _undo_delay(runs: list[LogSource], second: LogSource | None, delay: float | str | None,
                bandwidth: float | None
                ) -> tuple[list[LogSource], LogSource | None, Check, float | None]:
    """The runs with the input's delay undone (given, or found on the first), the
    ``input_delay`` check of the first as it is then fitted, and the delay found."""
    lead = runs[0]
    band = default_bandwidth(lead.fs) if bandwidth is None else bandwidth
    sample = lead[0:min(lead.n_samples, QUANTUM_ROWS)]
    if delay == "auto":
        found = regression_delay(sample, band)
        seconds: float | None = found.delay
        check = delay_check(found, lead.dt, undone=True)
    else:
        seconds = None if delay is None else float(delay)
        check = delay_check(regression_delay(delayed(sample, seconds), band), lead.dt)
    runs = [delayed(r, seconds) for r in runs]
    second = None if second is None else delayed(second, seconds)
    return runs, second, check, seconds if delay == "auto" else None


def _delay_note(found: float | None) -> tuple[Finding, ...]:
    return () if found is None else (Finding(
        "delay", f"input delay {1e3 * found:.4g} ms found (delay auto: the shift of the "
        f"current that makes the regression's residual least) and undone"),)


def _checked(result: IdentificationResult, check: Check, found: float | None
             ) -> IdentificationResult:
    """The result with the ``input_delay`` check, and a found delay in its details."""
    details = dict(result.details) | ({} if found is None else {"delay": found})
    return dataclasses.replace(result, diagnostics=result.diagnostics.with_check(check),
                               details=details)


# its options are keyword-only, as scipy's
def identify_actuator(plant: Plant, run: LogSource | Sequence[LogSource], *,  # noqa: PLR0913
                      second: LogSource | None = None,
                      coulomb: bool = True, offset: bool = True,
                      bandwidth: float | None = None, friction: str = "symmetric",
                      method: str = "auto", delay: float | str | None = None,
                      chunk: int = DEFAULT_CHUNK) -> IdentificationResult:
    """Identify J_m, B_m, F_c and the offset (and k_t, given ``second``).

    Parameters
    ----------
    plant : Plant
        Its actuator gives the nominal J_mo, k_to (k_t is anchored there by default).
    run : Log or SpooledLog, or a sequence of them
        A log of the unloaded actuator (a spooled one is read in chunks: memory does not
        grow with its length, :func:`.motor_signal_chunks`), or several of one rig at one
        sampling rate, fitted together (their normal equations add up: two one-directional
        runs, one each way, give the friction in both directions).
    second : Log or SpooledLog, optional
        A second log with ``added_inertia > 0``: then k_t is identified too.
    coulomb, offset : bool
        Fit the Coulomb friction / the constant offset (both on by default).
    bandwidth : float, optional
        Zero-phase low-pass [rad/s]; default fs/10 (see :mod:`.regressors`).
    friction : {"symmetric", "asymmetric"}, optional
        ``asymmetric``: B_m and F_c per direction of motion (``viscous_friction`` and
        ``coulomb_friction`` are then :class:`flexsense.plant.Directional`). With the
        Coulomb terms the offset is not fitted: for a moving motor a constant torque is
        ``(F_c+ − F_c−)/2`` of them, so it is absorbed (reported as 0, said in the notes).
    method : {"auto", "lsq", "model"}, optional
        ``lsq``: the regression of this module; ``model``: the output-error fit of
        :mod:`.actuator_model` (nothing differentiated: a coarse encoder's quantization
        does not shrink J; symmetric friction, k_t anchored, logs of at most
        :data:`OUTPUT_ERROR_ROWS` rows); ``auto`` (default): ``model`` where the encoder's
        quantum would put noise in the regression's acceleration at fs/10 and
        :func:`.regressors.quantum_bandwidth` has to lower the band below
        :data:`OUTPUT_ERROR_BAND` of it, and the log allows it; ``lsq`` otherwise — the
        note says which and why.
    delay : float, "auto" or None, optional
        How much later [s] the current column was logged than the encoder, undone before
        the fit (:func:`flexsense.io.delay.delayed`; logs in memory); ``"auto"``: the shift
        that minimises the regression's residual on the first log
        (:func:`.input_delay.regression_delay`), reported in ``details["delay"]`` and the
        notes. Every fit carries the ``input_delay`` check (:mod:`.input_delay`).
    chunk : int, optional
        Rows per chunk of a long log (internal; the default suits it).

    Returns
    -------
    IdentificationResult
        ``kind="actuator"``, method ``"anchored"``, ``"added-inertia"`` or ``"model"``; its
        fit series holds every m-th sample of a log longer than :data:`.results.SERIES_POINTS`.

    Raises
    ------
    IdentificationError
        Rank-deficient excitation (e.g. constant velocity, or motion in one direction
        only for ``asymmetric``), solver failure.
    ConfigError
        An unknown ``friction``, a second run without an added inertia, or several logs of
        different sampling rates or inputs.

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
    if friction not in FRICTIONS:
        raise ConfigError(f"friction: expected one of {', '.join(FRICTIONS)}, found {friction!r}")
    if method not in METHODS:
        raise ConfigError(f"method: expected one of {', '.join(METHODS)}, found {method!r}")
    runs = _same_rig(run)
    runs, second, check, found = _undo_delay(runs, second, delay, bandwidth)
    rows = sum(r.n_samples for r in runs)
    if method == "model":
        why = ("a second run (k_t) needs the regression (method lsq)" if second is not None
               else "friction per direction needs the regression (method lsq)"
               if friction == "asymmetric"
               else f"the logs have {rows} rows, the output-error fit reads at most "
                    f"{OUTPUT_ERROR_ROWS}" if rows > OUTPUT_ERROR_ROWS else "")
        if why:
            raise ConfigError(f"method model: {why}")
        return _checked(identify_actuator_model(
            plant, runs, coulomb=coulomb, offset=offset,
            start=_regression_start(plant, runs, coulomb, offset), notes=_delay_note(found)), check, found)
    lead = runs[0]
    nominal = plant.actuator
    bw = default_bandwidth(lead.fs) if bandwidth is None else bandwidth
    quantum_note = ""
    # the first rows of the first log, read once: the band's quantum and the FRF check
    sample = lead[0:min(lead.n_samples, QUANTUM_ROWS)]
    if bandwidth is None:  # a coarse encoder: the band from its quantum (errors in variables)
        eiv, quantum = quantum_bandwidth(sample.motor_position("the actuator's identification"),
                                         lead.dt, bw)
        if eiv < OUTPUT_ERROR_BAND * bw and method == "auto" and second is None \
                and friction == "symmetric" and rows <= OUTPUT_ERROR_ROWS:
            return _checked(identify_actuator_model(
                plant, runs, coulomb=coulomb, offset=offset,
                start=_regression_start(plant, runs, coulomb, offset), notes=_delay_note(found) + (
                Finding("method", f"output error chosen (method auto): the encoder's quantum "
                        f"{quantum:.3g} (the log's smallest position step) would put more than "
                        f"{100 * EIV_FRACTION:g} % of noise in the regression's acceleration at "
                        f"fs/10 = {bw:.4g} rad/s and shrink J (errors in variables)"),)),
                check, found)
        if eiv < bw:
            quantum_note = (f"band {eiv:.4g} rad/s instead of fs/10 = {bw:.4g}: the encoder's "
                            f"quantum {quantum:.3g} (the log's smallest position step) would put "
                            f"more than {100 * EIV_FRACTION:g} % of noise in the acceleration and "
                            f"shrink J (errors in variables)")
            bw = eiv
    asymmetric = friction == "asymmetric"
    notes = _opening_notes(runs, second, found, quantum_note)
    if asymmetric and coulomb and offset:
        offset = False
        notes.append(Finding(
            "offset",
            "friction per direction: the offset is absorbed by the Coulomb terms "
            "(a constant torque on a moving motor is (F_c+ - F_c-)/2 of them) and "
            "reported as 0"))
    names = column_names(coulomb, offset, asymmetric)
    setup = _Regression(
        runs, lambda sig: regressor_columns(sig, coulomb, offset, asymmetric), names,
        [0.0] * (len(names) - offset) + [None] * offset,
        # blocks of the sandwich covariance (coloured residuals), from the whole data's length
        block_length(sum(r.n_samples for r in runs) + (second.n_samples if second else 0),
                     bw, lead.dt), chunk, asymmetric)
    if second is None:
        late = 0.0 if found is not None else check.value / lead.dt  # auto: undone
        fit, told = _anchored_fit(setup, bw, nominal.torque_constant, lead, late)
        notes += told
        method = "anchored"
    else:
        fit = _with_added_inertia(setup, second, bw)
        method = "added-inertia"
        notes.append(Finding(
            "torque_constant",
            f"k_t identified from a second run with {second.added_inertia:.6g} kg m^2 "
            f"added (the scale ambiguity of one run: condition number {fit.cond:.3g})"))
    sol = fit.sol
    if sol.active:
        notes.append(Finding(
            "bound",
            f"at a bound (the data push it below zero): {', '.join(sol.active)}"))
    notes.append(Finding("covariance", covariance_note(sol.covariance_kind, setup.block,
                                 periods=setup.block * bw * lead.dt / (2 * math.pi))))
    return _checked(_result(plant, fit, setup, method, notes, sample, bw), check, found)


@dataclass(frozen=True)
class _Fit:
    """A regression's result: the first run's pass (its series), the solution, the
    values and standard errors by name (k_t among them), the scale's condition number."""

    one: Pass
    sol: LeastSquaresSolution
    values: dict[str, float]
    errs: dict[str, float]
    cond: float


def _opening_notes(runs: Sequence[LogSource], second: LogSource | None,
                   found: float | None, quantum_note: str) -> list[Finding]:
    """The notes every regression starts with: the current's timing, the delay, the logs
    fitted together, the band's quantum and a log of the motor's torque (refused with a
    second run, which identifies k_t: such a log does not use it)."""
    lead = runs[0]
    notes = [Finding("timing", f"current taken as {lead.current_timing} (see flexsense.Log, "
                               f"current_timing)"), *_delay_note(found)]
    if len(runs) > 1:
        notes.append(Finding(
            "logs",
            f"{len(runs)} logs fitted together: " + ", ".join(r.source for r in runs)))
    if quantum_note:
        notes.append(Finding("quantum", quantum_note))
    if lead.input == "torque" or (second is not None and second.input == "torque"):
        if second is not None:
            raise ConfigError(f"{lead.source}: a second run identifies k_t, which a log of the "
                              f"motor torque does not use; identify from the torque log alone")
        notes.append(Finding(
            "input",
            "the log holds the motor torque: J_m, B_m, F_c and the offset are fitted "
            "to it directly, k_t is not used (reported as the plant's)"))
    return notes


@dataclass(frozen=True)
class _Regression:
    """What every pass of the regression takes: the logs, their regressor columns by
    name, the lower bounds (None: free), the covariance's block length, the rows read at
    a time, and whether the friction is per direction."""

    runs: Sequence[LogSource]
    columns: Callable[[MotorSignals], list[np.ndarray]]
    names: list[str]
    lower: list[float | None]
    block: int
    chunk: int
    asymmetric: bool


def _anchored_fit(setup: _Regression, bw: float, nominal: float, lead: LogSource, late: float
                  ) -> tuple[_Fit, tuple[Finding, ...]]:
    """J_m, B_m, F_c and the offset with k_t anchored at the plant's ``nominal`` (1 for a
    log of the motor's torque, k_t reported as the plant's), their errors with the
    allowances (:func:`_allowance`; ``late``: the delay left in the log, in samples), and
    the notes: the anchoring and the allowances'."""
    kt = 1.0 if lead.input == "torque" else nominal

    def regress(band: float, late: float = 0.0, also_without: int = 0) -> Pass:
        return gather(setup.runs, band, setup.columns, setup.chunk, lambda sig, cols: compress(
            np.column_stack(cols), kt * sig.current, setup.names, block=setup.block), late,
            also_without=also_without)

    width = reversal_width(bw, lead.dt)
    one = regress(bw, also_without=width)  # the reversals' refit from the same chunks
    data = whole(one)
    if setup.asymmetric:
        check_directions(one, " + ".join(r.source for r in setup.runs))
    # the Gram of [regressors, k_t i] is that of the homogeneous regressor [.., i]
    cond = condition_number(data.gram)
    sol = solve_bounded(data, setup.lower, remedy=actuator_remedy)
    values = dict(zip(setup.names, sol.x))
    notes: list[Finding] = []
    if lead.input != "torque":
        notes.append(Finding(
            "torque_constant",
            f"k_t anchored at the plant's {kt:.6g} N m/A: from current and motion alone "
            f"k_t, J_m, B_m, F_c and the offset share one unknown scale (condition number "
            f"of the homogeneous regressor: {cond:.3g}); give a second run with a "
            f"known added inertia to identify k_t"))
    allowance, told = _allowance(regress, bw, setup.lower, sol, late, width,
                                 one.without_reversals)
    errs = dict(zip(setup.names, np.hypot(sol.stderr, allowance)))
    values["torque_constant"], errs["torque_constant"] = nominal, 0.0
    return _Fit(one, sol, values, errs, cond), (*notes, *told)


def _with_added_inertia(setup: _Regression, second: LogSource, bw: float) -> _Fit:
    """k_t from a second run with a known added inertia: the current stays the output (its
    sensor noise is the only output noise), with u = 1/k_t,
    ``i = (J/k_t) θ̈ + (B/k_t) θ̇ + (F_c/k_t) s + offset/k_t (+ J_add u θ̈)``."""
    runs, columns, chunk, names = setup.runs, setup.columns, setup.chunk, setup.names
    lower, block, asymmetric = setup.lower, setup.block, setup.asymmetric
    if not second.added_inertia > 0:
        raise ConfigError(f"{second.source}: the second run needs added_inertia > 0")
    added = second.added_inertia
    ratio = [f"{nm}/k_t" for nm in names] + ["1/k_t"]
    one = gather(runs, bw, columns, chunk, lambda sig, cols: compress(
        np.column_stack(cols + [np.zeros(sig.n_samples)]), sig.current, ratio, block=block))
    two = gather([second], bw, columns, chunk, lambda sig, cols: compress(
        np.column_stack(cols + [added * sig.acceleration]), sig.current, ratio, block=block))
    d1 = whole(one)
    if asymmetric:
        check_directions(one, runs[0].source)
        check_directions(two, second.source)
    # run 1 alone, less its zero column: the homogeneous regressor [.., i]
    kept = [i for i in range(len(ratio) + 1) if i != len(names)]
    cond = condition_number(d1.gram[np.ix_(kept, kept)])
    sol = solve_bounded(d1 + whole(two), lower + [0.0], remedy=actuator_remedy)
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
    return _Fit(one, sol, values, errs, cond)


def _result(plant: Plant, fit: _Fit, setup: _Regression, method: str, notes: list[Finding],
            sample: Log, bw: float) -> IdentificationResult:
    """The identification result of the regression ``setup`` (its series: the first run's
    motor torque against the model's; its checks)."""
    nominal, names = plant.actuator, setup.names
    coulomb = any(nm.startswith("coulomb_friction") for nm in names)
    one, sol, values = fit.one, fit.sol, fit.values
    params, stderr, actuator = _estimates(values, fit.errs, nominal)
    rms = math.sqrt(sol.rss / sol.n_rows)
    percent = 100.0 * (1.0 - math.sqrt(sol.rss / sol.b_norm2)) if sol.b_norm2 > 0 else math.nan
    measured = (1.0 if sample.input == "torque" else values["torque_constant"]) * np.concatenate(
        one.current)
    model = np.concatenate(one.rows) @ np.array([values[nm] for nm in names])
    return IdentificationResult(
        kind="actuator", method=method,
        parameters=params, stderr=stderr,
        rms_residual=rms, fit_percent=percent, condition_number=sol.condition_number,
        n_samples=sol.n_rows, solver=SolverInfo("CLARABEL", sol.status, sol.solve_time),
        plant=dataclasses.replace(plant, actuator=actuator),
        details={"delta_inertia": values["inertia"] - nominal.inertia,
                 "delta_torque_constant": values["torque_constant"] - nominal.torque_constant,
                 "scale_condition": fit.cond, "bandwidth": bw},
        notes=tuple(notes),
        series=FitSeries(np.concatenate(one.time), measured, model, "motor torque k_t i [N m]"),
        diagnostics=diagnose(params, {"inertia": nominal.inertia},
                             FitFigures(measured, model, sol.condition_number, len(names)),
                             bounded=("viscous_friction",) + (("coulomb_friction",)
                                                              if coulomb else ()),
                             frf=frf_check(_agreement(actuator, sample)),
                             excitation=(spectral_lines(sample.current),
                                         3 if setup.asymmetric else 2)
                             ).with_check(direction_check(measured - model,
                                                          np.concatenate(one.direction))))
