"""Options of the steps on a log: frozen, validated records (the flags of ``flexsense
identify`` and ``flexsense estimate``, and the keys of a batch job).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, fields

from ..errors import ConfigError
from ..ident.choices import FRICTIONS, METHODS
from ..ident.unknowns import DEFAULT_FREE, parse_free
from ..io.log import CURRENT_TIMINGS, SENSOR_COLUMN, CurrentTiming
from ..observers import TorqueSpec
from ..plant import DEFAULT_CURRENT_NOISE, check_nonnegative, check_positive

__all__ = ["IdentifyOptions", "EstimateOptions", "ESTIMATE_METHODS", "CHAIN_METHODS",
           "ACTUATOR_METHODS", "FRICTIONS"]

#: The choices of the options, named once for the records and the command line (the
#: actuator's where :func:`flexsense.identify_actuator` checks them).
ESTIMATE_METHODS = ("paper", "kalman", "smoother")
CHAIN_METHODS = ("auto", "paper", "corrected", "model")
ACTUATOR_METHODS = METHODS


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
    method : str, optional
        Chain: ``auto`` (default: ``corrected`` on a rigid-mode log of a free, ungeared
        chain with the motor's encoder, ``model`` otherwise and whenever an option of the
        model fit alone is given; :func:`flexsense.ident.chain.chain_method`), ``paper``,
        ``corrected`` or ``model``; actuator: ``auto`` (default), ``lsq`` or ``model``
        (:func:`flexsense.identify_actuator`).
    per_spring : bool
        Chain, ``model`` method: one value per spring (or mass) of each free parameter.
    free : tuple of str
        Chain, ``model`` method: the parameters estimated (default stiffness and damping;
        also ``ground_damping``, ``inertias``, or ``name_i`` for one element), the rest taken
        from the plant.
    outputs : tuple of str or None
        Chain, ``model`` method: the log's sensor columns fitted beside the reflected
        torque (None: every ``position_i`` and ``shaft_torque_i`` it has).
    coulomb, offset : bool
        Actuator: fit Coulomb friction / a constant offset (default both).
    friction : {"symmetric", "asymmetric"}
        Actuator: one B_m and F_c, or one per direction of motion (the offset is then
        absorbed by the Coulomb terms).
    bandwidth : float or None
        Zero-phase low-pass of the regressors [rad/s] (None: fs/10).
    current_timing : {"held", "sampled"} or None
        How the log's current relates to its position samples (docs/conventions.md,
        "What the paper leaves out", 5); None
        (default): the log's own (held, or sampled for a joined or resampled current).
    delay : float, "auto" or None
        How much later [s] the input column was logged than the encoder, undone before the
        fit (:func:`flexsense.io.delay.delayed`). ``"auto"`` (actuator only): the shift that
        makes the actuator regression's residual least
        (:func:`flexsense.ident.input_delay.regression_delay`); for the chain, whose
        reflected torque the motor equation lacks, find it on the same drive's actuator log
        (or with ``estimate --delay auto``) and give the seconds.
    """

    kind: str = "actuator"
    method: str = ""
    per_spring: bool = False
    free: tuple[str, ...] = DEFAULT_FREE
    outputs: tuple[str, ...] | None = None
    coulomb: bool = True
    offset: bool = True
    friction: str = "symmetric"
    bandwidth: float | None = None
    current_timing: CurrentTiming | None = None
    delay: float | str | None = None

    def __post_init__(self) -> None:
        _check_choice("kind", self.kind, ("actuator", "chain"))
        _check_identify_delay(self.kind, self.delay)
        _check_choice("friction", self.friction, FRICTIONS)
        if not self.method:  # the kind's default
            object.__setattr__(self, "method", "auto")
        _check_choice("method", self.method,
                      CHAIN_METHODS if self.kind == "chain" else ACTUATOR_METHODS)
        if self.kind == "chain" and self.method == "auto" and (
                self.per_spring or self.free != DEFAULT_FREE or self.outputs is not None):
            object.__setattr__(self, "method", "model")  # options of the model fit alone
        if self.current_timing is not None:
            _check_choice("current_timing", self.current_timing, CURRENT_TIMINGS)
        _check_optional_positive("identify", "bandwidth", self.bandwidth)
        if self.per_spring and not (self.kind == "chain" and self.method == "model"):
            raise ConfigError("per_spring: needs kind 'chain' and method 'model'")
        object.__setattr__(self, "free", parse_free(self.free))
        if self.free != DEFAULT_FREE and not (self.kind == "chain" and self.method == "model"):
            raise ConfigError("free: needs kind 'chain' and method 'model'")
        if self.outputs is not None:
            if not (self.kind == "chain" and self.method == "model"):
                _outputs(self.outputs)  # a malformed list is said first
                raise ConfigError("outputs: needs kind 'chain' and method 'model'")
            object.__setattr__(self, "outputs", _outputs(self.outputs))

    def to_dict(self) -> dict[str, object]:
        """The options as plain data (batch results and their input hash).

        Returns
        -------
        dict
        """
        doc = {f.name: getattr(self, f.name) for f in fields(self)}
        doc["free"] = list(self.free)
        doc["outputs"] = None if self.outputs is None else list(self.outputs)
        return doc


