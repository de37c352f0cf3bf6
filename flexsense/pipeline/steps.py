"""The identification step of a job on one log.

:func:`identify_log` is the function behind ``flexsense identify`` and every ``flexsense
batch`` identification, so a batch job computes exactly what the single command does
(the estimation step is :mod:`.estimation`). Results hold arrays and a JSON-ready summary
and write nothing (the caller decides where outputs go).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import replace

from ..errors import ConfigError, IdentificationError
from ..ident import IdentificationResult, identify_actuator, identify_chain, identify_chain_model
from ..ident.chain import AUTO_ROWS, chain_method
from ..io import Log, LogSource, SpooledLog
from ..io.delay import delayed
from ..plant import Plant, require_chain
from ..records import Finding
from .inputs import plant_for_input
from .options import IdentifyOptions
from .plausibility import plausibility

__all__ = ["identify_log"]


def identify_log(plant: Plant, log: LogSource | Sequence[LogSource], options: IdentifyOptions, *,
                 second: LogSource | None = None,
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
    log : Log or SpooledLog
        A spooled log is read in chunks by the actuator's identifications and the chain's
        output-error fit (memory that does not grow with the log); the chain's regressions
        (``paper``, ``corrected``) read it whole.
    options : IdentifyOptions
    second : Log or SpooledLog, optional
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
        From the identification itself, or a result with a failed diagnostic check
        (:mod:`flexsense.ident.diagnostics`).
    """
    timing = options.current_timing
    logs = [log] if isinstance(log, (Log, SpooledLog)) else list(log)
    runs = logs if timing is None else [replace(one, current_timing=timing) for one in logs]
    if options.kind == "actuator":  # it undoes the delay itself (and finds it: "auto")
        run2 = None if second is None else replace(
            second, added_inertia=added_inertia,
            current_timing=second.current_timing if timing is None else timing)
        return _refuse_failed(plausibility(identify_actuator(
            plant, runs, second=run2, coulomb=options.coulomb, offset=options.offset,
            bandwidth=options.bandwidth, friction=options.friction, method=options.method,
            delay=options.delay), plant_for_input(plant, runs[0]), runs))
    if second is not None:
        raise ConfigError("a second run with added inertia applies to the actuator only")
    runs = [delayed(one, float(options.delay) if options.delay else None) for one in runs]
    if len(runs) != 1:
        raise ConfigError(f"the chain's identifications fit one log, found {len(runs)}; "
                          f"several logs in one fit are for the actuator")
    run = runs[0]
    require_chain(plant, "chain identification", name=plant_name)
    model = plant_for_input(plant, run)
    method, why = options.method, ""
    if method == "auto":
        method, why = chain_method(model, run[0:min(run.n_samples, AUTO_ROWS)])
    if method == "model":
        result = identify_chain_model(model, run, per_spring=options.per_spring,
                                      bandwidth=options.bandwidth, free=options.free,
                                      outputs=options.outputs,
                                      progress=progress)
    else:  # the regressions read the log whole
        whole = run if isinstance(run, Log) else run[0:run.n_samples]
        result = identify_chain(model, whole, method=method, bandwidth=options.bandwidth)
    if why:
        result = replace(result, notes=(Finding("method", f"method auto: {method} ({why})"),)
                         + result.notes)
    if model is not plant:
        result = replace(result, plant=replace(result.plant, actuator=plant.actuator),
                         notes=result.notes + (Finding(
                             "input", "the log holds the motor torque: k_t is not used"),))
    return _refuse_failed(plausibility(result, model, [run]))


def _refuse_failed(result: IdentificationResult) -> IdentificationResult:
    """A result with a failed diagnostic check is not one to write: exit 4, saying which."""
    failed = result.diagnostics.failed
    if failed:
        raise IdentificationError("; ".join(f"{c.name}: {c.message}" for c in failed))
    return result
