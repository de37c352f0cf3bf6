"""The estimation step of a job on one log, in memory or over a log longer than memory.

:func:`estimate_log` is the function behind ``flexsense estimate`` and every ``flexsense
batch`` estimation. Its work is :func:`estimate_table`: the estimate's columns go to a row
store (:class:`flexsense.dsp.RowStore`, on a temporary file when the log is longer than a
chunk) as the estimators produce them — the Kalman filter and the smoother over the log in
chunks (:mod:`flexsense.observers.smoother`), the friction sign by the chunked zero-phase
filter — and the errors against the log's truth add up chunk by chunk, so the memory of an
estimate does not grow with the log. The paper's chain (eq. 14 to eq. 49) runs on the
whole log in memory: it is not chunked.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from types import TracebackType
from typing import Any

import numpy as np

from ..dsp import (
    DEFAULT_CHUNK,
    RowStore,
    chunk_ranges,
    every_row,
    friction_velocity_chunks,
    held_from_sampled,
)
from ..errors import ConfigError, ObserverDesignError
from ..io import Log, LogSource
from ..io.delay import MAX_DELAY, shifted_rows
from ..io.sensors import sensor_targets
from ..observers import (
    PaperEstimator,
    TorqueModel,
    TorqueSpec,
    filter_chunks,
    kalman_design,
    paper_offline,
    smoother_chunks,
)
from ..observers.chain import check_ungeared
from ..observers.hindsight import HINDSIGHT_ROWS
from ..observers.kalman import KalmanDesign
from ..observers.riccati import STIFF_ADVICE
from ..observers.start import START_SECONDS, start_state
from ..observers.torque_model import GENERIC_KINDS
from ..observers.tuning import SearchRows
from ..plant import (
    DEFAULT_CURRENT_NOISE,
    Plant,
    output_matrix,
    require_chain,
    shaft_torque_row,
)
from ..plant.lumping import lump_command
from ..records import Finding, Record, plain
from .accuracy import sensor_agreement, truth_columns, truth_errors, unknown_truth
from .from_log import TuningContext, TuningRequest, encoder_quantum_of, tuned, tuned_to_hindsight
from .inputs import TRUE_INDEXED, check_truth_matches, plant_for_input
from .options import EstimateOptions
from .plausibility import (
    check_finite,
    estimate_checks,
    record_current_coherence,
    torque_scale,
    tuning_warnings,
)
from .standstill import friction_at_rest

__all__ = ["Estimate", "EstimateTable", "estimate_log", "estimate_table", "unknown_truth"]

DEFAULT_TORQUE_MODEL = {"kalman": TorqueSpec("double-integrated-random-walk"),
                        "smoother": TorqueSpec("integrated-random-walk")}


@dataclass(frozen=True)
class Estimate(Record):
    """What :func:`estimate_log` found.

    Attributes
    ----------
    columns : mapping of str to ndarray, each shape (N,)
        ``time``, ``tau_ref``, ``theta_1..n``, ``tau_ext`` (the paper's method adds
        ``disturbance``; kalman/smoother add the ±2σ band ``tau_ext_lo``, ``tau_ext_hi``,
        and the estimated ``shaft_torque_i`` of each spring the log has a transducer on).
    summary : mapping
        JSON-ready: method, variant, n_samples, fs, bandwidth, and — when the log has
        ``true_tau_ext_*`` columns — NRMSE (``nrmse``, and ``nrmse_varying`` with the
        means removed) and RMS error against them, and ``band_coverage``, the share of
        samples at which the ±2σ band holds the truth; ``standstill``: where the motor
        was at rest and by how much the band was widened there
        (:func:`.standstill.friction_at_rest`); ``sensors``: each transducer's
        NRMSE (both ways), RMS error and correlation against its estimate; ``warnings``:
        what the method does not model.
    truth : ndarray, shape (N,) or None
        The log's total true external torque, when present (for plots).
    design : KalmanDesign or None
        Kalman/smoother: the design they ran with, everything the options left to the log
        (quantum, delay's shift aside, kind, intensity) set — the same one for
        :class:`flexsense.observers.SteadyStateKalman` (``step()``) or an export. For a
        plant with a viscous friction per direction its ``loads`` end with 0: the known
        motor torque ``−ΔB_m |θ̇_m|``, the speed from :func:`flexsense.dsp.friction_velocity_chunks`.
    """

    columns: Mapping[str, np.ndarray]
    summary: Mapping[str, Any]
    truth: np.ndarray | None = field(default=None, repr=False)
    design: KalmanDesign | None = field(default=None, repr=False)


@dataclass(frozen=True)
class EstimateTable:
    """What :func:`estimate_table` found: the estimate's rows on a store, and the summary.

    Close it (or use it as a context manager) to release the store's temporary file.

    Attributes
    ----------
    names : tuple of str
        The columns, in file order (those of :attr:`Estimate.columns`).
    store : RowStore
        N rows of ``names``.
    summary : mapping
        As :attr:`Estimate.summary`.
    truth_names : tuple of str
        The log's ``true_tau_ext_*`` columns, whose sum the summary compares with.
    load_names : tuple of str
        The ``load_torque_i`` columns the estimator took as known inputs: the truth it is
        compared with is the sum above less these.
    design : KalmanDesign or None
        As :attr:`Estimate.design`.
    """

    names: tuple[str, ...]
    store: RowStore = field(repr=False)
    summary: Mapping[str, Any]
    truth_names: tuple[str, ...] = ()
    load_names: tuple[str, ...] = ()
    design: KalmanDesign | None = field(default=None, repr=False)

    def blocks(self, chunk: int = DEFAULT_CHUNK) -> Iterator[dict[str, np.ndarray]]:
        """The rows in order, ``chunk`` at a time, as column name → values (for
        :func:`flexsense.io.write_table_chunks`).

        Parameters
        ----------
        chunk : int, optional

        Yields
        ------
        dict of str to ndarray
        """
        for a, b in chunk_ranges(self.store.n_rows, chunk):
            rows = self.store.read(a, b)
            yield {nm: rows[:, j] for j, nm in enumerate(self.names)}

    def every(self, step: int) -> dict[str, np.ndarray]:
        """Every ``step``-th row (a plot of a long estimate), column name → values.

        Parameters
        ----------
        step : int

        Returns
        -------
        dict of str to ndarray
        """
        rows = every_row(self.store.read, self.store.n_rows, step)
        return {nm: rows[:, j] for j, nm in enumerate(self.names)}

    def to_dict(self) -> dict[str, Any]:
        """The column names and the summary as plain data (the rows stay on the store).

        Returns
        -------
        dict
        """
        return {"names": list(self.names), "summary": plain(self.summary),
                "truth_names": list(self.truth_names), "load_names": list(self.load_names)}

    def close(self) -> None:
        """Release the store."""
        self.store.close()

    def __enter__(self) -> EstimateTable:
        return self

    def __exit__(self, kind: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()


def estimate_table(plant: Plant, log: LogSource, options: EstimateOptions, *,
                   plant_name: str = "plant", chunk: int = DEFAULT_CHUNK) -> EstimateTable:
    """:func:`estimate_log` with the rows on a store (see the module notes): memory that
    does not grow with the log for the Kalman filter and the smoother.

    Parameters
    ----------
    plant : Plant
        The identified plant.
    log : Log or SpooledLog
    options : EstimateOptions
    plant_name : str, optional
        The plant's file or preset, for messages.
    chunk : int, optional
        Rows per chunk (internal; the default suits it).

    Returns
    -------
    EstimateTable

    Raises
    ------
    ConfigError
        Options that are not EstimateOptions, the paper's method on a plant without a
        chain, an external-torque mass that the plant does not have, or a
        ``shaft_torque_i`` column of a spring it does not have.
    DataError
        A log whose ``true_*`` columns belong to another chain.
    """
    if not isinstance(options, EstimateOptions):  # a method's name given for the options
        raise ConfigError(f"options: expected EstimateOptions, found {options!r}")
    if options.method == "paper":
        chain = require_chain(plant, "the paper's method (for a rigid axis use method kalman "
                              "or smoother)", name=plant_name)
        check_ungeared(chain, plant_name, "--method smoother or kalman")
    check_truth_matches(log, plant)
    if options.ext_mass is not None and options.ext_mass > plant.n_masses:
        raise ConfigError(f"ext_mass: expected a mass 0..{plant.n_masses} (0: the motor), found "
                          f"{options.ext_mass}")
    plant = plant_for_input(plant, log)  # a torque log: k_t i is the logged torque
    n = log.n_samples
    bw = plant.observer.g_ref if options.bandwidth is None else options.bandwidth
    timing = log.current_timing if options.current_timing is None else options.current_timing
    thetas = [f"theta_{i + 1}" for i in range(plant.n_masses)]
    paper = options.method == "paper"
    targets = sensor_targets(log.sensor_names, plant.n_masses, log.source)
    sensors = _Sensors.of(targets)
    shafts, encoders, loads = sensors.shafts, sensors.encoders, sensors.loads
    inputs = () if paper else tuple(loads)  # the known loads the model takes
    names = (["time"] + ["disturbance"] * paper + ["tau_ref"] + thetas + ["tau_ext"]
             + ["tau_ext_lo", "tau_ext_hi"] * (not paper) + list(shafts) * (not paper))
    store = RowStore.for_rows(n, len(names))
    try:
        if paper:
            variant = "causal" if options.causal else "zero-phase"
            _paper(plant, log[0:n], options, bw, timing, store)
        else:
            variant = "zero-lag" if options.method == "smoother" else "causal"
            try:
                found = _kalman(plant, log, options, bw, timing, store, chunk, sensors)
            except ObserverDesignError as exc:
                if STIFF_ADVICE not in str(exc):
                    raise
                raise ObserverDesignError(f"{exc}: {lump_command(plant_name, log.fs, targets)}"
                                          ) from None
        check_finite(log, names, store, chunk)
        summary: dict[str, object] = {"method": options.method, "variant": variant,
                                      "n_samples": n, "fs": log.fs, "bandwidth": bw,
                                      "current_timing": timing}
        kalman = [] if paper else _kalman_summary(found, plant, log, names, store,
                                                  options.ext_mass, chunk, summary)
        record_current_coherence(log, names, store, summary)  # the estimate as carried
        sign = None if paper else found.get("current_sign")
        warnings = _model_warnings(plant, options, log.has_motor_encoder) + estimate_checks(
            plant, log, timing, summary, sign=sign) + kalman
        warnings += _sensors_summary(paper, list(shafts), list(encoders), list(loads), summary)
        warnings += torque_scale(plant, log, names, store, options.ext_mass, chunk, summary)
        if warnings:
            summary["warnings"] = warnings
        if log.input == "torque":
            summary["motor_input"] = "torque (k_t not used; --current-noise in N m)"
        if log.preparation:  # what --join / --resample did to the files
            summary["input"] = dict(log.preparation)
        summary.update(truth_errors(log, names, store, bw, chunk, inputs))
        unused = [nm for nm in log.truth_names
                  if nm.startswith("true_tau_ext") and not TRUE_INDEXED.match(nm)]
        if unused:  # an external torque's truth without its mass is said, not dropped
            summary["unused_truth"] = unused
        if shafts and not paper:
            summary["sensors"] = sensor_agreement(log, names, list(shafts), store, bw, chunk)
            summary["transducers_fused"] = options.transducer_noise is not None
    except BaseException:
        store.close()
        raise
    return EstimateTable(tuple(names), store, summary, tuple(truth_columns(log)), inputs,
                         None if paper else found["design"])


def _kalman_summary(found: dict[str, Any], plant: Plant, log: LogSource, names: list[str],
                    store: RowStore, ext_mass: int | None, chunk: int,
                    summary: dict[str, object]) -> list[Finding]:
    """What the Kalman filter or smoother found (the quantum, the friction at rest, the
    Riccati solver, the delay, the tuning) into ``summary``; their warnings."""
    warnings: list[Finding] = []
    quantum = found["encoder_quantum"]
    summary["encoder_quantum"] = {k: v for k, v in quantum.items() if k != "warning"}
    rest = friction_at_rest(plant, log, names, store, float(quantum["value"]), ext_mass, chunk,
                            causal=summary["variant"] == "causal")
    if rest is not None:
        summary["standstill"] = rest
    summary["riccati"] = found["design"].riccati  # schur, or doubling (long chains)
    if "warning" in quantum:
        warnings.append(quantum["warning"])
    if "delay" in found:
        summary["delay"] = found["delay"]
        if found["delay"].get("at_search_edge"):
            warnings.append(Finding("delay", f"the likelihood is largest at the edge of the "
                                    f"search (±{MAX_DELAY * 1e3:g} ms): give --delay SECONDS"))
    warnings.extend(found["warnings"])
    for key in ("torque_model", "current_noise"):
        if key in found:
            summary[key] = found[key]
    if "tuning" in found:
        summary["tuning"] = found["tuning"]
        warnings += tuning_warnings(found["tuning"])
    return warnings


def _sensors_summary(paper: bool, shafts: list[str], encoders: list[str], loads: list[str],
                     summary: dict[str, object]) -> list[Finding]:
    """The chain's sensors the method uses into ``summary``; what the paper's method
    leaves unused, as warnings."""
    if not paper:
        if encoders:
            summary["encoders"] = ["position", *encoders]
        if loads:
            summary["known_loads"] = loads
        return []
    out: list[Finding] = []
    if shafts:
        out.append(Finding("sensors", f"the paper's method does not estimate shaft torques; "
                           f"{', '.join(shafts)} not compared (use --method smoother)"))
    if encoders:
        out.append(Finding("sensors", f"the paper's method uses the motor's encoder only; "
                           f"{', '.join(encoders)} not used (use --method smoother)"))
    if loads:
        out.append(Finding("sensors", f"the paper's method does not take known loads; "
                           f"{', '.join(loads)} counted in tau_ext"))
    return out


def _model_warnings(plant: Plant, options: EstimateOptions, motor: bool) -> list[Finding]:
    """What of the plant the chosen estimator does not model (it uses the mean instead);
    ``motor``: whether the log has the motor's encoder (the speed the Kalman filter and
    smoother take a direction-dependent viscous friction from)."""
    act = plant.actuator
    left_out = []
    if options.method == "paper" and options.causal:
        if not act.is_symmetric:
            left_out.append("the direction-dependent friction (its mean is used)")
    elif options.method != "paper" and act.viscous_asymmetry and not motor:
        left_out.append(f"the direction-dependent viscous friction (B_m+ = "
                        f"{act.viscous.positive:.6g}, B_m- = {act.viscous.negative:.6g}; the "
                        f"mean {act.viscous_friction:.6g} is used: the log has no motor "
                        f"encoder to take the motor's speed from)")
    if options.method == "paper" and plant.chain is not None and not plant.chain.is_free:
        left_out.append("the chain's friction to the frame (ground_damping, ground_coulomb; "
                        "the paper's chain is free)")
    variant = f"{options.method}{' --causal' if options.causal else ''}"
    return [Finding("model", f"{variant} does not model {what}: an error of the estimate "
                             f"follows it") for what in left_out]


def _paper(plant: Plant, log: Log, options: EstimateOptions, bw: float, timing: str,
           store: RowStore) -> None:
    """The paper's chain over the whole log (in memory), its columns to ``store``."""
    held = log.current if timing == "held" else held_from_sampled(log.current)
    if options.causal:
        # the observers take the current held over each interval
        est = PaperEstimator(plant, log.dt, chain_bandwidth=bw).run(
            held, log.motor_position("the paper's method"), log.velocity)
    else:
        est = paper_offline(plant, log.current, log.motor_position("the paper's method"),
                            log.dt, bandwidth=bw, current_timing=timing)
    store.write(0, np.column_stack([log.time, est.disturbance, est.tau_ref, est.theta,
                                    est.tau_ext]))


