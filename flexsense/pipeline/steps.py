"""The steps of a job on one log: identify the actuator, identify the chain, estimate.

These are the functions behind ``flexsense identify``, ``flexsense estimate`` and every
``flexsense batch`` job, so a batch job computes exactly what the single commands do.
Options are frozen, validated records; the results hold arrays and a JSON-ready summary
and write nothing (the caller decides where outputs go).
"""

from __future__ import annotations

import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, fields, replace
from typing import Any

import numpy as np

from ..dsp import friction_sign, held_from_sampled
from ..errors import ConfigError, DataError
from ..ident import IdentificationResult, identify_actuator, identify_chain, identify_chain_model
from ..io.log import CURRENT_TIMINGS, CurrentTiming, Log
from ..observers import (
    PaperEstimator,
    SteadyStateKalman,
    TorqueModel,
    TorqueSpec,
    comparison_window,
    estimate_errors,
    kalman_design,
    paper_offline,
    rts_smoother,
)
from ..plant import (
    DEFAULT_CURRENT_NOISE,
    DEFAULT_ENCODER_RESOLUTION,
    Plant,
    check_nonnegative,
    check_positive,
    output_matrix,
    require_chain,
)
from ..records import Record

__all__ = [
    "IdentifyOptions",
    "EstimateOptions",
    "Estimate",
    "identify_log",
    "estimate_log",
    "check_truth_matches",
]

_TRUE_INDEXED = re.compile(r"^true_(theta|omega|tau_ext)_(\d+)$")
DEFAULT_TORQUE_MODEL = {"kalman": TorqueSpec("double-integrated-random-walk"),
                        "smoother": TorqueSpec("integrated-random-walk")}


def _check_choice(where: str, value: object, choices: tuple[str, ...]) -> None:
    if value not in choices:
        raise ConfigError(f"{where}: expected one of {', '.join(choices)}, found {value!r}")


def _check_optional_positive(owner: str, name: str, value: float | None) -> None:
    if value is not None:
        check_positive(owner, name, value)


@dataclass(frozen=True)
class IdentifyOptions:
    """How to identify from a log (the options of ``flexsense identify``).

    Parameters
    ----------
    kind : {"actuator", "chain"}
    method : {"paper", "corrected", "model"}
        Chain only (default ``corrected``).
    per_spring : bool
        Chain, ``model`` method: one stiffness and damping per spring.
    coulomb, offset : bool
        Actuator: fit Coulomb friction / a constant offset (default both).
    bandwidth : float or None
        Zero-phase low-pass of the regressors [rad/s] (None: fs/10).
    current_timing : {"held", "sampled"} or None
        How the log's current relates to its position samples (DESIGN.md, point 5); None
        (default): the log's own (held, or sampled for a joined or resampled current).
    """

    kind: str = "actuator"
    method: str = "corrected"
    per_spring: bool = False
    coulomb: bool = True
    offset: bool = True
    bandwidth: float | None = None
    current_timing: CurrentTiming | None = None

    def __post_init__(self) -> None:
        _check_choice("kind", self.kind, ("actuator", "chain"))
        _check_choice("method", self.method, ("paper", "corrected", "model"))
        if self.current_timing is not None:
            _check_choice("current_timing", self.current_timing, CURRENT_TIMINGS)
        _check_optional_positive("identify", "bandwidth", self.bandwidth)
        if self.per_spring and not (self.kind == "chain" and self.method == "model"):
            raise ConfigError("per_spring: needs kind 'chain' and method 'model'")

    def to_dict(self) -> dict[str, object]:
        """The options as plain data (batch results and their input hash).

        Returns
        -------
        dict
        """
        return {f.name: getattr(self, f.name) for f in fields(self)}


