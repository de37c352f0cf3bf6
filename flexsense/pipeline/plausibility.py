"""Can the result be stood behind? The checks that the inputs fit together, beside each
method's own (:mod:`flexsense.ident.diagnostics`): an identified inertia or stiffness
far from the plant file's, a sampling rate that looks like a unit mistake, a plant whose
frequency response the log does not show, an estimate that diverged.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import replace

import numpy as np
import scipy.signal

from ..dsp import RowStore, chunk_ranges
from ..errors import NumericalError
from ..ident import IdentificationResult
from ..ident.agreement import ResponseLog, known_loads, response_agreement
from ..ident.diagnostics import FRF_WARNING, SKIPPED_FRF, Check
from ..ident.frf import EXCITED_FRACTION
from ..ident.regressors import QUANTUM_ROWS
from ..io import LogSource
from ..plant import Plant
from ..records import Finding
from .sensor_faults import sensor_checks, with_likelihood
from .sign_likelihood import SignEvidence

__all__ = ["plausibility", "estimate_checks", "check_finite", "current_coherence",
           "torque_scale",
           "record_current_coherence", "tuning_warnings", "SKIPPED_LOOP",
           "MIN_INNOVATION_CORRELATION", "MAX_INNOVATION_CORRELATION", "rate_problem",
           "NOMINAL_RATIO", "PLAUSIBLE_RATES"]


def rate_problem(fs: float) -> str:
    """What is odd about a sampling rate outside :data:`PLAUSIBLE_RATES` ("" otherwise).

    Parameters
    ----------
    fs : float
        [Hz].

    Returns
    -------
    str
    """
    low, high = PLAUSIBLE_RATES
    if low <= fs <= high:
        return ""
    return (f"the log is sampled at {fs:.4g} Hz, outside {low:g} Hz to {high:g} Hz: is its "
            f"time in seconds?")


#: An identified inertia or stiffness this many times from the plant file's (either way)
#: is a ``nominal_distance`` warning; a sampling rate outside these bounds [Hz] a
#: ``sampling_rate`` one.
NOMINAL_RATIO = 10.0
PLAUSIBLE_RATES = (50.0, 1e6)


def plausibility(result: IdentificationResult, plant: Plant, logs: Sequence[LogSource]
                 ) -> IdentificationResult:
    """The result with the ``nominal_distance`` and ``sampling_rate`` checks: values 10×
    or more from the plant file's nominal ones (a position in degrees, a time in ms or a
    log of another plant gives such values, and a plant file, without a word), and
    a sampling rate that looks like a unit mistake.

    Parameters
    ----------
    result : IdentificationResult
    plant : Plant
        The plant as given (the nominal values; k_t = 1 for a torque log).
    logs : sequence of Log or SpooledLog
        The logs fitted (the first one's sampling rate; every one's sensor checks,
        :func:`flexsense.pipeline.sensor_faults.sensor_checks`).

    Returns
    -------
    IdentificationResult
    """
    fs = logs[0].fs
    nominal: dict[str, tuple[float, ...]] = {"inertia": (plant.actuator.inertia,)}
    if plant.chain is not None:
        nominal |= {"stiffness": plant.chain.stiffness, "inertias": plant.chain.inertias}
    far = []
    for name, ref in nominal.items():
        if name not in result.parameters or (name == "inertia" and result.kind != "actuator"):
            continue
        got = result.parameters[name]
        values = tuple(v for v in (got if isinstance(got, tuple) else (got,))
                       if isinstance(v, (int, float)))
        refs = ref if len(ref) == len(values) else ref[:1] * len(values)
        for i, (v, r) in enumerate(zip(values, refs)):
            ratio = float(v) / r if r > 0 else 1.0
            if not 1.0 / NOMINAL_RATIO < ratio < NOMINAL_RATIO:
                which = f"{name}[{i + 1}]" if len(values) > 1 else name
                far.append(f"{which} {float(v):.4g} is {ratio:.3g}x the plant file's {r:.4g}")
    checks = result.diagnostics.with_check(Check(
        "nominal_distance", "warning" if far else "ok", float(len(far)), NOMINAL_RATIO,
        "; ".join(far) + ": check the log's units (a position in degrees, a time in ms?) "
        "and that the plant file is this rig's" if far else ""))
    low, high = PLAUSIBLE_RATES
    odd = rate_problem(fs)
    checks = checks.with_check(Check("sampling_rate", "warning" if odd else "ok", fs,
                                     low if fs < low else high, odd))
    for log in logs:
        for check in sensor_checks(plant, log):
            where = f"{log.source}: " if len(logs) > 1 and check.message else ""
            checks = checks.with_check(replace(check, message=where + check.message))
    return replace(result, diagnostics=checks)


#: Why ``plant_agreement`` is skipped where every excited, coherent bin is a loop's answer.
SKIPPED_LOOP = ("the log's response in its {n} excited, coherent bins is a loop's answer, "
                "not a plant's (the current follows the position there, as a position loop's "
                "does while it holds an external torque): this log cannot check the plant, "
                "right or wrong; check it on a log with an excitation the loop does not hold "
                "(flexsense frf)")


def estimate_checks(plant: Plant, log: LogSource, timing: str, summary: dict[str, object], *,
                    sign: SignEvidence | None = None) -> list[Finding]:
    """Does the plant describe the log, and do its sensors? The sensor checks
    (:mod:`.sensor_faults`), and the plant's frequency response against the log's measured
    one (:func:`flexsense.ident.agreement.response_agreement`, first rows, motor encoder,
    the bins a loop answered left out: an estimate's log carries external torques by
    design) into the summary's ``plant_agreement``, a warning above the identifications'
    own limit; and a sampling rate that looks like a unit mistake.

    Parameters
    ----------
    plant : Plant
        As the estimators see it (k_t = 1 for a torque log).
    log : Log or SpooledLog
    timing : {"held", "sampled"}
    summary : dict
        Receives ``plant_agreement``, ``plant_agreement_bins`` (compared, and left out as
        a loop's), ``current_sign_likelihood`` (where ``sign`` is given) and, for the
        checks that could not be computed, ``skipped_checks`` (name: why).
    sign : SignEvidence, optional
        The likelihood's test of the current's sign (:mod:`.sign_likelihood`), joined with
        the rigid-body one (:func:`.sensor_faults.with_likelihood`).

    Returns
    -------
    list of Finding
        The ``warning:`` lines.
    """
    out = [Finding("sampling_rate", rate_problem(log.fs))] if rate_problem(log.fs) else []
    part = log[0:min(log.n_samples, QUANTUM_ROWS)]  # the head, read once for both checks
    sensors = tuple(with_likelihood(c, sign) if c.name == "current_sign" else c
                    for c in sensor_checks(plant, part))
    if sign is not None:
        summary["current_sign_likelihood"] = sign.to_dict()
    out += [Finding(c.name, c.message) for c in sensors if c.status == "warning"]
    skipped = {c.name: c.message for c in sensors if c.status == "skipped"}
    error = None
    if log.has_motor_encoder:
        found = response_agreement(plant, ResponseLog(
            part.current, part.motor_position("the plant's check"), log.dt, timing == "held",
            loads=known_loads(part, plant)), leave_out_loop=True)
        error = found.error
        summary["plant_agreement_bins"] = {"compared": found.bins, "loop": found.loop_bins}
        if error is None:
            skipped["plant_agreement"] = (SKIPPED_LOOP.format(n=found.loop_bins)
                                          if found.loop_bins else SKIPPED_FRF)
    else:
        skipped["plant_agreement"] = "the log has no motor encoder"
    summary["plant_agreement"] = error
    if skipped:
        _skip(summary, skipped)
    if error is not None and error > FRF_WARNING:
        out.append(Finding("plant_agreement",
                           f"the plant's frequency response is {100 * error:.0f} % off the "
                           f"log's (median over the excited, coherent bins): the estimate "
                           f"assumes a plant this log does not show; identify it again or "
                           f"check the log's units (flexsense frf)"))
    return out


def current_coherence(log: LogSource, tau: np.ndarray) -> tuple[float | None, str]:
    """The median coherence between the log's current and ``tau`` (the estimated external
    torque, its first rows) over the current's excited bins, and why it could not be
    computed ("" when it was).

    In open loop an external torque is not in step with the current, and an estimate whose
    "external torque" is holds the plant's error or a current of the wrong sign or scale;
    in a position loop the current follows the external torque it holds (see
    :func:`record_current_coherence`).

    Parameters
    ----------
    log : Log or SpooledLog
    tau : ndarray, shape (M,)
        The estimate of the log's first M rows.

    Returns
    -------
    (float or None, str)
    """
    m = tau.shape[0]
    segment = min(1 << 15, 1 << int(math.floor(math.log2(max(m / 3, 1)))))
    if segment < 256:
        return None, f"the log has {m} rows, fewer than 768 to compare the estimate with"
    current = np.asarray(log[0:m].current, dtype=float)
    _, coh = scipy.signal.coherence(current, tau, nperseg=segment)
    _, power = scipy.signal.welch(current, nperseg=segment)
    excited = power >= EXCITED_FRACTION * power[1:].max()
    excited[0] = False
    if excited.sum() < 3 or not np.all(np.isfinite(coh[excited])):
        return None, "the current excites fewer than 3 bins of the comparison"
    return float(np.median(coh[excited])), ""


def record_current_coherence(log: LogSource, names: list[str], store: RowStore,
                             summary: dict[str, object]) -> float | None:
    """The summary's ``current_coherence`` (:func:`current_coherence` of the estimate's
    first rows), or why not into its ``skipped_checks``. A figure, not a warning: on an
    open-loop log a wrong plant or a reversed current puts the estimate in step with the
    current, but so does a position loop that holds an external torque, and the log cannot
    tell the two apart.

    Parameters
    ----------
    log : Log or SpooledLog
    names : list of str
        The store's columns (``tau_ext`` among them).
    store : RowStore
        The estimate.
    summary : dict

    Returns
    -------
    float or None
        The coherence recorded.
    """
    m = min(log.n_samples, QUANTUM_ROWS)
    value, why = current_coherence(log, store.read(0, m)[:, names.index("tau_ext")])
    summary["current_coherence"] = value
    if value is None:
        _skip(summary, {"current_coherence": why})
    return value


def _skip(summary: dict[str, object], why: dict[str, str]) -> None:
    """Add ``why`` (check: reason) to the summary's ``skipped_checks``, keeping what is
    there."""
    skipped = summary.setdefault("skipped_checks", {})
    if isinstance(skipped, dict):
        skipped.update(why)


#: How many times the motor's torque (its RMS, reflected to the external torque's mass)
#: the estimated external torque's RMS may be before it is a warning: a chain the motor
#: drives and holds does not carry, over a whole log, loads many times what the motor
#: could balance; an estimate that does has run away with the encoder's noise.
TORQUE_SCALE_LIMIT = 10.0


def torque_scale(plant: Plant, log: LogSource, names: list[str], store: RowStore,
                 ext_mass: int | None, chunk: int, summary: dict[str, object]) -> list[Finding]:
    """The summary's ``torque_scale`` (the RMS of the estimated external torque over that
    of the motor's torque reflected to its mass through the gears) and a warning above
    :data:`TORQUE_SCALE_LIMIT`.

    Parameters
    ----------
    plant : Plant
        As the estimators see it (k_t = 1 for a torque log).
    log : Log or SpooledLog
    names : list of str
        The store's columns (``tau_ext`` among them).
    store : RowStore
        The estimate.
    ext_mass : int or None
        The mass the external torque acts on (None: the last).
    chunk : int
        Rows per read.
    summary : dict
        Receives ``torque_scale``.

    Returns
    -------
    list of Finding
        The ``warning:`` line, if any.
    """
    gears = plant.gear_product(ext_mass)
    col = names.index("tau_ext")
    est = drive = 0.0
    for a, b in chunk_ranges(log.n_samples, chunk):
        est += float(np.sum(store.read(a, b)[:, col] ** 2))
        drive += float(np.sum((plant.actuator.torque_constant * gears * log[a:b].current) ** 2))
    ratio = math.sqrt(est / drive) if drive > 0 else None
    summary["torque_scale"] = ratio
    if ratio is None or ratio <= TORQUE_SCALE_LIMIT:
        return []
    return [Finding("torque_scale",
                    f"the estimated external torque's RMS is {ratio:.3g}x the motor's torque's "
                    f"at its mass (above {TORQUE_SCALE_LIMIT:g}x): the estimate follows noise, "
                    f"not a load; give a lower --torque-intensity, or the encoder's quantum "
                    f"(--encoder-resolution)")]


#: Outside these bounds of the lag-1 autocorrelation of the tuned filter's innovations, a
#: warning: above, the model misses something slow; below, the innovations alternate in sign
#: (the filter follows the encoder's noise). A quantised encoder alone pulls it negative,
#: so the lower bound lies further out than the upper.
MIN_INNOVATION_CORRELATION, MAX_INNOVATION_CORRELATION = -0.8, 0.5


def tuning_warnings(tuning: Mapping[str, object]) -> list[Finding]:
    """The ``tuning:`` warnings of a searched intensity: innovations that are not white at
    the intensity used (slow, either at the likelihood's optimum or at the kind's default
    it did not gain enough over: a default that does not fit is not kept silently;
    alternating in sign, at the optimum: the intensity the likelihood chose follows the
    encoder's noise), a search where fewer than half the intensities gave a design, a
    likelihood largest at the edge of its search, and one largest at the rig's ceiling
    (the model misses what the encoders show: the default was kept).

    Parameters
    ----------
    tuning : mapping
        The summary's ``tuning`` (``source``, ``innovation_whiteness`` at the intensity
        used, ``likelihood_optimum``, ``unit``, ``at_search_edge``, ``designs``); for the
        causal filter tuned to the smoother (``source`` ``hindsight``), the smoother's own
        under ``reference``.

    Returns
    -------
    list of Finding
    """
    source = str(tuning.get("source", ""))
    if source == "hindsight":  # the causal filter follows the smoother's estimate: its tuning
        reference = tuning["reference"]
        out = [Finding(w.code, f"the smoother the causal filter is tuned to: {w.message}")
               for w in tuning_warnings(reference)] if isinstance(reference, Mapping) else []
        if tuning.get("at_search_edge"):
            out.append(Finding("tuning", "the causal filter's intensity nearest the smoother's "
                               "estimate lies at the edge of its search; give "
                               "--torque-intensity"))
        return out
    if source != "likelihood" and not source.startswith("default ("):
        return []
    if tuning.get("at_ceiling"):
        return [Finding("tuning", f"the innovations' likelihood is largest at the rig's "
                        f"ceiling for the intensity ({float(tuning['ceiling']):.3g} "  # type: ignore[arg-type]
                        f"{tuning.get('unit', '')}: the torque moving by the rig's largest "
                        f"within one sample), where the estimate would follow the encoders, "
                        f"not a load; the kind's default (or the range's centre) is used. The "
                        f"model misses what the encoders show: check the plant (`flexsense "
                        f"validate`, `identify chain`) and each encoder's quantum "
                        f"(--encoder-resolution), or give --torque-intensity")]
    out = []
    rho = float(tuning["innovation_whiteness"])  # type: ignore[arg-type]
    if source == "likelihood":
        used = "the chosen intensity"
        fix = "give a lower --torque-intensity or the encoder's quantum (--encoder-resolution)"
    else:
        optimum = float(tuning["likelihood_optimum"])  # type: ignore[arg-type]
        used = (f"the kind's default intensity (kept: the likelihood's optimum, "
                f"{optimum:.3g} {tuning.get('unit', '')}, gains too little over it)")
        fix = (f"give --torque-intensity {optimum:.3g}, or another kind "
               f"(--torque-model auto)")
    if rho > MAX_INNOVATION_CORRELATION:
        out.append(Finding("tuning", f"the filter's innovations are not white (lag-1 "
                           f"autocorrelation {rho:.2f}) at {used}: the model or its noise "
                           f"levels miss something the log shows (friction, a delay, the "
                           f"current's noise), and the intensity carries it"
                           + ("" if source == "likelihood" else f"; {fix}")))
    elif rho < MIN_INNOVATION_CORRELATION and source == "likelihood":
        # at a kept default the intensity is not what makes them alternate (no other one
        # is more likely): an estimate that follows the encoder's noise is torque_scale's
        out.append(Finding("tuning", f"the filter's innovations alternate in sign (lag-1 "
                           f"autocorrelation {rho:.2f}) at {used}: the filter follows the "
                           f"encoder's noise; {fix}"))
    designs = tuning.get("designs")
    designed, searched = designs if isinstance(designs, (list, tuple)) else (0, 0)
    if 2 * designed < searched:
        out.append(Finding("tuning", f"only {designed} of the search's {searched} "
                           f"intensities gave a Kalman design, so the likelihood chose among "
                           f"too few; the plant is likely too stiff for the log's rate (lump "
                           f"it: `flexsense lump`) or its noise levels are wrong; give "
                           f"--torque-intensity to choose by hand"))
    if source == "likelihood" and tuning.get("at_search_edge"):
        out.append(Finding("tuning", "the torque intensity's likelihood is largest at the "
                           "edge of its search: the log does not bound it; give "
                           "--torque-intensity"))
    return out


def check_finite(log: LogSource, names: list[str], store: RowStore, chunk: int) -> None:
    """Refuse an estimate that diverged (nothing is written): its first non-finite value.

    Parameters
    ----------
    log : Log or SpooledLog
    names : list of str
        The store's columns.
    store : RowStore
    chunk : int
        Rows read at a time.

    Raises
    ------
    NumericalError
        Naming the column, the row and the time.
    """
    for a, b in chunk_ranges(log.n_samples, chunk):
        bad = np.argwhere(~np.isfinite(store.read(a, b)))
        if bad.size:
            row, col = int(bad[0, 0]) + a, int(bad[0, 1])
            first = min(row, log.n_samples - 2)  # a log's slice holds two rows at least
            when = float(log[first:first + 2].time[row - first])
            raise NumericalError(
                f"{log.source}: the estimate diverged: {names[col]} is not finite from row "
                f"{row + 2} (t = {when:.6g} s) on; check the plant against the log (its "
                f"units, its inertias and stiffnesses)")