def _torque_kinds(options: EstimateOptions
                  ) -> tuple[tuple[TorqueSpec, ...], tuple[TorqueSpec, ...]]:
    """The torque model's kinds the likelihood chooses among (the option's, or each
    generic kind for ``auto``), and those the causal filter's hindsight searches (the
    option's kind, or each generic kind)."""
    default = DEFAULT_TORQUE_MODEL[options.method]
    generic = (default, *(TorqueSpec(k) for k in GENERIC_KINDS if k != default.kind))
    given = options.torque_model if isinstance(options.torque_model, TorqueSpec) else None
    return (generic if options.torque_model == "auto" else (given or default,),
            generic if given is None else (given,))


@dataclass(frozen=True)
class _Sensors:
    """A log's sensor columns by kind: name → spring (``shafts``) or mass (``encoders``,
    ``loads``), in that number's order."""

    shafts: dict[str, int]
    encoders: dict[str, int]
    loads: dict[str, int]

    @classmethod
    def of(cls, targets: dict[str, tuple[str, int]]) -> _Sensors:
        """From :func:`flexsense.io.sensors.sensor_targets`."""
        ordered = sorted(targets.items(), key=lambda t: t[1])
        shafts, encoders, loads = ({nm: i for nm, (k, i) in ordered if k == kind}
                                   for kind in ("shaft_torque", "position", "load_torque"))
        return cls(shafts, encoders, loads)