@dataclass(frozen=True)
class EstimateOptions:
    """How to estimate from a log (the options of ``flexsense estimate``).

    Parameters
    ----------
    method : {"paper", "kalman", "smoother"}
        The paper's chain (zero phase, or causal with ``causal``), the steady-state
        Kalman filter (causal), or the RTS smoother (zero lag).
    causal : bool
        ``paper`` only: the real-time observers instead of the zero-phase variant.
    ext_mass : int or None
        Kalman/smoother: the mass carrying the external torque, 1..n, or 0 for the motor
        (None: the last; the motor for a plant without a chain, a rigid axis).
    torque_model : TorqueSpec or None
        Kalman/smoother: the external torque's model (``TorqueSpec.parse("harmonic:2")``
        for the text forms of ``--torque-model``). None: the best
        generic model of each mode (measured, README): the integrated random walk for the
        smoother, the double-integrated one for the causal filter, whose lag it halves at
        4–5 rad/s.
    torque_intensity : float or None
        Intensity of the torque model's noise (None: the per-kind default).
    bandwidth : float or None
        Differentiation bandwidth [rad/s] (None: the plant's ``g_ref``).
    current_timing : {"held", "sampled"} or None
        The timing of the log's current; None (default): the log's own. A sampled current
        is aligned to the central differences (zero-phase paper chain) or turned into the
        held input of the observers and the Kalman filter (mean of samples k and k+1).
    encoder_resolution : float
        Kalman/smoother: the encoder's quantum [rad, or m for a linear axis]; the
        measurement noise is its uniform-quantization variance q²/12.
    current_noise : float
        Kalman/smoother: the current sensor's noise σ [A] (0: none).
    """

    method: str = "paper"
    causal: bool = False
    ext_mass: int | None = None
    torque_model: TorqueSpec | None = None
    torque_intensity: float | None = None
    bandwidth: float | None = None
    current_timing: CurrentTiming | None = None
    encoder_resolution: float = DEFAULT_ENCODER_RESOLUTION
    current_noise: float = DEFAULT_CURRENT_NOISE

    def __post_init__(self) -> None:
        _check_choice("method", self.method, ("paper", "kalman", "smoother"))
        check_positive("estimate", "encoder_resolution", self.encoder_resolution)
        check_nonnegative("estimate", "current_noise", self.current_noise)
        if self.current_timing is not None:
            _check_choice("current_timing", self.current_timing, CURRENT_TIMINGS)
        _check_optional_positive("estimate", "bandwidth", self.bandwidth)
        _check_optional_positive("estimate", "torque_intensity", self.torque_intensity)
        if self.torque_model is not None and not isinstance(self.torque_model, TorqueSpec):
            raise ConfigError(f"torque_model: expected a TorqueSpec, found {self.torque_model!r}")
        if self.causal and self.method != "paper":
            raise ConfigError(f"causal: applies to method 'paper' (kalman is causal, smoother "
                              f"is zero lag), found method {self.method!r}")
        if self.ext_mass is not None and (isinstance(self.ext_mass, bool)
                                          or not isinstance(self.ext_mass, int)
                                          or self.ext_mass < 0):
            raise ConfigError(f"ext_mass: expected a mass number >= 0 (0: the motor), found "
                              f"{self.ext_mass!r}")

    def to_dict(self) -> dict[str, object]:
        """The options as plain data, the torque model in its text form (batch results and
        their input hash).

        Returns
        -------
        dict
        """
        doc: dict[str, object] = {f.name: getattr(self, f.name) for f in fields(self)}
        doc["torque_model"] = None if self.torque_model is None else str(self.torque_model)
        return doc


@dataclass(frozen=True)
class Estimate(Record):
    """What :func:`estimate_log` found.

    Attributes
    ----------
    columns : mapping of str to ndarray, each shape (N,)
        ``time``, ``tau_ref``, ``theta_1..n``, ``tau_ext`` (the paper's method adds
        ``disturbance``; kalman/smoother add the ±2σ band ``tau_ext_lo``, ``tau_ext_hi``).
    summary : mapping
        JSON-ready: method, variant, n_samples, fs, bandwidth, and — when the log has
        ``true_tau_ext_*`` columns — NRMSE and RMS error against them.
    truth : ndarray, shape (N,) or None
        The log's total true external torque, when present (for plots).
    """

    columns: Mapping[str, np.ndarray]
    summary: Mapping[str, Any]
    truth: np.ndarray | None = field(default=None, repr=False)


