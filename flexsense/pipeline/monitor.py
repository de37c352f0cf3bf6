"""Watching a drive over its life: the identifications over windows of a long log or over
many logs, each parameter's series, and the changes in it (:mod:`.changes`).

A monitor run is a batch run (:func:`.batch.run_batch`: local workers or Dask, results
reused when their inputs are unchanged) of one job per window, followed by the change
detector on every identified parameter. A window whose job failed, or whose result carries
a warning from its checks, is recorded with its status and its reasons, and its values are
not given to the detector: a window the tool cannot stand behind does not move a trend.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ConfigError
from ..io import LogSource, SpooledLog, open_log, write_log, write_table
from ..io.atomic import atomic_write_text
from ..io.guard import refuse_outputs_on_inputs as guard_outputs
from ..io.window import Window, windowed
from ..records import Finding, Record, json_document
from .batch import run_batch
from .batch_report import SCHEMA_VERSION, BatchReport
from .changes import DEFAULT_BASELINE, DEFAULT_RATE, Alarm, cusum_threshold, detect_changes
from .jobs import Job, check_job_name
from .out_folder import locked

__all__ = ["LogSpan", "MonitorWindow", "MonitorResult", "log_span", "opened", "span_of",
           "window_jobs",
           "same_rig", "window_record", "monitor_windows", "monitor_table", "monitor_doc",
           "write_monitor", "run_monitor", "read_job_doc", "MONITOR_FILES", "window_files",
           "WINDOWS_FOLDER"]


@dataclass(frozen=True)
class LogSpan(Record):
    """What a monitor needs of a log before it runs: its time span, rate and columns.

    Attributes
    ----------
    path : str
    fs : float
        [Hz].
    start, end : float
        The first and last sample's time [s], in the log's own time.
    columns : tuple of str
        The measured columns it holds (``current``, ``position``, sensors), in order.
    """

    path: str
    fs: float
    start: float
    end: float
    columns: tuple[str, ...]


def opened(job: Job) -> LogSource:
    """``job``'s log read as the job reads it (its columns, units, join and resampling),
    its truth too, in bounded memory (:func:`flexsense.io.open_log`; close a spooled one).

    Parameters
    ----------
    job : Job

    Returns
    -------
    Log or SpooledLog

    Raises
    ------
    DataError, ConfigError
        The log cannot be read.
    """
    return open_log(job.log, columns=job.columns, units=job.units, truth=True, join=job.join,
                    resample=job.resample)


def span_of(path: str, log: LogSource) -> LogSpan:
    """The span of an opened log.

    Parameters
    ----------
    path : str
        Its file, for the messages.
    log : Log or SpooledLog

    Returns
    -------
    LogSpan
    """
    start = float(log[0:2].time[0])
    columns = ("current",) + (("position",) if log.has_motor_encoder else ()) + tuple(
        sorted(log.sensor_names))
    return LogSpan(path, float(log.fs), start, start + (log.n_samples - 1) * log.dt, columns)


def log_span(job: Job) -> LogSpan:
    """The span of ``job``'s log (:func:`opened`, :func:`span_of`).

    Parameters
    ----------
    job : Job

    Returns
    -------
    LogSpan

    Raises
    ------
    DataError, ConfigError
        The log cannot be read.
    """
    log = opened(job)
    try:
        return span_of(job.log, log)
    finally:
        _close(log)


def _close(log: LogSource) -> None:
    if isinstance(log, SpooledLog):
        log.close()


def same_rig(spans: Sequence[LogSpan]) -> None:
    """Refuse logs that cannot be one rig's series: another sampling rate (beyond 0.1 %)
    or other columns than the first log's.

    Parameters
    ----------
    spans : sequence of LogSpan

    Raises
    ------
    ConfigError
        Naming the first log that differs, what was expected and what was found.
    """
    first = spans[0]
    for span in spans[1:]:
        if abs(span.fs / first.fs - 1.0) > 1e-3:
            raise ConfigError(f"{span.path}: sampled at {span.fs:.6g} Hz, expected "
                              f"{first.fs:.6g} Hz as {first.path}: a monitor follows one rig; "
                              f"run another monitor for this log")
        if span.columns != first.columns:
            raise ConfigError(f"{span.path}: columns {', '.join(span.columns)}, expected "
                              f"{', '.join(first.columns)} as {first.path}: a monitor follows "
                              f"one rig; run another monitor for this log")


def window_jobs(job: Job, span: LogSpan, window: float, step: float) -> list[Job]:
    """``job`` over windows of ``window`` seconds (``window`` × fs samples) every ``step``
    seconds of its log, named ``NAME.w0000`` on; the last window ends within the log.

    Parameters
    ----------
    job : Job
    span : LogSpan
        Its log's (:func:`log_span`).
    window, step : float
        [s], positive.

    Returns
    -------
    list of Job

    Raises
    ------
    ConfigError
        A window or step that is not positive, or a window longer than the log.
    """
    if not (window > 0 and math.isfinite(window)):
        raise ConfigError(f"--window: expected a positive duration, found {window!r} s")
    if not (step > 0 and math.isfinite(step)):
        raise ConfigError(f"--step: expected a positive duration, found {step!r} s")
    dt = 1.0 / span.fs
    length = span.end - span.start + dt  # N samples hold N sample intervals
    if window > length * (1 + 1e-9):
        raise ConfigError(f"{span.path}: --window {window:g} s is longer than the log "
                          f"({length:.6g} s); give a shorter window")
    count = int(math.floor((length - window) / step + 1e-9)) + 1
    # a window of W seconds holds W·fs samples: from its start to one sample before W
    return [replace(job, name=check_job_name(f"{job.name}.w{i:04d}", job.log),
                    window=Window(span.start + i * step, span.start + i * step + window - dt))
            for i in range(count)]


@dataclass(frozen=True)
class MonitorWindow(Record):
    """One window's identification, as the detector sees it.

    Attributes
    ----------
    name, log : str
    start, end : float or None
        The window in the log's own time [s]; None for a whole log.
    status : {"ok", "warning", "failed"}
        ``warning``: the result carries a warning from its checks; ``failed``: refused or
        not read. Only ``ok`` windows are given to the detector.
    values, stderrs : mapping of str to float
        The identified parameters (``step.name``, a tuple's elements as ``name_1`` …) and
        their standard errors: those with an interval (the others are the plant file's).
    reasons : tuple of str
        The warnings, or why it failed.
    """

    name: str
    log: str
    start: float | None
    end: float | None
    status: str
    values: Mapping[str, float] = field(default_factory=dict)
    stderrs: Mapping[str, float] = field(default_factory=dict)
    reasons: tuple[str, ...] = ()


def _flat(step: str, doc: Mapping[str, Any], key: str) -> dict[str, float]:
    """``doc[key]`` (a result's parameters or standard errors) as ``step.name`` floats, a
    tuple's elements as ``name_1`` … (those it does not give left out)."""
    out: dict[str, float] = {}
    for name, value in (doc.get(key) or {}).items():
        if isinstance(value, (list, tuple)):  # the elements not identified are None
            out |= {f"{step}.{name}_{i + 1}": float(v) for i, v in enumerate(value)
                    if isinstance(v, (int, float))}
        elif isinstance(value, (int, float)) and not isinstance(value, bool):
            out[f"{step}.{name}"] = float(value)
    return out


def _warnings(doc: Mapping[str, Any]) -> list[str]:
    """The warnings of one step's result: its checks' (identify) or its own (estimate)."""
    checks = (doc.get("diagnostics") or {}).get("checks", [])
    found = [f"{c['name']}: {c.get('message', '')}" for c in checks
             if isinstance(c, Mapping) and c.get("status") in ("warning", "failed")]
    return found + [str(Finding.of(w)) for w in doc.get("warnings", [])]


def window_record(job: Job, status: str, result: Mapping[str, Any] | None,
                  message: str | None = None) -> MonitorWindow:
    """The window of ``job`` from its batch status and result.

    Parameters
    ----------
    job : Job
    status : str
        The batch record's (``ok``, ``reused``, ``failed``, ``not-run``).
    result : mapping or None
        The job's result (step: the identify or estimate document).
    message : str, optional
        Why it failed.

    Returns
    -------
    MonitorWindow
    """
    start = None if job.window is None else job.window.start
    end = None if job.window is None else job.window.end
    if status not in ("ok", "reused") or result is None:
        return MonitorWindow(job.name, job.log, start, end, "failed",
                             reasons=(message or f"the job was {status}",))
    values: dict[str, float] = {}
    stderrs: dict[str, float] = {}
    reasons: list[str] = []
    for step, doc in result.items():
        values |= _flat(step, doc, "parameters")
        stderrs |= _flat(step, doc, "stderr")
        reasons += _warnings(doc)
    # a value without an interval (or a zero one) is the plant file's, taken as known
    values = {k: v for k, v in values.items() if stderrs.get(k, math.nan) > 0}
    stderrs = {k: stderrs[k] for k in values}
    return MonitorWindow(job.name, job.log, start, end, "warning" if reasons else "ok",
                         values, stderrs, tuple(reasons))


@dataclass(frozen=True)
class MonitorResult(Record):
    """A monitor run: every window, and the changes found.

    Attributes
    ----------
    windows : tuple of MonitorWindow
        In time order (the jobs' order).
    alarms : tuple of Alarm
        Every parameter's, in the order of the windows they were raised at.
    rate : float
        The false-alarm rate per window the detector was set for.
    threshold : float
        The CUSUM's threshold h for it.
    baseline : int
        Usable windows that set each reference.
    parameters : tuple of str
        Every parameter identified in at least one window.
    """

    windows: tuple[MonitorWindow, ...]
    alarms: tuple[Alarm, ...]
    rate: float
    threshold: float
    baseline: int
    parameters: tuple[str, ...]

    def counts(self) -> dict[str, int]:
        """The windows per status.

        Returns
        -------
        dict of str to int
            ``ok``, ``warning``, ``failed``.
        """
        return {st: sum(w.status == st for w in self.windows) for st in ("ok", "warning", "failed")}


def monitor_windows(windows: Sequence[MonitorWindow], *, rate: float = DEFAULT_RATE,
                    baseline: int = DEFAULT_BASELINE) -> MonitorResult:
    """The change detector on every parameter's series over ``windows``.

    Parameters
    ----------
    windows : sequence of MonitorWindow
        In time order.
    rate : float, optional
        False alarms per window.
    baseline : int, optional
        Usable windows that set each reference.

    Returns
    -------
    MonitorResult

    Raises
    ------
    ConfigError
        A rate out of (0, 0.5) or a baseline below 2.
    """
    names: list[str] = []
    for w in windows:
        names += [k for k in w.values if k not in names]
    alarms: list[Alarm] = []
    for name in names:
        usable = [w.status == "ok" and name in w.values for w in windows]
        x = [w.values[name] if ok else math.nan for w, ok in zip(windows, usable)]
        s = [w.stderrs.get(name, math.nan) if ok else math.nan for w, ok in zip(windows, usable)]
        alarms += detect_changes(name, x, s, rate=rate, baseline=baseline)
    alarms.sort(key=lambda a: (a.window, a.parameter))
    return MonitorResult(tuple(windows), _in_context(alarms, windows), rate,
                         cusum_threshold(rate), baseline, tuple(names))


#: The actuator's parameters that the chain's identification takes from the plant file:
#: the chain's fit matches its spring torque to the torque the chain puts on the motor,
#: which is the motor's current less its inertia's and its friction's torques.
_MOTOR_FRICTION = ("identify-actuator.viscous_friction", "identify-actuator.coulomb_friction")


def _in_context(alarms: list[Alarm], windows: Sequence[MonitorWindow]) -> tuple[Alarm, ...]:
    """The alarms, each chain parameter's raised once the motor's friction had changed
    saying so: the plant file's friction is stale from then on, and the chain's fit moves
    with it."""
    names = [w.name for w in windows]
    friction = [a for a in alarms if a.parameter in _MOTOR_FRICTION]
    out = []
    for a in alarms:
        before = [f for f in friction if f.start <= a.window]
        if a.parameter.startswith("identify-chain.") and before:
            f = before[-1]
            a = replace(a, context=(
                f"follows the motor's {f.parameter.split('.')[-1]} change ({100 * f.relative:+.0f} "
                f"% since {names[f.start]}): the chain's fit takes the motor's friction from "
                f"the plant file, so it moves with a stale one; put the new friction in the "
                f"chain's plant file and run again"))
        out.append(a)
    return tuple(out)


def monitor_table(result: MonitorResult) -> dict[str, np.ndarray]:
    """One row per window: its name, log, span and status, and every parameter's value
    and standard error (NaN where the window has none, or failed).

    Parameters
    ----------
    result : MonitorResult

    Returns
    -------
    dict of str to ndarray
    """
    ws = result.windows
    nan = math.nan
    table: dict[str, np.ndarray] = {
        "window": np.array([w.name for w in ws]), "log": np.array([w.log for w in ws]),
        "start_s": np.array([nan if w.start is None else w.start for w in ws]),
        "end_s": np.array([nan if w.end is None else w.end for w in ws]),
        "status": np.array([w.status for w in ws])}
    for name in result.parameters:
        table[name] = np.array([w.values.get(name, nan) for w in ws])
        table[f"{name}_stderr"] = np.array([w.stderrs.get(name, nan) for w in ws])
    return table


def monitor_doc(result: MonitorResult) -> dict[str, Any]:
    """The ``monitor.json`` object.

    Parameters
    ----------
    result : MonitorResult

    Returns
    -------
    dict
    """
    names = [w.name for w in result.windows]
    return {"schema_version": SCHEMA_VERSION, "kind": "monitor",
            "detector": {"method": "two-sided CUSUM of values standardised by their "
                         "intervals", "rate_per_window": result.rate,
                         "threshold": result.threshold, "baseline_windows": result.baseline},
            "parameters": list(result.parameters),
            "counts": result.counts(),
            "alarms": [{**a.to_dict(), "at": names[a.window], "since": names[a.start],
                        "relative": a.relative} for a in result.alarms],
            "windows": [w.to_dict() for w in result.windows]}


#: The files a monitor run writes besides the batch's.
MONITOR_FILES = ("monitor.csv", "monitor.parquet", "monitor.json")


def write_monitor(folder: str | os.PathLike[str], result: MonitorResult) -> list[Path]:
    """``monitor.csv``, ``monitor.parquet`` and ``monitor.json`` in ``folder``, atomically.

    Parameters
    ----------
    folder : path
    result : MonitorResult

    Returns
    -------
    list of Path
        The files written.
    """
    out = Path(folder)
    table = monitor_table(result)
    paths = [out / name for name in MONITOR_FILES]
    write_table(paths[0], table)
    write_table(paths[1], table)
    atomic_write_text(paths[2], json_document(monitor_doc(result)))
    return paths


def window_files(log: LogSource, windows: Sequence[Job], folder: Path) -> list[Job]:
    """The windows' rows of a log written once, each as ``folder/NAME.parquet`` in
    flexsense's columns and SI units (its truth too), and the windows' jobs reading their
    own file: a long log is read once (spooled, in bounded memory), not once per window.

    Parameters
    ----------
    log : Log or SpooledLog
        The whole log, as its job reads it (:func:`opened`).
    windows : sequence of Job
        Its windows (:func:`window_jobs`).
    folder : Path
        Where the windows' files go (made when missing).

    Returns
    -------
    list of Job
        ``windows``, each reading its file (its columns, units, join and resampling done).
    """
    folder.mkdir(parents=True, exist_ok=True)
    for w in windows:
        if w.window is not None:  # every window of window_jobs has one
            write_log(folder / f"{w.name}.parquet", windowed(log, w.window))
    return [replace(w, log=str(folder / f"{w.name}.parquet"), columns=None, units=None,
                    join=None, resample=None) for w in windows]


#: The folder of an output folder that holds the windows' rows (:func:`window_files`).
WINDOWS_FOLDER = "windows"


def run_monitor(jobs: Sequence[Job], out: str | os.PathLike[str], *,
                window: float | None = None, step: float | None = None,
                rate: float = DEFAULT_RATE, baseline: int = DEFAULT_BASELINE,
                run: Callable[..., BatchReport] = run_batch, **batch: Any
                ) -> MonitorResult:
    """Check that the logs are one rig's (:func:`same_rig`), cut them into windows
    (:func:`window_jobs`, :func:`window_files`) where asked, run the windows' jobs
    (:func:`.batch.run_batch`, its options in ``batch``), then the detector; writes the
    windows' files, the batch's outputs and :func:`write_monitor`'s into ``out``.

    Parameters
    ----------
    jobs : sequence of Job
        One per log, in time order.
    out : path
        The output folder.
    window, step : float, optional
        [s]: each log cut into windows this long, this far apart (default ``window``);
        whole logs when None.
    rate, baseline : optional
        As for :func:`monitor_windows`.
    run : callable, optional
        The batch engine.
    **batch
        ``workers``, ``scheduler``, ``on_record``, ``should_stop``, ``inputs``, ...

    Returns
    -------
    MonitorResult

    Raises
    ------
    ConfigError
        Logs of different rigs, a window longer than a log, a bad rate or baseline, and
        as :func:`.batch.run_batch`; nothing is written then.
    """
    cusum_threshold(rate)  # a bad rate is refused before anything runs or is written
    if baseline < 2:
        raise ConfigError(f"--baseline: expected at least 2 windows, found {baseline}")
    folder = Path(out)
    todo, origin = _planned(jobs, folder, window, step, batch.get("inputs", ()))
    report = run(todo, out, **batch)
    results = _results(folder, report)
    windows = [replace(window_record(job, rec.status, results.get(job.name), rec.message),
                       log=whole.log)
               for job, whole, rec in zip(todo, origin, report.records)]
    result = monitor_windows(windows, rate=rate, baseline=baseline)
    with locked(folder):
        write_monitor(folder, result)
    return result


def _planned(jobs: Sequence[Job], folder: Path, window: float | None, step: float | None,
             inputs: Sequence[str]) -> tuple[list[Job], list[Job]]:
    """The jobs to run and, for each, the job of the whole log it came from: every log read
    once, checked to be one rig's and, with ``window``, cut into its windows' files (every
    window checked before any is written, the outputs checked against the inputs)."""
    read = [p for j in jobs for p in (j.log, j.plant, j.join.path if j.join else None)]
    if window is None:  # whole logs: each read for its span alone, one at a time
        same_rig([log_span(job) for job in jobs])
        guard_outputs({f"{name} in --out": folder / name for name in MONITOR_FILES},
                      [*read, *inputs], check=folder.is_dir())
        return list(jobs), list(jobs)
    logs = [opened(job) for job in jobs]  # kept open (spooled) until their windows are cut
    try:
        spans = [span_of(job.log, log) for job, log in zip(jobs, logs)]
        same_rig(spans)
        cut = [window_jobs(job, span, window, window if step is None else step)
               for job, span in zip(jobs, spans)]
        guard_outputs({f"{name} in --out": folder / name for name in MONITOR_FILES},
                      [*read, *inputs], check=folder.is_dir())
        folder.mkdir(parents=True, exist_ok=True)
        todo: list[Job] = []
        origin: list[Job] = []
        with locked(folder):
            for job, log, windows in zip(jobs, logs, cut):
                todo += window_files(log, windows, folder / WINDOWS_FOLDER)
                origin += [job] * len(windows)
        return todo, origin
    finally:
        for log in logs:
            _close(log)


def _results(folder: Path, report: BatchReport) -> dict[str, Mapping[str, Any]]:
    """Each settled job's result, from its ``NAME.json`` in the batch folder."""
    found: dict[str, Mapping[str, Any]] = {}
    for rec in report.records:
        if rec.status in ("ok", "reused"):
            doc = read_job_doc(folder / f"{rec.name}.json")
            if doc is not None:
                found[rec.name] = doc["result"]
    return found


def read_job_doc(path: Path) -> Mapping[str, Any] | None:
    """A batch job's document (``NAME.json``), or None when it is not one.

    Parameters
    ----------
    path : Path

    Returns
    -------
    mapping or None
    """
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if isinstance(doc, dict) and doc.get("kind") == "batch-job" and isinstance(
            doc.get("result"), dict):
        return doc
    return None