@dataclass(frozen=True)
class _LogRows:
    """The rows of a log as the Kalman filter and the smoother take them
    (:data:`flexsense.observers.smoother.Rows`): the input held over each interval with its
    delay undone (``shift`` samples; :meth:`shifted` gives the rows at the delay the tuning
    found), the motor's encoder then the chain's ``measured`` sensors, the friction's sign
    from ``motion`` (the friction's velocity) and the known torques: the ``loads`` columns,
    then ``viscous |θ̇_m|`` where ``viscous`` (−ΔB_m) is not 0."""

    log: LogSource
    timing: str
    measured: tuple[str, ...]
    loads: tuple[str, ...]
    viscous: float
    motion: RowStore
    shift: float

    def shifted(self, samples: float) -> _LogRows:
        """These rows with the input read ``samples`` later."""
        return dataclasses.replace(self, shift=samples)

    def current(self, a: int, b: int) -> np.ndarray:
        """The input the model takes over rows [a, b): taken ``shift`` samples later
        (:func:`flexsense.io.delay.shifted_rows`), held over each interval."""
        n, log = self.log.n_samples, self.log

        def raw(lo: int, hi: int) -> np.ndarray:
            return shifted_rows(lambda c, d: log[c:d].current, n, lo, hi, self.shift)

        if self.timing == "held":
            return raw(a, b)
        return held_from_sampled(raw(a, min(b + 1, n)))[:b - a]

    def __call__(self, a: int, b: int) -> tuple[np.ndarray, ...]:
        part = self.log[a:b] if self.timing == "held" else self.log[a:min(b + 1, self.log.n_samples)]
        measured = [part.sensors[nm][:b - a] for nm in self.measured]
        if part.position is not None:
            measured.insert(0, part.position[:b - a])
        # the motor's encoder, then the chain's sensors, in the design's order
        position = measured[0] if len(measured) == 1 else np.column_stack(measured)
        velocity = self.motion.read(a, b)[:, 0]
        out: tuple[np.ndarray, ...] = (self.current(a, b), position, np.sign(velocity))
        if self.loads or self.viscous:  # known torques, held over the sample like the current
            out += (np.column_stack([part.sensors[nm][:b - a] for nm in self.loads] + (
                [self.viscous * np.abs(velocity)] if self.viscous else [])),)
        return out