def _refuse_kalman_only(options: EstimateOptions) -> None:
    """The paper's chain takes none of the Kalman filter's and the smoother's own options:
    one given with it is refused (it would be ignored)."""
    given = [name for name, value, default in (
        ("ext_mass", options.ext_mass, None), ("torque_model", options.torque_model, None),
        ("torque_intensity", options.torque_intensity, "auto"),
        ("intensity_range", options.intensity_range, None),
        ("encoder_resolution", options.encoder_resolution, None),
        ("current_noise", options.current_noise, DEFAULT_CURRENT_NOISE),
        ("transducer_noise", options.transducer_noise, None)) if value != default]
    if given:
        raise ConfigError(f"{given[0]}: applies to methods kalman and smoother; method 'paper' "
                          f"takes none of {', '.join(given)}")


def _check_intensity_range(options: EstimateOptions) -> None:
    """``intensity_range``: two positive numbers, lo < hi, for a searched intensity of one
    kind (normalised to a tuple of floats)."""
    span = options.intensity_range
    if span is None:
        return
    values = list(span) if isinstance(span, (list, tuple)) else []
    if len(values) != 2 or not all(isinstance(v, (int, float)) and not isinstance(v, bool)
                                   and math.isfinite(v) and v > 0 for v in values) \
            or not values[0] < values[1]:
        raise ConfigError(f"intensity_range: expected two numbers lo < hi, both > 0, found "
                          f"{span!r}")
    if options.torque_intensity != "auto" or options.torque_model == "auto":
        raise ConfigError("intensity_range: bounds the search of torque_intensity 'auto' for "
                          f"one torque model's kind, found torque_intensity "
                          f"{options.torque_intensity!r} and torque_model "
                          f"{options.torque_model!r}")
    object.__setattr__(options, "intensity_range", (float(values[0]), float(values[1])))


