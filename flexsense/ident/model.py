"""Experiment 2 by output error: the chain's parameters from its simulated outputs.

The chain alone, driven by a measured motion, is simulated (:mod:`.anchored`) and its
outputs matched to the log's: the reflected torque observed from the current
(:func:`.chain.reflected_torque`), and every chain sensor the log has — the twist of an
encoder ``position_j`` against the anchor (``θ_j − θ_a/R_j``) and the torque of a
transducer ``shaft_torque_j``. The anchor is the motor's encoder; a log without one is
anchored at its first chain encoder, and the fit then covers the springs downstream of it
(the reflected torque, and the springs upstream, are not seen; they stay as the plant has
them). Twist coordinates make this stable and well scaled: the chain is anchored (no
rigid-body drift) and driven by the anchor's acceleration; no double integral of a noisy
torque is formed, so neither the drift nor the errors-in-variables bias of eq. 33 arise,
and the resonances may be excited (broadband logs work, and inform the fit best). The
plant's friction to the frame is part of the model: viscous (``ground_damping``) and
Coulomb (``ground_coulomb``, in the anchor's direction, the sign through the same low-pass
as every other signal); a logged ``load_torque_j`` is a known input. The logs and the model
pass through the same zero-phase low-pass, so the comparison is consistent.

The unknowns (``free``) are log-scales of ``stiffness``, ``damping`` and, on request,
``ground_damping`` and ``inertias`` (uniform: one scale on the plant's relative profile;
``per_spring``: one per spring or mass; ``stiffness_3``: that spring alone), so they stay
positive, plus the initial twist state; the other parameters are taken from the plant as
known. Levenberg–Marquardt (:mod:`.levenberg`) on CasADi's forward-mode derivatives finds
them, started from the ``corrected`` fit on a rigid-mode log, from the fit of the model to
the log's frequency responses (:mod:`.frf_fit`, itself started from a grid: no good guess
needed) on a log that excites the resonances, and from the plant file's values when
neither applies; a grid of uniform stiffness scales is the safety net that replaces any of
these starts when it fits the log at least :data:`.output_error.GRID_GAIN` times better. The low-pass
band comes from the log alone — 2.5× the frequency below which 99.9 % of the current's
energy lies, at most fs/10 — never from the starting parameters (it used to follow the
start's top resonance, so two starts filtered the log differently). The actuator's bound
from the encoder's quantum (:func:`.regressors.quantum_bandwidth`) is not applied: the
chain filters the noise of its input acceleration above its resonances and the outputs are
not differentiated, while that bound would cut into the resonances (on the Aalto bench it
gives 232 rad/s and leaves the soft shaft's damping undetermined). The
reflected torque is fitted alone first (the smoothest cost surface:
with every output at once, a start at half the stiffness was measured to stall at k_3
+45,000 %); then every output, each weighted by the inverse of its own residual RMS,
re-estimated until the weights settle (maximum likelihood with an unknown noise level per
sensor). What the log does not determine — a scaled Jacobian with a condition number above
``MAX_JACOBIAN_CONDITION``, or a standard error above :data:`.output_error.MAX_RELATIVE_ERROR` (100 %) of the value —
is refused, naming the parameter (a fit that stalls on a parameter the log hardly informs
otherwise returns the others wrong with tight intervals: measured with three per-mass
ground dampings free, k_3 −89 % ± 0.7 %). Samples where the anchor stands still are left
out of the residual: the Coulomb friction of a stuck motor is not F_c·sign(θ̇). The
standard errors are the sandwich of block scores with the band's allowance added in
quadrature: how far each estimate moves when the fit, started from its optimum, sees the
log through a band lowered to :data:`.regressors.ALLOWANCE_BAND` of itself (the mismatch
with a real rig — friction at reversals, the encoder's quantum, a delay — biases the fit
by what the band lets in, alike in every block, which the sandwich cannot see), and the
delay's allowance in quadrature too: how far they move toward the delay of the current the
residual prefers (refitted half a sample either way, :func:`.input_delay.probed_delay`; a
drive's current is often a fraction of a sample off its encoder, which biases the
stiffness as a phase error at the resonance would). A preferred delay of at least
:data:`.input_delay.DELAY_SAMPLES` samples that makes the residual
:data:`.input_delay.DELAY_RATIO` times smaller is a warning (``input_delay``) instead: give
``--delay``. And the quantum's allowance: how far each estimate moves when the anchor's
encoder is read at √2 its quantum (:mod:`.quantum_allowance`: the quantum is noise in the
motion that drives the model, an errors-in-variables bias that is worst behind a gear);
an estimate it moves by more than half is refused as decided by the quantum.

Logs of any length: the fit's samples — inputs, outputs, the anchor's speed —
wait on a row store (:mod:`.fit_data`, a temporary file beyond
:data:`flexsense.dsp.SPILL_ROWS` rows) that every pass of the fit reads a chunk at a time,
and a spooled log (:class:`flexsense.io.SpooledLog`) is read in chunks too, so memory does
not grow with the log's length. What needs whole
arrays — the band, the starts (the rigid-mode fit, the frequency response) and the
diagnostics (the frequency-response agreement, the excitation's lines) — sees the log's
first :data:`HEAD_ROWS` rows (2^20: every row of a shorter log, which is fitted exactly as
before), the fit itself every row; a note says so. The choice: a start only needs to be
good enough for the fit that follows (and the grid is its safety net), and a million rows
of a drive's log hold its band and its resonances; a log whose excitation changes after
its first 2^20 rows should be given ``--bandwidth``. The fit series of a log longer than
:data:`.results.SERIES_POINTS` holds every m-th kept sample.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from ..dsp import SPILL_ROWS
from ..errors import ConfigError, DataError, IdentificationError
from ..io import Log, LogSource
from ..io.delay import delayed
from ..io.sensors import sensor_targets
from ..plant.parameters import Chain, Plant, require_chain
from ..records import Finding
from .agreement import agreement, known_loads
from .anchored import Family, Layout, midpoints, substeps_for
from .chain import (
    MAX_RESONANT_ENERGY,
    reflected_torque,
    require_free_chain,
    rigid_fit,
    rigid_mode_report,
)
from .diagnostics import Check, Diagnostics, FitFigures, diagnose, frf_check, reversal_check
from .fit_data import FitColumns, fit_data
from .frf import frequency_response, spectral_lines
from .frf_fit import MAX_MAGNITUDE_ERROR, fit_frequency_response
from .input_delay import chain_delay_allowance
from .levenberg import (
    MAX_ITERATIONS,
)
from .modal_runner import CHUNK, ChainRunner
from .output_error import PROBE_ALIKE, OutputErrorFit, OutputErrorProblem, fit_output_error
from .quantum_allowance import coarsened, quantum_allowance
from .regressors import (
    ALLOWANCE_BAND,
    MotorSignals,
    allowance_note,
    default_bandwidth,
    motor_signal_chunks,
    motor_signals,
)
from .results import FitSeries, IdentificationResult, SolverInfo
from .unknowns import (
    DEFAULT_FREE,
    FREE_PARAMETERS,
    estimates_of,
    families_for,
    free_elements,
    free_remedy,
    parse_free,
    start_values,
)

__all__ = ["identify_chain_model", "midpoints", "parse_free", "FREE_PARAMETERS", "DEFAULT_FREE",
           "MAX_ITERATIONS"]

#: The fit to the frequency response starts the output-error fit when its median magnitude
#: error is at most this.
FRF_START_ERROR = MAX_MAGNITUDE_ERROR
#: The corrected rigid-mode fit starts the output-error fit only when its stiffness lies
#: more than this many standard errors above 0 (its bound, where it ends on a log it cannot
#: read: a start within its own error of 0 is none).
WARM_START_SIGMAS = 1.0
#: The rows of a long log that the band, the starts (the rigid-mode fit, the frequency
#: response) and the diagnostics see: its first ones; the fit itself sees every row.
HEAD_ROWS = SPILL_ROWS
_QUANTITY = {"reflected_torque": "reflected torque [N m]"}
_SINGULAR = {"stiffness": "stiffness", "damping": "damping",
             "ground_damping": "ground_damping", "inertias": "inertia"}


def _sliced(chain: Chain, anchor: int) -> Chain:
    """The chain downstream of mass ``anchor`` (0: the whole chain)."""
    return Chain(inertias=chain.inertias[anchor:], stiffness=chain.stiffness[anchor:],
                 damping=chain.damping[anchor:], ground_damping=chain.ground_damping[anchor:],
                 gear_ratios=chain.gear_ratios[anchor:],
                 ground_coulomb=chain.ground_coulomb[anchor:])


def _frf_start(plant: Plant, run: Log, positions: Sequence[int], shafts: Sequence[int],
               free: tuple[str, ...], per_spring: bool) -> tuple[Chain, str]:
    """The chain fitted to the log's frequency responses (:mod:`.frf_fit`: from the current
    to the motor's position and to each fitted sensor), and a note; the plant's chain
    where that fit is not good enough to start from."""
    chain = require_chain(plant, "the frequency-response start")
    columns = {"position": run.motor_position("the frequency-response start")}
    columns.update({f"position_{m}": run.sensors[f"position_{m}"] for m in positions})
    columns.update({f"shaft_torque_{s}": run.sensors[f"shaft_torque_{s}"] for s in shafts})
    try:
        responses = {name: frequency_response(run.current, y, run.fs,
                                              drifts=name.startswith("position"))
                     for name, y in columns.items()}
        fit = fit_frequency_response(plant, responses, run.dt,
                                     held=run.current_timing == "held", free=free,
                                     per_spring=per_spring)
    except (DataError, IdentificationError) as exc:
        return chain, f"the frequency response gives no start ({exc})"
    if not fit.is_usable or fit.magnitude_error > FRF_START_ERROR:
        return chain, (f"the frequency response gives no start (its fit {fit.status}, "
                       f"magnitude error {100 * fit.magnitude_error:.3g} %)")
    top = require_chain(fit.plant, "the frequency-response start")
    return top, (f"started from the fit to the frequency response ({fit.n_bins} bins, "
                 f"{fit.band[0]:.3g}–{fit.band[1]:.3g} rad/s, magnitude error "
                 f"{100 * fit.magnitude_error:.3g} %)")



def identify_chain_model(plant: Plant, run: LogSource, *, per_spring: bool = False,
                         bandwidth: float | None = None,
                         free: Sequence[str] = DEFAULT_FREE,
                         outputs: Sequence[str] | None = None,
                         progress: Callable[[int, float], None] | None = None
                         ) -> IdentificationResult:
    """Output-error identification of the chain's parameters (see module notes).

    Parameters
    ----------
    plant : Plant
        Identified actuator; the chain's known parameters, and the relative profile and
        fallback starting point of the free ones.
    run : Log or SpooledLog
        Any log of the loaded actuator (rigid-mode or broadband), of any length (a log of
        more than :data:`HEAD_ROWS` rows is fitted in chunks: module notes); its ``position_j`` and
        ``shaft_torque_j`` columns are fitted as further outputs, its ``load_torque_j``
        columns taken as known inputs. Without a motor encoder, the chain downstream of
        its first ``position_j`` is fitted.
    per_spring : bool
        One value per spring (or mass) of each free family instead of a scale on the
        plant's profile.
    bandwidth : float, optional
        Zero-phase low-pass [rad/s]; default from the log (module notes).
    free : sequence of str, optional
        The parameters estimated, among :data:`FREE_PARAMETERS`, or ``name_i`` for one
        element (default stiffness and damping; the rest are taken from the plant).
    outputs : sequence of str, optional
        The log's ``position_j`` and ``shaft_torque_j`` columns fitted beside the reflected
        torque (default every one; a sensor far from the free parameters, behind parts the
        plant knows only roughly, can pull them off: on run 1 of the Aalto bench the soft
        shaft came out at 30.6 N·m/rad with every encoder, 33.7 with the two next to it, the
        transducer's regressions 34.4–35.0). Without a motor encoder the first encoder is
        the anchor whatever this says.
    progress : callable, optional
        Called after each accepted Levenberg–Marquardt iteration with its number and
        the weighted residual sum of squares (at most ``MAX_ITERATIONS`` = 100 calls per
        weighting pass).

    Returns
    -------
    IdentificationResult
        ``kind="chain"``, ``method="model"``: each free family per spring or mass (tuples
        of length n; elements not estimated as the plant has them, with a NaN standard
        error), and the identified plant; ``details`` holds the fit of every output
        (``fit_position_3`` …); its fit series holds every m-th kept sample of a log
        longer than :data:`.results.SERIES_POINTS`.

    Raises
    ------
    IdentificationError
        If the fit does not converge, the log does not determine a free parameter, or the
        encoder's quantum decides one (:mod:`.quantum_allowance`).
    ConfigError
        A ``free`` name that is not a chain parameter.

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
    full = require_chain(plant, "chain identification")
    require_free_chain(plant, gears=True, ground=True)
    free = parse_free(free)
    at = _anchored(full, run, outputs, free, per_spring)
    notes = list(at.notes)  # this fit's, each step's added in its order
    anchor, positions, elements, encoder = at.anchor, at.positions, at.elements, at.encoder
    # what needs whole arrays — the band, the starts, the diagnostics — sees the log's first
    # HEAD_ROWS rows (a log of up to that many rows whole); the fit sees every row, chunked
    head = (run if isinstance(run, Log) and run.n_samples <= HEAD_ROWS
            else run[0:min(run.n_samples, HEAD_ROWS)])
    long = head.n_samples < run.n_samples
    if long:
        notes.append(Finding(
            "head",
            f"the band, the starts and the diagnostics from the log's first "
            f"{head.n_samples} rows; the fit over all {run.n_samples}"))
    # the band from the log alone (its current's content), never from the start
    bw = default_bandwidth(run.fs, current=head.current) if bandwidth is None else bandwidth
    sig = motor_signals(head, bw, encoder=encoder)
    reflected = anchor == 0
    start, reversals, start_notes = _start(plant, at, head, sig, free, per_spring)
    sensors, fitted_notes = _fit_notes(full, at, free)
    problem, columns, step_notes = _problem(plant, at, start, free, sig.dt, run.dt)
    notes += [*start_notes, *fitted_notes, *step_notes]
    families, nq, runner, labels = problem.families, problem.nq, problem.runner, problem.labels

    def fit_at(band: float, grid: bool, scales: np.ndarray | None = None,
               report: Callable[[int, float], None] | None = None,
               signals: Iterable[MotorSignals] | None = None, late: float = 0.0,
               log: Log | None = None) -> OutputErrorFit:
        """The output-error fit of the log (``log``: another reading of its head) filtered
        at ``band`` (``signals``: its motor signals, when the caller has them), its
        current taken ``late`` seconds later."""
        if signals is None:
            signals = (motor_signal_chunks(run, band, encoder=encoder, chunk=CHUNK,
                                           late=late / run.dt) if long and log is None
                       else [motor_signals(delayed(head if log is None else log, late), band,
                                           encoder=encoder)])
        with fit_data(plant, run, signals, columns, band, problem.substeps) as data:
            x0 = np.zeros(2 * at.chain.n)
            first = data.outputs(0, 1)[0][:, 0]
            for slot, m in enumerate(positions):  # each measured twist starts as the log's
                x0[m - 1] = first[int(reflected) + slot]
            return fit_output_error(data, problem, x0, band, grid=grid, progress=report,
                                    scales=scales)

    fit = fit_at(bw, "stiffness" in elements, report=progress,
                 signals=None if long else [sig])
    del sig
    moved, band_note = _band_allowance(
        lambda: fit_at(bw * ALLOWANCE_BAND, False, fit.z[:nq]).z[:nq], fit.z[:nq], bw)
    later, delay, delay_note = chain_delay_allowance(
        lambda late: fit_at(bw, False, fit.z[:nq], late=late), fit, nq, run.dt, reversals)
    coarse = None if long else coarsened(head, encoder)
    grain, grain_note = quantum_allowance(
        None if coarse is None else lambda: fit_at(bw, False, fit.z[:nq],
                                                   log=coarse[0]).z[:nq],
        fit.z[:nq], labels, 0.0 if coarse is None else coarse[1])
    notes += [*fit.notes, band_note, delay_note, grain_note]
    estimates, errors = estimates_of(families, fit.z, np.sqrt(
        fit.stderr**2 + moved**2 + later**2 + grain**2), full, anchor)
    fitted = dataclasses.replace(full, **estimates)
    uniform = not per_spring and all(len(set(v)) == 1 for v in estimates.values())
    names = (["reflected_torque"] if reflected else []) + sensors
    notes.append(Finding("runner", f"the chain simulated by the {runner.runner} recursion "
                 f"({runner.runs['modal']} modal runs, {runner.runs['blocked scan']} scans)"))
    series = fit.series
    return IdentificationResult(
        kind="chain", method="model", parameters=estimates, stderr=errors,
        is_uniform=uniform, rms_residual=fit.rms, fit_percent=float(fit.fits[0]),
        condition_number=fit.condition, n_samples=fit.kept,
        solver=SolverInfo("casadi-levenberg-marquardt", fit.status, fit.elapsed),
        plant=dataclasses.replace(plant, chain=fitted),
        details=_details(fit, problem, bw, anchor, names), notes=tuple(notes),
        series=FitSeries(series[0], series[1], series[2], _QUANTITY.get(
            names[0], f"{names[0]} [{'rad' if names[0].startswith('position') else 'N m'}]")),
        diagnostics=_diagnostics(plant, at, problem, head, fit, estimates).with_check(
            _start_dependence(fit, families, full, anchor, estimates), delay,
            *(() if reversals is None else (reversals,))))


def _details(fit: OutputErrorFit, problem: OutputErrorProblem, bw: float, anchor: int,
             names: list[str]) -> dict[str, float]:
    """The result's ``details``: how the fit ran, where it started, and each output's fit
    [%] where there are several."""
    details = {"iterations": float(fit.iterations), "bandwidth": bw,
               "start_stiffness": float(problem.families[0].values[0]),
               "start_damping": float(problem.families[1].values[0]),
               "masked_samples": float(fit.masked), "substeps": float(problem.substeps),
               "weighting_passes": float(fit.passes), "anchor": float(anchor)}
    if len(names) > 1:
        details.update({f"fit_{nm}": float(v) for nm, v in zip(names, fit.fits)})
    return details


def _problem(plant: Plant, at: _Anchored, start: Chain, free: tuple[str, ...], dt: float,
             run_dt: float) -> tuple[OutputErrorProblem, FitColumns, tuple[Finding, ...]]:
    """What every output-error fit of the log shares — the free families from the start,
    the unknowns' labels, the Runge–Kutta sub-steps (said in a note where more than one),
    the chain's runner — the log's columns it reads, and that note."""
    chain, elements, anchor = at.chain, at.elements, at.anchor
    full = require_chain(plant, "chain identification")
    families = families_for(plant, start, elements)
    # a direction that moves one element is named by it, a profile scale by its family
    labels = [f"{_SINGULAR[name]} {anchor + moved[0] + 1}" if len(moved) == 1 else name
              for name in FREE_PARAMETERS for moved in elements.get(name, [])]
    labels += [f"the initial state {i + 1}" for i in range(2 * chain.n)]
    ground = any(chain.ground_damping) or "ground_damping" in elements
    substeps = substeps_for(start, dt)
    said = (Finding("substeps", f"{substeps} Runge-Kutta steps per sample (the chain's "
                                f"fastest mode)"),) if substeps > 1 else ()
    # known torques: the logged loads, and the Coulomb friction to the frame in the anchor's
    # direction (the sign through the same low-pass as every other signal)
    torques = sorted(set(at.loads) | {m for m, f in enumerate(chain.ground_coulomb, 1) if f > 0})
    reflected = anchor == 0
    runner = ChainRunner(chain, dt, families, Layout(reflected, tuple(at.positions),
                                                     tuple(at.shafts), tuple(torques), ground,
                                                     substeps))
    reach = np.cumprod(chain.gear_ratios)
    columns = FitColumns(
        anchor=at.encoder, reflected=reflected,
        twists=tuple((f"position_{m + anchor}", float(reach[m - 1])) for m in at.positions),
        shafts=tuple(f"shaft_torque_{s + anchor}" for s in at.shafts),
        torques=tuple((f"load_torque_{m + anchor}" if m in at.loads else None,
                       float(chain.ground_coulomb[m - 1])) for m in torques),
        ground=ground, coulomb=plant.actuator.coulomb.mean > 0 or chain.has_ground_coulomb)
    return OutputErrorProblem(runner, families, start, labels, reflected, run_dt, substeps,
                              free_remedy(free, dict.fromkeys(FREE_PARAMETERS, full.n))), \
        columns, said


def _diagnostics(plant: Plant, at: _Anchored, problem: OutputErrorProblem, head: Log,
                 fit: OutputErrorFit, estimates: dict[str, tuple[float, ...]]) -> Diagnostics:
    """The fit's checks (:func:`.diagnostics.diagnose`): its residual against the measured
    series, the condition, the distance from the start, the fitted plant's frequency
    response against the log's, the excitation's lines."""
    full = require_chain(plant, "chain identification")
    fitted = dataclasses.replace(plant, chain=dataclasses.replace(full, **estimates))
    motor = head.motor_position("the output-error fit") if head.has_motor_encoder else None
    return diagnose(
        estimates, {name: getattr(full, name) for name in estimates},
        FitFigures(fit.series[1], fit.series[2], fit.condition, problem.nq, fit.z.size),
        start={f.name: start_values(f, full, at.anchor) for f in problem.families
               if f.base is not None},
        frf=frf_check(agreement(
            fitted, head.current,
            head.sensors[at.encoder] if at.anchor else head.motor_position("the output-error fit"),
            head.dt, held=head.current_timing == "held", output=at.encoder,
            motor_position=motor, loads=known_loads(head, fitted))),
        excitation=(spectral_lines(head.current), problem.nq))


@dataclass(frozen=True)
class _Anchored:
    """Where the fit is anchored and what it fits, in the anchored chain's numbering (mass
    anchor + i is mass i), with the notes so far."""

    pick: dict[str, list[int]]
    anchor: int
    positions: list[int]
    shafts: list[int]
    loads: list[int]
    chain: Chain
    elements: dict[str, list[list[int]]]
    encoder: str
    notes: tuple[Finding, ...]


def _anchored(full: Chain, run: LogSource, outputs: Sequence[str] | None,
              free: tuple[str, ...], per_spring: bool) -> _Anchored:
    """The anchor (the motor's encoder, or the first chain encoder) and the sensors, loads
    and free elements downstream of it."""
    pick, anchor = _sensors(run, full.n, outputs)
    if anchor == full.n:
        raise IdentificationError(
            f"the log has no motor encoder and its first encoder is on the last mass "
            f"({anchor}): no spring downstream of it to identify")
    notes: list[Finding] = []
    if anchor:
        notes.append(Finding(
            "anchor",
            f"no motor encoder: the chain is anchored at the encoder of mass "
            f"{anchor}; springs 1..{anchor} upstream of it are taken from the plant"))
        skipped = [f"shaft_torque_{s}" for s in pick["shaft_torque"] if s <= anchor] + [
            f"load_torque_{m}" for m in pick["load_torque"] if m <= anchor]
        if skipped:
            notes.append(Finding(
                "anchor",
                f"not used (upstream of the anchor): {', '.join(skipped)}"))
    return _Anchored(
        pick=pick, anchor=anchor,
        positions=[m - anchor for m in pick["position"] if m > anchor],
        shafts=[s - anchor for s in pick["shaft_torque"] if s > anchor],
        loads=[m - anchor for m in pick["load_torque"] if m > anchor],
        chain=_sliced(full, anchor), elements=free_elements(free, full.n, anchor, per_spring),
        encoder=f"position_{anchor}" if anchor else "position", notes=tuple(notes))


def _start(plant: Plant, at: _Anchored, head: Log, sig: MotorSignals, free: tuple[str, ...],
           per_spring: bool) -> tuple[Chain, Check | None, tuple[Finding, ...]]:
    """Where the fit starts — the corrected rigid-mode fit on a rigid-mode log, the fit to
    the frequency response, or the plant file's values — on a rigid-mode log with the
    stiffness free the ``rigid_reversals`` check, and the notes that say which."""
    chain = at.chain
    reflected = at.anchor == 0
    plain = reflected and chain.is_free and not chain.is_geared  # the corrected fit's chain
    start, rigid_log, said = _rigid_start(plant, sig) if plain else (None, False, None)
    notes: list[Finding] = [] if said is None else [said]
    reversals = reversal_check(sig.velocity) if rigid_log and "stiffness" in free else None
    if start is None and reflected and "stiffness" in free:
        start, note = _frf_start(plant, head, at.pick["position"], at.pick["shaft_torque"],
                                 free, per_spring)
        notes.append(Finding("start", note))
    if start is None or start is chain:
        why = ("the corrected rigid-mode fit gave none" if rigid_log else
               "the log is not a rigid-mode log, so the corrected fit does not apply" if plain
               else "the corrected fit needs a motor encoder, no gears and no friction to "
                    "the frame")
        notes.append(Finding("start", f"started from the plant file's values ({why})"))
        start = chain
    return start, reversals, tuple(notes)


def _fit_notes(full: Chain, at: _Anchored, free: Sequence[str]
               ) -> tuple[list[str], tuple[Finding, ...]]:
    """The sensor outputs' names, and the notes of what is estimated, known and fitted.
    Refused: nothing to fit (no motor encoder and no sensor downstream of the anchor)."""
    chain, anchor = at.chain, at.anchor
    notes: list[Finding] = []
    if chain.is_geared:
        notes.append(Finding(
            "gears",
            f"the chain's gears {list(full.gear_ratios)} are taken as known; every "
            f"parameter is in its own mass's (output) units"))
    known = [f for f in FREE_PARAMETERS if f not in at.elements
             and (f != "ground_damping" or any(chain.ground_damping))]
    known += ["ground_coulomb"] if chain.has_ground_coulomb else []
    notes.append(Finding("unknowns", f"estimated: {', '.join(free)}; taken from the plant: "
                 f"{', '.join(known) or 'nothing else'}"))
    sensors = [f"position_{m + anchor}" for m in at.positions] + [
        f"shaft_torque_{s + anchor}" for s in at.shafts]
    if sensors:
        notes.append(Finding(
            "outputs",
            f"outputs fitted{' beside the reflected torque' if anchor == 0 else ''}: "
            + ", ".join(sensors)))
    if at.loads:
        notes.append(Finding(
            "loads",
            "known inputs: " + ", ".join(f"load_torque_{m + anchor}" for m in at.loads)))
    if not (anchor == 0 or sensors):
        raise IdentificationError(
            f"the log has no motor encoder and no sensor downstream of mass {anchor}'s "
            f"encoder: nothing to fit")
    return sensors, tuple(notes)


def _sensors(run: LogSource, n: int, outputs: Sequence[str] | None
             ) -> tuple[dict[str, list[int]], int]:
    """The masses of the log's ``position``, ``shaft_torque`` and ``load_torque`` columns
    (those fitted: ``outputs``, the anchor's encoder always), and the anchor: the motor's
    encoder (0), or the first chain encoder on a log without one."""
    targets = sensor_targets(run.sensor_names, n, run.source)
    pick = {kind: sorted(i for kd, i in targets.values() if kd == kind)
            for kind in ("position", "shaft_torque", "load_torque")}
    anchor = 0 if run.has_motor_encoder else pick["position"][0]
    if outputs is not None:
        measured = [nm for nm in run.sensor_names if not nm.startswith("load_torque_")]
        for name in outputs:
            if name not in measured:
                raise ConfigError(f"outputs: {name!r} is not a sensor of {run.source}; it has "
                                  f"{', '.join(measured) or 'none'} (position_i, "
                                  f"shaft_torque_i)")
        for kind in ("position", "shaft_torque"):
            pick[kind] = [i for i in pick[kind] if f"{kind}_{i}" in outputs
                          or (kind == "position" and i == anchor)]
    return pick, anchor


def _rigid_start(plant: Plant, sig: MotorSignals
                 ) -> tuple[Chain | None, bool, Finding | None]:
    """The corrected rigid-mode fit as the start (None where it gives none), whether the
    log is a rigid-mode log, and the note that says which. A fit whose stiffness lies
    within its own standard error of 0 (at its bound, ten orders below any right value and
    beyond the grid's reach) is no start."""
    tau_obs = reflected_torque(plant, sig)
    report = rigid_mode_report(plant, tau_obs, sig.dt)
    if report["energy_above_resonance"] > MAX_RESONANT_ENERGY:
        return None, False, None
    try:
        rigid = rigid_fit(plant, sig, method="corrected", tau=tau_obs, report=report)
    except IdentificationError:  # a rigid-mode log that shows no twist
        return None, True, None
    k0, e0 = rigid.values("stiffness")[0], rigid.errors("stiffness")[0]
    if not k0 > WARM_START_SIGMAS * e0:
        return None, True, Finding("start", f"the corrected rigid-mode fit's stiffness "
                                            f"({k0:.3g} ± {e0:.3g}) is not told from 0: "
                                            f"not a start")
    return (require_chain(rigid.plant, "the warm start"), True,
            Finding("start", "started from the corrected rigid-mode fit"))


def _band_allowance(refit: Callable[[], np.ndarray], scales: np.ndarray, bw: float
                    ) -> tuple[np.ndarray, Finding]:
    """How far each log-scale moves with the band lowered to :data:`ALLOWANCE_BAND` of
    itself, the fit started from the optimum (zeros where that fit is refused), and the
    note that says so: the friction at reversals, the encoder's quantum and a delay bias
    the fit by what the band lets through, which the sandwich does not see."""
    try:
        moved = np.abs(refit() - scales)
    except IdentificationError as exc:
        return (np.zeros_like(scales),
                Finding("allowance", allowance_note(bw * ALLOWANCE_BAND, exc)))
    return np.asarray(moved), Finding("allowance", allowance_note(bw * ALLOWANCE_BAND))


def _start_dependence(fit: OutputErrorFit, families: list[Family], full: Chain, anchor: int,
                      estimates: dict[str, tuple[float, ...]]) -> Check:
    """The ``start_dependence`` check: other minima the probe found
    (:func:`.output_error.probe_starts`), with their values beside the fit's."""
    if not fit.others:
        return Check("start_dependence", "ok", 0.0, PROBE_ALIKE)
    shown = []
    for z, ratio in fit.others:
        other, _ = estimates_of(families, z, fit.stderr, full, anchor)
        values = ", ".join(f"{name} {_values(other[name])}" for name in other)
        shown.append(f"{values} (its residual {100 * (ratio - 1):+.2g} %)")
    here = ", ".join(f"{name} {_values(v)}" for name, v in estimates.items())
    return Check("start_dependence", "warning", float(len(fit.others)), PROBE_ALIKE,
                 f"from other starts the fit also ends at {'; '.join(shown)}, beside "
                 f"{here}: the log has more than one minimum that fits alike; excite more "
                 f"(broadband, through the resonances) or add a sensor on the chain")


def _values(v: tuple[float, ...]) -> str:
    return f"{v[0]:.4g}" if len(set(v)) == 1 else "[" + ", ".join(f"{x:.4g}" for x in v) + "]"