def _kalman(plant: Plant, log: LogSource, options: EstimateOptions, bw: float, timing: str,
            store: RowStore, chunk: int, sensors: _Sensors) -> dict[str, Any]:
    """The Kalman filter or the smoother over the log in chunks, its columns to ``store``
    (and the torque of each spring of the ``sensors``' shafts from the states); the
    motor's encoder and the log's encoders are its measurements — the transducers too when
    their noise is given — and its loads known inputs. Without a motor encoder the
    friction's sign is that of the first chain encoder (gears keep the direction)."""
    shafts, encoders, loads = sensors.shafts, sensors.encoders, sensors.loads
    n, dt = log.n_samples, log.dt
    causal = options.method == "kalman"
    fused = options.transducer_noise is not None
    motor = log.has_motor_encoder
    first = next(iter(encoders), "")  # the friction's direction without a motor encoder

    def direction(part: Log) -> np.ndarray:
        return part.position if part.position is not None else part.sensors[first]

    specs, kinds = _torque_kinds(options)
    masses = () if options.ext_mass is None else (options.ext_mass,)
    quantum = encoder_quantum_of(log, options, "position" if motor else first)
    auto = options.torque_intensity == "auto"
    noise_auto = options.current_noise == "auto"
    # the direction-dependent part of the motor's viscous friction, −ΔB_m |θ̇_m|, a known
    # torque on the motor (mass 0) after the log's known loads: it needs the motor's speed
    viscous = -plant.actuator.viscous_asymmetry if motor else 0.0
    known = [*loads.values(), *((0,) if viscous else ())]

    @functools.cache  # each (kind, intensity, noise) designed once: the searches share them
    def design_for(spec: TorqueSpec, intensity: float | None, sigma: float | None
                   ) -> KalmanDesign:
        return kalman_design(
            plant, dt, model=TorqueModel(masses=masses, kind=spec.kind,
                                         frequency=spec.frequency, intensity=intensity),
            current_noise=(sigma if sigma is not None else DEFAULT_CURRENT_NOISE if noise_auto
                           else float(options.current_noise)),
            encoder_resolution=quantum["value"],
            encoders=[0, *encoders.values()] if motor else list(encoders.values()),
            loads=known, transducers=list(shafts.values()) if fused else [],
            transducer_noise=options.transducer_noise)

    fixed, delay = options.torque_intensity, options.delay
    ref, size = output_matrix(plant)[2], plant.n_dof
    shaft = [shaft_torque_row(plant, i) for i in shafts.values()]
    with RowStore.for_rows(n, 1) as motion:
        # the friction's velocity from the encoder: causal for the filter, zero phase for
        # the smoother
        friction_velocity_chunks(lambda a, b: direction(log[a:b])[:, np.newaxis], n,
                                 motion.write, dt, bw, causal=causal, chunk=chunk)
        rows = _LogRows(log, timing, (*encoders, *(shafts if fused else ())), tuple(loads),
                        viscous, motion, 0.0 if delay in (None, "auto") else float(delay) / dt)

        def put(a: int, states: np.ndarray) -> None:
            m = states.shape[0]
            tau_ext = states[:, torque]
            store.write(a, np.column_stack([
                log[a:a + m].time, states[:, :2 * size] @ ref, states[:, 1:size], tau_ext,
                tau_ext - band, tau_ext + band] + [states[:, :2 * size] @ row for row in shaft]))

        # the first state from the first samples: a log may open with the rig moving
        first_rows = rows(0, min(n, max(3, math.ceil(START_SECONDS / dt))))[1]
        context = TuningContext(plant, design_for, rows, n, dt, first_rows, bool(known),
                                quantum["value"])
        done = tuned(context, TuningRequest(
            specs, None if isinstance(fixed, str) else fixed, delay, auto,
            DEFAULT_CURRENT_NOISE if noise_auto else None, options.intensity_range))
        design, found, undone = done.design, done.found, done.rows
        # the kind and intensity nearest the smoother, unless the intensity's range is given
        if causal and auto and "tuning" in found and options.intensity_range is None:
            design = tuned_to_hindsight(
                dataclasses.replace(context, rows=undone),
                SearchRows(*undone(0, min(n, HINDSIGHT_ROWS))),
                kinds, DEFAULT_TORQUE_MODEL["smoother"], found, design) or design
        found["encoder_quantum"], found["design"] = quantum, design
        torque = design.torque_rows[0]
        band = 2.0 * float(np.sqrt(design.p_filt[torque, torque] if causal
                                   else design.p_smooth[torque, torque]))
        run = filter_chunks if causal else smoother_chunks
        run(plant, design, n, undone, put, chunk=chunk,
            x0=start_state(plant, design, first_rows, dt))
    return found