def identify_log(plant: Plant, log: Log, options: IdentifyOptions, *, second: Log | None = None,
                 added_inertia: float = 0.0,
                 progress: Callable[[int, float], None] | None = None,
                 plant_name: str = "plant") -> IdentificationResult:
    """Identify the actuator or the chain from ``log`` (``second``: a run with
    ``added_inertia`` added to the motor, actuator only, to identify k_t too;
    ``progress``: per-iteration callback of the ``model`` fit, see
    :func:`flexsense.ident.identify_chain_model`; ``plant_name``: the plant's file or
    preset, for messages).

    Parameters
    ----------
    plant : Plant
        The plant as known so far (nominal actuator; chain inertias for the chain).
    log : Log
    options : IdentifyOptions
    second : Log, optional
        A second run with ``added_inertia`` on the motor (actuator only).
    added_inertia : float, optional
        [kg·m²].
    progress : callable, optional
        Per-iteration callback of the ``model`` fit.
    plant_name : str, optional
        The plant's file or preset, for messages.

    Returns
    -------
    IdentificationResult

    Raises
    ------
    ConfigError
        A second run for the chain, or a chain step on a plant without a chain.
    IdentificationError
        From the identification itself.
    """
    timing = options.current_timing
    run = log if timing is None else replace(log, current_timing=timing)
    if options.kind == "actuator":
        run2 = None if second is None else replace(
            second, added_inertia=added_inertia,
            current_timing=second.current_timing if timing is None else timing)
        return identify_actuator(plant, run, second=run2, coulomb=options.coulomb,
                                 offset=options.offset, bandwidth=options.bandwidth)
    if second is not None:
        raise ConfigError("a second run with added inertia applies to the actuator only")
    require_chain(plant, "chain identification", name=plant_name)
    if options.method == "model":
        return identify_chain_model(plant, run, per_spring=options.per_spring,
                                    bandwidth=options.bandwidth, progress=progress)
    return identify_chain(plant, run, method=options.method, bandwidth=options.bandwidth)


def check_truth_matches(log: Log, plant: Plant) -> None:
    """A log's ``true_*_i`` columns must belong to a chain of the plant's length.

    Parameters
    ----------
    log : Log
    plant : Plant

    Raises
    ------
    DataError
        When they do not.
    """
    n = plant.n_masses
    masses = {int(m.group(2)) for c in log.columns if (m := _TRUE_INDEXED.match(c))}
    thetas = {int(m.group(2)) for c in log.columns
              if (m := _TRUE_INDEXED.match(c)) and m.group(1) == "theta"}
    if (masses and max(masses) > n) or (thetas and thetas != set(range(1, n + 1))):
        found = max(masses | thetas)
        raise DataError(
            f"{log.source}: the log's true_* columns describe a chain of {found} mass(es), "
            f"the plant has {n}; use the plant the log was made with"
        )