@dataclass(frozen=True)
class EstimateOptions:
    """How to estimate from a log (the options of ``flexsense estimate``).

    Parameters
    ----------
    method : {"paper", "kalman", "smoother"}, optional
        The paper's chain (zero phase, or causal with ``causal``), the steady-state
        Kalman filter (causal), or the RTS smoother (zero lag). Default: the smoother, the
        most accurate estimate a log allows, or with ``causal`` the Kalman filter.
    causal : bool
        ``paper``: the real-time observers instead of the zero-phase variant; with the
        default method, the causal Kalman filter (and then False, the filter being causal).
    ext_mass : int or None
        Kalman/smoother: the mass carrying the external torque, 1..n, or 0 for the motor
        (None: the last; the motor for a plant without a chain, a rigid axis).
    torque_model : TorqueSpec, "auto" or None
        Kalman/smoother: the external torque's model (``TorqueSpec.parse("harmonic:2")``
        for the text forms of ``--torque-model``). None: the best
        generic model of each mode (measured: docs/estimation.md): the integrated random walk for the
        smoother, the double-integrated one for the causal filter, whose lag it halves at
        4–5 rad/s. ``"auto"``: the generic kind (random walk, integrated,
        double-integrated) whose innovations are the most likely on the log, each at its
        tuned intensity (``torque_intensity="auto"``) or its default (None), reported in
        the summary's ``torque_model``.
    torque_intensity : float, "auto", "default" or None
        Intensity of the torque model's noise. ``"auto"`` (default; None is the same): by
        maximum likelihood of the filter's innovations on the log
        (:func:`flexsense.observers.tuning.tune_intensity`), adopted where it is at least
        :data:`flexsense.observers.tuning.MIN_GAIN` per sample more likely than the kind's
        default and the default kept otherwise, either way reported in the summary's
        ``tuning``; ``"default"``: the kind's default, untuned; a number: that.
    intensity_range : (float, float) or None
        Kalman/smoother with ``torque_intensity="auto"`` and one kind: the search's range
        (lo, hi), 0 < lo < hi, in the kind's unit (None, default: the search's own, around
        the kind's default up to the rig's ceiling). The likelihood's optimum within it is
        used, unless it lies at the rig's ceiling (which still holds): then its geometric
        centre. The causal filter is then not tuned to the smoother's hindsight.
    bandwidth : float or None
        Differentiation bandwidth [rad/s] (None: the plant's ``g_ref``).
    current_timing : {"held", "sampled"} or None
        The timing of the log's current; None (default): the log's own. A sampled current
        is aligned to the central differences (zero-phase paper chain) or turned into the
        held input of the observers and the Kalman filter (mean of samples k and k+1).
    encoder_resolution : float or None
        Kalman/smoother: the encoder's quantum [rad, or m for a linear axis]; the
        measurement noise is its uniform-quantization variance q²/12. None (default): the
        log's own (:func:`flexsense.dsp.quantum.encoder_quantum`, reported in the summary),
        or 2π/16384 rad with a warning when the log shows none.
    current_noise : float or "auto"
        Kalman/smoother: the current sensor's noise σ [A] (0: none; default 1 mA).
        ``"auto"``: by the innovations' likelihood from 1 mA, after the torque model, and
        adopted by the same rule as the intensity (the intensity and kind then found again
        at it), reported in the summary's ``current_noise``.
    delay : float, "auto" or None
        Kalman/smoother: how much later [s] the input column was logged than the encoder
        (negative: earlier); the input is shifted back by it before the estimate.
        ``"auto"``: by the innovations' likelihood within ±20 ms
        (:func:`flexsense.io.delay.tune_delay`), reported in the summary's
        ``delay``. None (default): none.
    transducer_noise : float or None
        Kalman/smoother: the noise σ [N·m] of the log's ``shaft_torque_i`` transducers;
        given, they are measurements of the filter (fused); None (default): they are only
        compared with the estimate.
    """

    method: str = ""
    causal: bool = False
    ext_mass: int | None = None
    torque_model: TorqueSpec | str | None = None
    torque_intensity: float | str | None = "auto"
    bandwidth: float | None = None
    current_timing: CurrentTiming | None = None
    encoder_resolution: float | None = None
    current_noise: float | str = DEFAULT_CURRENT_NOISE
    transducer_noise: float | None = None
    delay: float | str | None = None
    intensity_range: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        if not self.method:  # the default: the most accurate, or the causal one asked for
            object.__setattr__(self, "method", "kalman" if self.causal else "smoother")
            object.__setattr__(self, "causal", False)
        _check_choice("method", self.method, ESTIMATE_METHODS)
        _check_estimate_delay(self.delay, self.method)
        _check_optional_positive("estimate", "encoder_resolution", self.encoder_resolution)
        if self.current_noise != "auto":
            check_nonnegative("estimate", "current_noise", self.current_noise)
        if self.current_timing is not None:
            _check_choice("current_timing", self.current_timing, CURRENT_TIMINGS)
        _check_optional_positive("estimate", "bandwidth", self.bandwidth)
        if self.torque_intensity is None:
            object.__setattr__(self, "torque_intensity", "auto")
        if isinstance(self.torque_intensity, str):
            if self.torque_intensity not in ("auto", "default"):
                raise ConfigError(f"torque_intensity: expected a positive number, 'auto' or "
                                  f"'default', found {self.torque_intensity!r}")
        else:
            _check_optional_positive("estimate", "torque_intensity", self.torque_intensity)
        _check_optional_positive("estimate", "transducer_noise", self.transducer_noise)
        if self.torque_model is not None and not isinstance(self.torque_model, TorqueSpec) \
                and self.torque_model != "auto":
            raise ConfigError(f"torque_model: expected a TorqueSpec or 'auto', found "
                              f"{self.torque_model!r}")
        if self.torque_model == "auto" and not isinstance(self.torque_intensity, str):
            raise ConfigError(f"torque_intensity: {self.torque_intensity!r} has the unit of "
                              f"one torque model's kind; with torque_model 'auto' give 'auto' "
                              f"or 'default'")
        _check_intensity_range(self)
        if self.method == "paper":
            _refuse_kalman_only(self)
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


def _check_identify_delay(kind: str, delay: object) -> None:
    """An identification's delay: seconds within ±1 s, or ``auto`` (the actuator's alone:
    the motor equation finds it)."""
    if delay == "auto":
        if kind != "actuator":
            raise ConfigError("delay: 'auto' is the actuator's (the motor equation finds "
                              "it); for the chain give the seconds that identify actuator "
                              "--delay auto finds on the same drive")
    elif delay is not None and not (isinstance(delay, (int, float))
                                    and not isinstance(delay, bool)
                                    and math.isfinite(delay) and abs(delay) < 1.0):
        raise ConfigError(f"delay: expected seconds within ±1 s or 'auto', found {delay!r}")


def _outputs(outputs: str | Sequence[str]) -> tuple[str, ...]:
    """The model fit's output columns (a comma-separated text or names): position_i and
    shaft_torque_i columns only."""
    names = (tuple(s.strip() for s in outputs.split(",") if s.strip())
             if isinstance(outputs, str) else tuple(outputs))
    if not names or not all(isinstance(nm, str) and SENSOR_COLUMN.match(nm)
                            and not nm.startswith("load_torque_") for nm in names):
        raise ConfigError(f"outputs: expected position_i and shaft_torque_i columns, "
                          f"found {outputs!r}")
    return names


def _check_estimate_delay(delay: object, method: str) -> None:
    """An estimate's delay: seconds within ±1 s or ``auto``, for the Kalman filter and the
    smoother (the paper's observers take the log as it is)."""
    if isinstance(delay, str) and delay != "auto":
        raise ConfigError(f"delay: expected seconds or 'auto', found {delay!r}")
    if delay is not None and not isinstance(delay, str):
        if not (isinstance(delay, (int, float)) and math.isfinite(delay) and abs(delay) < 1.0):
            raise ConfigError(f"delay: expected seconds within ±1 s, found {delay!r}")
        if method == "paper":
            raise ConfigError("delay: applies to methods kalman and smoother")
