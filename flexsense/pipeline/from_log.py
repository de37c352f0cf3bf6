"""What the Kalman filter and the smoother read off the log before they run:
the encoder's quantum, the input's delay, the torque model's kind and intensity and the
current noise, each reported with where it came from.

The quantum is the option's, else the log's own (:mod:`flexsense.dsp.quantum`), else its
top octave's noise floor, else 2π/16384 rad (the last two with a warning). The delay
(``--delay auto``), the kind (``--torque-model auto``), the intensity (``--torque-intensity
auto``, the default) and the current noise (``--current-noise auto``) maximise the
innovations' likelihood of the steady-state filter (:mod:`flexsense.observers.tuning`) on
the log's first rows, in that order: the delay with the design as given, then each kind
at its intensity with the delay undone, then the noise at the kind chosen (and the
intensity again at an adopted noise). An intensity or a noise is adopted only where it is
:data:`flexsense.observers.tuning.MIN_GAIN` per sample more likely than its default. A log
too short to tune on keeps the defaults, with a warning.

The intensity's search has a ceiling set by the rig (:meth:`TuningContext.ceiling`): the
intensity at which the modelled torque moves by the rig's largest torque within one
sample (:func:`flexsense.observers.torque_model.intensity_for_step`). The rig's largest
torque is the motor's (k_t times the :data:`RIG_QUANTILE` quantile of the current's
magnitude, through the gears to the torque's mass) or, where the log barely drives the
rig, the torque that moves its whole inertia by one encoder quantum within one sample.
Above it a sampled log cannot tell a torque from the encoder's noise, so an optimum at the
ceiling is the model missing what the encoders show, not a load: it is not adopted, and
the current's sign is not judged by that likelihood.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from ..dsp.quantum import MIN_ROWS, noise_floor, position_spectrum, read_quantum
from ..errors import DataError, ObserverDesignError
from ..ident.regressors import QUANTUM_ROWS
from ..io import LogSource
from ..io.delay import DelayTuning, tune_delay
from ..observers import TorqueModel, TorqueSpec
from ..observers.hindsight import HindsightTuning, hindsight_cost, tune_to_reference
from ..observers.kalman import KalmanDesign
from ..observers.smoother import rts_smoother
from ..observers.start import start_state
from ..observers.torque_model import INTENSITY_UNITS, intensity_for_step
from ..observers.tuning import (
    MIN_GAIN,
    SKIP_SECONDS,
    TUNE_ROWS,
    SearchRange,
    SearchRows,
    Tuning,
    innovations_cost,
    tune_scalar,
)
from ..plant import DEFAULT_ENCODER_RESOLUTION, Plant
from ..records import Finding, Record, plain
from .options import EstimateOptions
from .sign_likelihood import SIGN_ROWS, SignEvidence, reversed_gain, sign_evidence

__all__ = ["encoder_quantum_of", "tuned", "tuned_to_hindsight", "TuningContext",
           "TuningRequest", "Tuned", "ShiftedRows", "DesignFor"]

#: The quantile of the tuning rows' absolute current taken as the rig's largest drive (an
#: isolated glitch does not set it).
RIG_QUANTILE = 0.999
#: How many times nearer the smoother's estimate than the likelihood's design the causal
#: filter tuned to it must come to be adopted: the smoother is the conditional mean only
#: where its model holds, and a small gain is within what a model that misses something
#: (the current's noise, friction, the log's start) moves it by.
MIN_HINDSIGHT_RATIO = 1.5


def encoder_quantum_of(log: LogSource, options: EstimateOptions, column: str
                       ) -> dict[str, Any]:
    """The encoder quantum the design uses, from where, and a warning when it is a guess.

    Parameters
    ----------
    log : Log or SpooledLog
    options : EstimateOptions
    column : str
        ``position`` (the motor's encoder) or the first chain encoder's column.

    Returns
    -------
    dict
        ``value`` [rad or m], ``source`` (how it was read, or why none was),
        ``rounding`` (the median unit the log's values were written to, 0 for full
        precision; where the quantum was read from the log), and ``warning`` where the
        log shows no quantum.
    """
    if options.encoder_resolution is not None:
        return {"value": options.encoder_resolution, "source": "option"}
    part = log[0:min(log.n_samples, QUANTUM_ROWS)]
    values = part.motor_position("the encoder's quantum") if column == "position" \
        else part.sensors[column]
    spectrum = position_spectrum(values, log.dt) if values.size >= MIN_ROWS else None
    reading = read_quantum(values, log.dt, spectrum=spectrum)
    if reading.value > 0:
        return {"value": reading.value, "source": f"the log ({column}: {reading.why})",
                "rounding": reading.rounding}
    floor = noise_floor(values, log.dt, spectrum=spectrum)
    if floor > 1e-12 * float(np.abs(values).max()):  # not an exact position's rounding:
        # the white noise of its top octave, as a quantum of the same variance
        return {"value": floor * math.sqrt(12.0),
                "source": f"the log ({column} shows no quantum: {reading.why}; its top "
                          f"octave's noise floor {floor:.3g})",
                "rounding": reading.rounding,
                "warning": Finding("encoder", f"{column} shows no quantum ({reading.why}); the "
                                   f"measurement noise is its top octave's floor, sigma "
                                   f"{floor:.3g}: give --encoder-resolution if you know the "
                                   f"quantum")}
    return {"value": DEFAULT_ENCODER_RESOLUTION, "source": "default",
            "warning": Finding("encoder", f"{column} shows no quantum and no noise floor (an "
                               f"exact position); the measurement noise assumes 2 pi/16384 "
                               f"rad: give --encoder-resolution")}


DesignFor = Callable[[TorqueSpec, float | None, float | None], KalmanDesign]


class ShiftedRows(Protocol):
    """The rows of a log as the estimators take them, their input read ``shift`` samples
    later (:func:`flexsense.io.delay.shifted_rows`): the input's delay undone. Called with
    rows ``(a, b)``, they give current, position, friction sign (and known loads).

    Raises
    ------
    TypeError
        Instantiated: a protocol types the rows, it builds none.
    """

    def __call__(self, a: int, b: int) -> tuple[np.ndarray, ...]: ...

    def current(self, a: int, b: int) -> np.ndarray:
        """The current of rows [a, b) alone.

        Parameters
        ----------
        a, b : int

        Returns
        -------
        ndarray, shape (b - a,)
        """

    def shifted(self, samples: float) -> ShiftedRows:
        """The same rows with the input read ``samples`` later.

        Parameters
        ----------
        samples : float

        Returns
        -------
        ShiftedRows
        """


@dataclass(frozen=True)
class TuningContext:
    """What the tuning searches over: the plant, its designs and the log's rows.

    Attributes
    ----------
    plant : Plant
    design_for : callable
        ``design_for(spec, intensity, current_noise)``, every other choice fixed (None:
        the kind's default intensity, the options' current noise).
    rows : ShiftedRows
    n : int
        The log's rows.
    dt : float
    first_rows : ndarray
        The measurements of the first rows (the start state).
    loads : bool
        ``rows`` gives known loads too.
    quantum : float
        The encoder's quantum the designs use [rad].
    """

    plant: Plant
    design_for: DesignFor
    rows: ShiftedRows
    n: int
    dt: float
    first_rows: np.ndarray
    loads: bool
    quantum: float

    def x0(self, design: KalmanDesign) -> np.ndarray:
        """The start state of ``design`` from the first rows.

        Parameters
        ----------
        design : KalmanDesign

        Returns
        -------
        ndarray
        """
        return start_state(self.plant, design, self.first_rows, self.dt)

    def ceiling(self, spec: TorqueSpec, design: KalmanDesign, current: np.ndarray) -> float:
        """The largest intensity of ``spec`` searched: the one at which its torque moves by
        the rig's largest torque within one sample (module notes).

        Parameters
        ----------
        spec : TorqueSpec
        design : KalmanDesign
            A design of the kind (its external torque's masses).
        current : ndarray
            The tuning rows' current (or torque input).

        Returns
        -------
        float
        """
        plant = self.plant
        gear = max(plant.gear_product(m) for m in design.masses)
        drive = plant.actuator.torque_constant * gear * float(
            np.quantile(np.abs(current), RIG_QUANTILE))
        torque = max(drive, plant.total_inertia * self.quantum / self.dt ** 2)
        return intensity_for_step(spec.kind, torque, self.dt) if torque > 0 else math.inf


@dataclass(frozen=True)
class TuningRequest:
    """What the options ask the tuning to find.

    Attributes
    ----------
    specs : tuple of TorqueSpec
        The torque model's kind, or the kinds to choose from by likelihood (the first one
        the delay's search designs with).
    fixed : float or None
        The intensity given (None: each kind's default), unless ``intensity``.
    delay : float, "auto" or None
    intensity : bool
        Find the intensity.
    noise_start : float or None
        Find the current noise too, from this default [A] (after the kind and its
        intensity, which are then found again at the noise chosen).
    span : (float, float) or None
        The intensity's search range (None: around the kind's default).
    """

    specs: tuple[TorqueSpec, ...]
    fixed: float | None
    delay: float | str | None
    intensity: bool
    noise_start: float | None
    span: tuple[float, float] | None = None


@dataclass(frozen=True)
class Tuned(Record):
    """The tuning's outcome.

    Attributes
    ----------
    design : KalmanDesign
        The design to run.
    found : dict
        ``delay``, ``tuning``, ``torque_model`` and ``current_noise`` as the summary
        reports them, ``warnings``, and with the intensity tuned ``current_sign`` (a
        :class:`.sign_likelihood.SignEvidence`, or None where it could not be computed).
    rows : ShiftedRows
        The log's rows with the delay found undone.
    """

    design: KalmanDesign
    found: dict[str, Any]
    rows: ShiftedRows

    def to_dict(self) -> dict[str, Any]:
        """The design and the record (the rows are the log's, not data of their own).

        Returns
        -------
        dict
        """
        return {"design": plain(self.design), "found": plain(self.found)}


def tuned(context: TuningContext, request: TuningRequest) -> Tuned:
    """The delay, the torque model's kind and its intensity the options ask to find, and
    the design to run (module notes).

    Parameters
    ----------
    context : TuningContext
    request : TuningRequest

    Returns
    -------
    Tuned
    """
    found: dict[str, Any] = {"warnings": []}
    m = min(context.n, TUNE_ROWS)
    design = context.design_for(request.specs[0], request.fixed, None)
    rows = context.rows
    if request.delay == "auto":  # the input's delay by the innovations' likelihood
        delayed = _delay(context, design, m)
        rows = rows.shifted(delayed.delay / context.dt)
        found["delay"] = {"seconds": delayed.delay, "source": "likelihood",
                          "at_search_edge": delayed.at_bound,
                          "evaluations": delayed.evaluations}
    elif request.delay is not None:
        found["delay"] = {"seconds": float(request.delay), "source": "option"}
    if not request.intensity and len(request.specs) == 1 and request.noise_start is None:
        return Tuned(design, found, rows)
    search = _Search(context, SearchRows(*rows(0, m)), found["warnings"])
    options = [search.kind(spec, None, request) for spec in request.specs]
    best = max(range(len(request.specs)), key=lambda i: options[i][0])
    if len(request.specs) > 1:
        found["torque_model"] = {
            "kind": str(request.specs[best]), "source": "likelihood",
            "log_likelihood_per_sample": {str(sp): opt[0]
                                          for sp, opt in zip(request.specs, options)}}
    _, design, record = options[best]
    if request.noise_start is not None:  # the current noise, at the kind's intensity as chosen
        spec = request.specs[best]
        q = request.fixed if record is None else float(record["torque_intensity"])
        noise = search.scalar(lambda sg: context.design_for(spec, q, sg), request.noise_start,
                              "current noise")
        if noise is not None:
            found["current_noise"] = {
                "value": noise.value if _adopted(noise) else request.noise_start,
                "source": _source(noise), "likelihood_optimum": noise.value,
                "gain_over_default": noise.gain if math.isfinite(noise.gain) else None,
                "at_search_edge": noise.at_bound, "evaluations": noise.evaluations}
            if _adopted(noise):  # the intensity again, at the noise found
                _, design, record = search.kind(spec, noise.value, request)
    if record is not None:
        found["tuning"] = record
        sigma = found.get("current_noise", {}).get("value")
        # at the ceiling the model does not explain the log: its likelihood tells no sign
        found["current_sign"] = None if record["at_ceiling"] else _sign(
            context, rows, request.specs[best], sigma, record)
    return Tuned(design, found, rows)


def _sign(context: TuningContext, rows: ShiftedRows, spec: TorqueSpec, sigma: float | None,
          record: dict[str, Any]) -> SignEvidence | None:
    """The current's sign by the likelihood over the head (:mod:`.sign_likelihood`), at the
    kind and noise chosen; None where it cannot be computed."""
    m = min(context.n, SIGN_ROWS)
    skip = _skip(context, m)
    default = TorqueModel(kind=spec.kind, frequency=spec.frequency).noise_intensity
    try:
        gain = reversed_gain(context.plant, lambda q: context.design_for(spec, q, sigma),
                             SearchRows(*rows(0, m)),
                             logged=float(record["likelihood_optimum"]), start=default,
                             x0=context.x0, skip=skip)
    except ObserverDesignError:
        return None
    return sign_evidence(gain, skip)


def _delay(context: TuningContext, design: KalmanDesign, m: int) -> DelayTuning:
    """The input's delay that maximises the innovations' likelihood of ``design`` over the
    first ``m`` rows (only the current moves with it: the rest is read once)."""
    first, fixed = context.x0(design), SearchRows(*context.rows(0, m))
    skip = _skip(context, m)

    def cost(samples: float) -> float:
        moved = dataclasses.replace(fixed, current=context.rows.shifted(samples).current(0, m))
        return innovations_cost(context.plant, design, moved, x0=first, skip=skip)

    return tune_delay(cost, context.dt)


def _skip(context: TuningContext, m: int) -> int:
    """The start's rows the likelihood leaves out (:data:`.tuning.SKIP_SECONDS`)."""
    return min(m - 1, math.ceil(SKIP_SECONDS / context.dt))


class _Search:
    """A scalar's search and a kind's likelihood over the tuning rows ``data``; a search
    that cannot run keeps the default, with a warning appended to ``warnings``."""

    def __init__(self, context: TuningContext, data: SearchRows,
                 warnings: list[Finding]) -> None:
        self.context, self.data, self.warnings = context, data, warnings

    def scalar(self, design_of: Callable[[float], KalmanDesign], start: float, what: str,
               within: SearchRange = SearchRange()) -> Tuning | None:
        """:func:`.tuning.tune_scalar` of ``design_of`` from ``start`` over ``within``, or
        None."""
        c = self.context
        try:
            return tune_scalar(c.plant, design_of, c.dt, self.data, start=start, x0=c.x0,
                               within=within)
        except (DataError, ObserverDesignError) as exc:  # the stated fallback
            self.warnings.append(Finding("tuning", f"not done ({exc}); the default {what} used"))
            return None

    def kind(self, spec: TorqueSpec, sigma: float | None, request: TuningRequest
             ) -> tuple[float, KalmanDesign, dict[str, Any] | None]:
        """The kind's log-likelihood per sample, design and tuning record at noise sigma."""
        c, d = self.context, self.data
        default = TorqueModel(kind=spec.kind, frequency=spec.frequency).noise_intensity
        ceiling = c.ceiling(spec, c.design_for(spec, None, sigma), d.current)
        within = SearchRange(ceiling=ceiling)
        if request.span:  # the grid over the range given, centred on it (the default's stand-in)
            lo, hi = request.span
            if lo >= ceiling:
                raise DataError(f"intensity_range: {lo:g} to {hi:g} {INTENSITY_UNITS[spec.kind]} "
                                f"lies above the rig's ceiling, {ceiling:.3g} (the torque moving "
                                f"by the rig's largest within one sample); give a lower range")
            low, high = math.log10(lo), math.log10(hi)  # a product of the two may overflow
            within = SearchRange(0.5 * (high - low), min(ceiling, hi), lo)
            default = 10.0 ** (0.5 * (low + high))
        tuning = self.scalar(lambda q: c.design_for(spec, q, sigma), default,
                             f"{spec.kind} model's intensity", within) \
            if request.intensity else None
        if tuning is None:
            one = c.design_for(spec, request.fixed, sigma)
            return (-innovations_cost(c.plant, one, d, x0=c.x0(one),
                                      skip=_skip(c, d.current.shape[0]))
                    if len(request.specs) > 1 else 0.0, one, None)
        record = _intensity_record(tuning, spec, default, request.span)
        return (float(record["log_likelihood_per_sample"]),
                c.design_for(spec, record["torque_intensity"] if request.span or
                             _adopted(tuning) else None, sigma), record)


def tuned_to_hindsight(context: TuningContext, data: SearchRows,
                       specs: Sequence[TorqueSpec], reference: TorqueSpec,
                       found: dict[str, Any], likely: KalmanDesign) -> KalmanDesign | None:
    """The causal filter's kind and intensity whose estimate is nearest the smoother's
    (:mod:`flexsense.observers.hindsight`), recorded in ``found``; None (and ``found`` as it
    was) where the smoother's tuning or every kind's search fails.

    Parameters
    ----------
    context : TuningContext
        Its rows with the delay undone.
    data : SearchRows
        The context's rows over the search's rows.
    specs : sequence of TorqueSpec
        The kinds the causal filter may take.
    reference : TorqueSpec
        The smoother's kind (its intensity by the likelihood).
    found : dict
        :func:`tuned`'s record: its ``current_noise`` is used; ``tuning`` and
        ``torque_model`` are replaced where the hindsight's design is adopted, and
        ``tuning["hindsight"]`` says what it found where it is not.
    likely : KalmanDesign
        :func:`tuned`'s design (by the likelihood): kept unless the hindsight's comes
        :data:`MIN_HINDSIGHT_RATIO` times nearer the smoother.

    Returns
    -------
    KalmanDesign or None
        The design nearest the smoother, where adopted.
    """
    plant, dt = context.plant, context.dt
    noise = found.get("current_noise", {})
    sigma = float(noise["value"]) if "value" in noise else None

    def causal(spec: TorqueSpec) -> Callable[[float], KalmanDesign]:
        return lambda q: context.design_for(spec, q, sigma)

    try:
        smooth, record = _smoother_reference(context, causal(reference), data, reference)
    except (DataError, ObserverDesignError):
        return None
    searched: dict[TorqueSpec, HindsightTuning] = {}
    for spec in specs:
        start = TorqueModel(kind=spec.kind, frequency=spec.frequency).noise_intensity
        try:
            searched[spec] = tune_to_reference(plant, causal(spec), dt, data, smooth,
                                               start=start, x0=context.x0)
        except (DataError, ObserverDesignError):
            continue
    if not searched:
        return None
    best = min(searched, key=lambda sp: searched[sp].rms)
    chosen = searched[best]
    skip = int(math.ceil(SKIP_SECONDS / dt))
    before = math.sqrt(hindsight_cost(plant, likely, data, smooth, x0=context.x0(likely),
                                      skip=skip))
    if not before >= MIN_HINDSIGHT_RATIO * chosen.rms:  # NaN too: the likelihood's kept
        found["tuning"]["hindsight"] = {"kind": str(best), "torque_intensity": chosen.value,
                                        "rms": chosen.rms, "likelihood_rms": before,
                                        "adopted": False}
        return None
    found["tuning"] = {
        "torque_intensity": chosen.value, "source": "hindsight", "kind": str(best),
        "unit": INTENSITY_UNITS[best.kind], "hindsight_rms": chosen.rms,
        "likelihood_rms": before,
        "at_search_edge": chosen.at_bound, "evaluations": chosen.evaluations,
        "likelihood": found.get("tuning"), "reference": record}
    if len(searched) > 1:
        found["torque_model"] = {"kind": str(best), "source": "hindsight",
                                 "hindsight_rms": {str(sp): r.rms for sp, r in searched.items()}}
    return causal(best)(chosen.value)


def _smoother_reference(context: TuningContext, design_for: Callable[[float], KalmanDesign],
                        data: SearchRows, spec: TorqueSpec
                        ) -> tuple[np.ndarray, dict[str, Any]]:
    """The smoother's external torque over the tuning rows at its kind's intensity by the
    likelihood (the default where the optimum gains too little), and its tuning record
    (the keys :func:`.plausibility.tuning_warnings` reads)."""
    default = TorqueModel(kind=spec.kind, frequency=spec.frequency).noise_intensity
    likely = tune_scalar(context.plant, design_for, context.dt, data, start=default,
                         x0=context.x0, within=SearchRange(
                             ceiling=context.ceiling(spec, design_for(default), data.current)))
    record = {"kind": str(spec), **_intensity_record(likely, spec, default)}
    design = design_for(float(record["torque_intensity"]))
    smooth = rts_smoother(context.plant, design, data.current, data.position,
                          data.friction_sign, loads=data.loads,
                          x0=context.x0(design)).tau_ext[:, 0]
    return smooth, record


def _adopted(tuning: Tuning, span: tuple[float, float] | None = None) -> bool:
    """The likelihood's optimum is used: it lies below the search's ceiling and gains
    :data:`MIN_GAIN` over the default, or lies within the range ``span`` the user gave."""
    return not tuning.at_ceiling and (span is not None or tuning.gain >= MIN_GAIN)


def _source(tuning: Tuning, span: tuple[float, float] | None = None) -> str:
    """Where a searched scalar came from: the likelihood, or its default and why."""
    if tuning.at_ceiling:
        return ("default (the likelihood is largest at the rig's ceiling: the torque would "
                "move by the rig's largest within one sample)")
    return ("likelihood" if _adopted(tuning, span) else
            f"default (the likelihood's optimum gains less than {MIN_GAIN:g} per sample)")


def _intensity_record(tuning: Tuning, spec: TorqueSpec, default: float,
                      span: tuple[float, float] | None = None) -> dict[str, Any]:
    """The summary's record of a kind's intensity search (the keys
    :func:`.plausibility.tuning_warnings` reads): the intensity used (the optimum where
    :func:`_adopted`, else ``default``: the kind's, or the centre of the range ``span``
    given), where from, and the search. No
    time in it: batch files are byte-identical whatever runs them."""
    adopted = _adopted(tuning, span)
    return {"torque_intensity": tuning.value if adopted else default,
            "source": _source(tuning, span), "unit": INTENSITY_UNITS[spec.kind],
            **({} if span is None else {"range": list(span)}),
            "likelihood_optimum": tuning.value,
            "log_likelihood_per_sample": tuning.log_likelihood - (0.0 if adopted else tuning.gain),
            "gain_over_default": tuning.gain if math.isfinite(tuning.gain) else None,
            "innovation_whiteness": tuning.whiteness if adopted else tuning.start_whiteness,
            "at_search_edge": tuning.at_bound, "designs": [tuning.designed, tuning.searched],
            "ceiling": tuning.ceiling, "at_ceiling": tuning.at_ceiling,
            "evaluations": tuning.evaluations}