def estimate_log(plant: Plant, log: Log, options: EstimateOptions, *,
                 plant_name: str = "plant") -> Estimate:
    """Estimate the reflected torque, the chain's motion and the external torque.

    The estimators read ``time``, ``current`` and ``position`` only (``velocity`` too
    for the causal paper chain when logged); ``true_*`` columns are used for the
    summary's errors alone. ``plant_name`` (the plant's file or preset) is for messages.

    Parameters
    ----------
    plant : Plant
        The identified plant.
    log : Log
    options : EstimateOptions
    plant_name : str, optional
        The plant's file or preset, for messages.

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
    if options.method == "paper":
        require_chain(plant, "the paper's method (for a rigid axis use method kalman or "
                      "smoother)", name=plant_name)
    check_truth_matches(log, plant)
    if options.ext_mass is not None and options.ext_mass > plant.n_masses:
        raise ConfigError(f"ext_mass: expected a mass 0..{plant.n_masses} (0: the motor), found "
                          f"{options.ext_mass}")
    dt = log.dt
    bw = plant.observer.g_ref if options.bandwidth is None else options.bandwidth
    timing = log.current_timing if options.current_timing is None else options.current_timing
    # the observers and the Kalman filter take the current held over each interval
    held = log.current if timing == "held" else held_from_sampled(log.current)
    cols: dict[str, np.ndarray] = {"time": log.time}
    if options.method == "paper":
        if options.causal:
            est = PaperEstimator(plant, dt, chain_bandwidth=bw).run(held, log.position,
                                                                     log.velocity)
        else:
            est = paper_offline(plant, log.current, log.position, dt, bandwidth=bw,
                                current_timing=timing)
        cols["disturbance"] = est.disturbance
        tau_ref, tau_ext = est.tau_ref, est.tau_ext
        theta = est.theta
        band = None
        variant = "causal" if options.causal else "zero-phase"
    else:
        causal = options.method == "kalman"
        spec = options.torque_model or DEFAULT_TORQUE_MODEL[options.method]
        masses = () if options.ext_mass is None else (options.ext_mass,)
        design = kalman_design(plant, dt, model=TorqueModel(masses=masses, kind=spec.kind, frequency=spec.frequency,
                                                      intensity=options.torque_intensity),
                               current_noise=options.current_noise,
                               encoder_resolution=options.encoder_resolution)
        # friction sign from the encoder: causal for the filter, zero phase for the smoother
        sign = friction_sign(log.position, dt, bw, causal=causal)
        if causal:
            kest = SteadyStateKalman(plant, design).run(held, log.position, sign)
        else:
            kest = rts_smoother(plant, design, held, log.position, sign)
        tau_ref = kest.states[:, : 2 * plant.n_dof] @ output_matrix(plant)[2]
        tau_ext, theta = kest.tau_ext[:, 0], kest.theta
        band = 2.0 * kest.tau_ext_std[0]
        variant = "causal" if causal else "zero-lag"
    cols["tau_ref"] = tau_ref
    for i in range(theta.shape[1]):
        cols[f"theta_{i + 1}"] = theta[:, i]
    cols["tau_ext"] = tau_ext
    if band is not None:
        cols["tau_ext_lo"] = tau_ext - band
        cols["tau_ext_hi"] = tau_ext + band
    summary: dict[str, object] = {"method": options.method, "variant": variant,
                                  "n_samples": log.n_samples, "fs": log.fs, "bandwidth": bw,
                                  "current_timing": timing}
    if log.preparation:  # what --join / --resample did to the files
        summary["input"] = dict(log.preparation)
    ext_truth = [v for k, v in sorted(log.truth.items()) if k.startswith("true_tau_ext_")]
    truth = None
    if ext_truth:
        truth = np.sum(ext_truth, axis=0)
        win = comparison_window(log.n_samples, dt, bw)
        e_ext = estimate_errors(tau_ext[win], truth[win])
        nrmse, rms = {"tau_ext": e_ext["nrmse"]}, {"tau_ext": e_ext["rms_error"]}
        if "true_tau_ref" in log.truth:
            e_ref = estimate_errors(tau_ref[win], log.truth["true_tau_ref"][win])
            nrmse["tau_ref"], rms["tau_ref"] = e_ref["nrmse"], e_ref["rms_error"]
        summary.update(nrmse=nrmse, rms_error=rms,
                       nrmse_window_s=[float(log.time[win.start]), float(log.time[win.stop - 1])])
    return Estimate(cols, summary, truth)