def estimate_log(plant: Plant, log: LogSource, options: EstimateOptions, *,
                 plant_name: str = "plant", chunk: int = DEFAULT_CHUNK) -> Estimate:
    """Estimate the reflected torque, the chain's motion and the external torque.

    The estimators read ``time``, ``current`` and ``position`` only (``velocity`` too
    for the causal paper chain when logged); ``true_*`` columns are used for the
    summary's errors alone. ``plant_name`` (the plant's file or preset) is for messages.

    Parameters
    ----------
    plant : Plant
        The identified plant.
    log : Log or SpooledLog
    options : EstimateOptions
    plant_name : str, optional
        The plant's file or preset, for messages.
    chunk : int, optional
        Rows per chunk of the estimators (internal, :func:`estimate_table`).

    Returns
    -------
    Estimate

    Raises
    ------
    ConfigError
        The paper's method on a plant without a chain, or an external-torque mass that the
        plant does not have.
    DataError
        A log whose ``true_*`` columns belong to another chain.

    Examples
    --------
    >>> from flexsense import EstimateOptions, estimate_log, log_from_simulation, preset
    >>> from flexsense.plant import interaction_run
    >>> plant = preset("table1")
    >>> log = log_from_simulation(interaction_run(plant, 2.0, n_samples=6000))
    >>> est = estimate_log(plant, log, EstimateOptions("smoother"))
    >>> bool(est.summary["nrmse"]["tau_ext"] < 0.05)
    True
    """
    with estimate_table(plant, log, options, plant_name=plant_name, chunk=chunk) as table:
        rows = table.store.read(0, log.n_samples)
        columns = {nm: rows[:, j].copy() for j, nm in enumerate(table.names)}
        summary = table.summary
        truth_names, load_names = table.truth_names, table.load_names
    truth = None
    if truth_names:
        whole = log[0:log.n_samples]
        truth = unknown_truth(whole, truth_names, load_names)
    return Estimate(columns, summary, truth, table.design)
