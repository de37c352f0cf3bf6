"""Batch jobs: what a job is, the jobs file, the content hash, and running one job.

A jobs file is TOML (parsed by :mod:`tomllib`: nothing in it is evaluated). Top-level keys
give defaults for every job; each ``[job.NAME]`` table is one job and overrides them::

    plant = "rig.toml"              # default plant (file or preset); else --plant
    steps = ["estimate"]            # any of identify-actuator, identify-chain, estimate
    current_timing = "held"         # the logs' current timing (held | sampled)
    [estimate]                      # default options of a step
    method = "smoother"

    [job.run01]
    log = "logs/run01.csv"          # relative paths are relative to the jobs file
    [job.run02]
    log = "logs/run02.csv"
    steps = ["identify-chain", "estimate"]
    [job.run02.identify-chain]
    method = "model"

Precedence, lowest first: built-in defaults, the command line, the file's top level, the
job's table. A job's steps run in the order identify-actuator → identify-chain → estimate,
each identification feeding the plant to the next step.

A job name becomes a file name in the output folder, so it must be a plain name (letters,
digits, ``_ . + -``, not starting with a dot): ``../../x`` is rejected, nothing is ever
written outside the output folder.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import time
import traceback
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any

from ..errors import ConfigError, FlexsenseError
from ..ident import parse_free
from ..io import format_table, load_plant, plant_to_toml, read_log, read_toml
from ..io.merge import JoinSpec, ResampleSpec
from ..io.sampling import check_drive_rate
from ..io.tables import check_regular_file
from ..io.window import Window, windowed
from ..observers import TorqueSpec
from ..plant import PRESETS
from ..records import Record
from ..version import __version__
from .estimation import estimate_log
from .options import EstimateOptions, IdentifyOptions
from .steps import identify_log

__all__ = ["STEPS", "STEP_OPTIONS", "check_steps", "Job", "JobOutcome", "read_jobs",
           "jobs_from_logs", "job_hash", "run_job", "check_job_name", "HashInterrupted",
           "HASH_BLOCK"]

STEPS = ("identify-actuator", "identify-chain", "estimate")
RESERVED_NAMES = ("summary",)
_NAME = re.compile(r"^[A-Za-z0-9_+-][A-Za-z0-9_.+-]{0,127}$")
_JOB_KEYS = ("log", "plant", "steps", "current_timing", "columns", "units", "join",
             "resample") + STEPS
_TOP_KEYS = ("plant", "steps", "current_timing", "columns", "units", "resample", "job") + STEPS
# option name -> accepted types, per step (the fields of the options records)
STEP_OPTIONS: Mapping[str, Mapping[str, tuple[type, ...]]] = MappingProxyType({
    "identify-actuator": {"method": (str,), "coulomb": (bool,), "offset": (bool,),
                          "friction": (str,), "bandwidth": (int, float),
                          "delay": (int, float, str)},
    "identify-chain": {"method": (str,), "per_spring": (bool,), "free": (list, str),
                       "outputs": (list, str),
                       "bandwidth": (int, float), "delay": (int, float)},
    "estimate": {"method": (str,), "causal": (bool,), "ext_mass": (int,),
                 "torque_model": (str,), "torque_intensity": (int, float, str),
                 "intensity_range": (list,),
                 "bandwidth": (int, float), "encoder_resolution": (int, float),
                 "current_noise": (int, float, str), "transducer_noise": (int, float),
                 "delay": (int, float, str)},
})


@dataclass(frozen=True)
class Job:
    """One job: a log, a plant and the steps to run on it.

    Attributes
    ----------
    name : str
        Plain file name stem of the job's outputs in the output folder.
    log : str
        Path of the log.
    plant : str
        Plant TOML path or preset name.
    steps : tuple of str
        A subsequence of :data:`STEPS`.
    identify_actuator, identify_chain : IdentifyOptions
    estimate : EstimateOptions
    columns, units : mapping or None
        The log's column names and units (as ``--columns`` / ``--units``).
    join : JoinSpec or None
        A second file on the log's clock (as ``--join``).
    resample : ResampleSpec or None
        A uniform rate for a jittering log (as ``--resample``).
    window : Window or None
        Only the log's rows in this span of its own time (a monitor's window,
        :mod:`.monitor`); the whole log when None.
    """

    name: str
    log: str
    plant: str
    steps: tuple[str, ...] = ("estimate",)
    identify_actuator: IdentifyOptions = field(default_factory=lambda: IdentifyOptions("actuator"))
    identify_chain: IdentifyOptions = field(default_factory=lambda: IdentifyOptions("chain"))
    estimate: EstimateOptions = field(default_factory=EstimateOptions)
    columns: Mapping[str, str] | None = None
    units: Mapping[str, str] | None = None
    join: JoinSpec | None = None
    resample: ResampleSpec | None = None
    window: Window | None = None

    def options(self) -> dict[str, Any]:
        """Everything but the input files, as plain data (for the hash and the result).

        Returns
        -------
        dict
        """
        doc: dict[str, Any] = {"steps": list(self.steps)}
        for step in self.steps:
            doc[step] = getattr(self, step.replace("-", "_")).to_dict()
        doc["columns"] = dict(self.columns or {})
        doc["units"] = dict(self.units or {})
        if self.join is not None:
            doc["join"] = {"file": self.join.path, "offset_s": self.join.offset}
        if self.resample is not None:
            doc["resample"] = {"fs": self.resample.fs, "upsample": self.resample.upsample}
        if self.window is not None:
            doc["window_s"] = [self.window.start, self.window.end]
        return doc


@dataclass(frozen=True)
class JobOutcome(Record):
    """What running a job produced (nothing is written by :func:`run_job`).

    Attributes
    ----------
    name : str
    ok : bool
    result : mapping
        JSON-ready result: one entry per step (``identify-actuator`` and
        ``identify-chain`` as the ``identify --json`` object, ``estimate`` as the
        ``estimate --json`` summary). No timings: a job's result does not depend on
        which machine or backend ran it.
    texts : mapping of str to str
        Output files' text by file suffix: ``estimate.csv`` (formatted where the job ran,
        so the writer only writes), ``plant.toml`` (the plant after the identifications).
    error_class, message : str or None
        Why a failed job failed (``internal`` in ``error_class`` marks a bug).
    seconds : float
        Wall time of the job where it ran [s].
    """

    name: str
    ok: bool
    result: Mapping[str, Any] = field(default_factory=dict)
    texts: Mapping[str, str] = field(default_factory=dict, repr=False)
    error_class: str | None = None
    message: str | None = None
    seconds: float = 0.0


def check_job_name(name: object, where: str) -> str:
    """``name`` if it is a plain output-file stem, else a ConfigError naming ``where``.

    Parameters
    ----------
    name : object
        The candidate name.
    where : str
        Where it was given, for the message.

    Returns
    -------
    str

    Raises
    ------
    ConfigError
        Not a plain file-name stem: other characters than letters, digits and ``_ . + -``,
        a leading ``.``, more than 128 characters, or a reserved name (``summary``).
    """
    if not isinstance(name, str) or not _NAME.match(name) or name in RESERVED_NAMES:
        raise ConfigError(
            f"{where}: job name {name!r} is not a plain file name (expected letters, digits and "
            f"_ . + - only, not starting with '.', at most 128 characters, not "
            f"{', '.join(RESERVED_NAMES)}); a job's outputs must stay inside --out")
    return name


def check_steps(value: object, where: str) -> tuple[str, ...]:
    """A job's steps: names of :data:`STEPS`, each once, in their order.

    Parameters
    ----------
    value : object
        A step name or a list of them.
    where : str
        What gave them, for the message (``jobs.toml: job 'a'.steps``).

    Returns
    -------
    tuple of str

    Raises
    ------
    ConfigError
        Not a list of step names, an unknown name, a repeat or another order.
    """
    if isinstance(value, str):
        value = [value]
    if not (isinstance(value, list) and value and all(isinstance(s, str) for s in value)):
        raise ConfigError(f"{where}: expected a non-empty list of step names, found {value!r}")
    for s in value:
        if s not in STEPS:
            raise ConfigError(f"{where}: unknown step {s!r}; expected any of {', '.join(STEPS)}")
    if len(set(value)) != len(value) or sorted(value, key=STEPS.index) != value:
        raise ConfigError(f"{where}: expected each step once, in the order {' -> '.join(STEPS)}; "
                          f"found {', '.join(value)}")
    return tuple(value)


def _string_map(value: object, where: str) -> dict[str, str]:
    if not (isinstance(value, dict) and all(isinstance(v, str) for v in value.values())):
        raise ConfigError(f"{where}: expected a table of strings (name = \"...\"), found {value!r}")
    return dict(value)


def _step_table(value: object, step: str, where: str) -> dict[str, Any]:
    if not isinstance(value, dict):
        raise ConfigError(f"{where}: expected a table of {step} options, found {value!r}")
    allowed = STEP_OPTIONS[step]
    for key, v in value.items():
        if key not in allowed:
            raise ConfigError(f"{where}.{key}: unknown option; expected any of "
                              f"{', '.join(allowed)}")
        types = allowed[key]
        if not isinstance(v, types) or (bool not in types and isinstance(v, bool)):
            names = " or ".join(t.__name__ for t in types)
            raise ConfigError(f"{where}.{key}: expected {names}, found {v!r}")
    out = dict(value)
    if "torque_model" in out and out["torque_model"] != "auto":  # the one place a jobs
        try:  # file's model text is parsed
            out["torque_model"] = TorqueSpec.parse(out["torque_model"])
        except ConfigError as exc:
            raise ConfigError(f"{where}.{exc}") from None
    if "free" in out:
        try:
            out["free"] = parse_free(out["free"])
        except ConfigError as exc:
            raise ConfigError(f"{where}.{exc}") from None
    return out


def _join_and_resample(doc: Mapping[str, Any]) -> dict[str, Any]:
    """A level's ``join`` and ``resample`` settings, parsed as the options' texts are."""
    out: dict[str, Any] = {}
    if "join" in doc:
        if not isinstance(doc["join"], str):
            raise ConfigError(f"--join: expected \"OTHER[:OFFSET_S]\", found {doc['join']!r}")
        out["join"] = JoinSpec.parse(doc["join"])
    if "resample" in doc:
        value = doc["resample"]
        if isinstance(value, bool) or not isinstance(value, (int, float, str)):
            raise ConfigError(f"--resample: expected HZ or \"HZ:upsample\", found {value!r}")
        out["resample"] = ResampleSpec.parse(str(value))
    return out


def _layer(doc: Mapping[str, Any], keys: tuple[str, ...], where: str) -> dict[str, Any]:
    """Validate one level of the jobs file (top level or a job) into plain settings."""
    for key in doc:
        if key not in keys:
            raise ConfigError(f"{where}: unknown key {key!r}; expected any of {', '.join(keys)}")
    out: dict[str, Any] = {}
    for key in ("log", "plant", "current_timing"):
        if key in doc:
            if not isinstance(doc[key], str) or not doc[key]:
                raise ConfigError(f"{where}.{key}: expected a non-empty string, found {doc[key]!r}")
            out[key] = doc[key]
    if "steps" in doc:
        out["steps"] = check_steps(doc["steps"], f"{where}.steps")
    for key in ("columns", "units"):
        if key in doc:
            out[key] = _string_map(doc[key], f"{where}.{key}")
    try:  # the one place a jobs file's join and resample texts are parsed
        out.update(_join_and_resample(doc))
    except ConfigError as exc:
        raise ConfigError(f"{where}.{str(exc).removeprefix('--')}") from None
    for step in STEPS:
        if step in doc:
            out[step] = _step_table(doc[step], step, f"{where}.{step}")
    return out


def _build(name: str, settings: Mapping[str, Any], where: str) -> Job:
    """A Job from merged settings (defaults already applied)."""
    timing = settings.get("current_timing")
    try:
        act = IdentifyOptions("actuator", current_timing=timing, **settings.get("identify-actuator", {}))
        chain = IdentifyOptions("chain", current_timing=timing, **settings.get("identify-chain", {}))
        est = EstimateOptions(current_timing=timing, **settings.get("estimate", {}))
    except ConfigError as exc:
        raise ConfigError(f"{where}: {exc}") from None
    if "plant" not in settings:
        raise ConfigError(f"{where}: no plant (give plant = \"...\" in the jobs file, or --plant)")
    return Job(name=name, log=settings["log"], plant=settings["plant"],
               steps=settings.get("steps", ("estimate",)), identify_actuator=act,
               identify_chain=chain, estimate=est, columns=settings.get("columns"),
               units=settings.get("units"), join=settings.get("join"),
               resample=settings.get("resample"))


def _merge(*layers: Mapping[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for layer in layers:
        for key, value in layer.items():
            if key in STEPS:
                out[key] = {**out.get(key, {}), **value}
            else:
                out[key] = value
    return out


def _resolve(path: str, base: Path, is_plant: bool) -> str:
    """A path from the jobs file, relative to its folder (a preset name stays a name)."""
    p = Path(path)
    if p.is_absolute():
        return str(p)
    candidate = base / p
    if is_plant and not candidate.exists() and path in PRESETS:
        return path
    return str(candidate)


def read_jobs(path: str | os.PathLike[str], *, defaults: Mapping[str, Any] | None = None
              ) -> list[Job]:
    """Read a jobs file.

    Parameters
    ----------
    path : path
        The jobs TOML.
    defaults : mapping, optional
        Settings from the command line (``plant``, ``steps``, ``current_timing``,
        ``columns``, ``units`` and step-option tables), below the file's own.

    Returns
    -------
    list of Job

    Raises
    ------
    ConfigError
        Unreadable file, TOML syntax, an unknown key, a value of the wrong type, a job
        name that is not a plain file name, no jobs.
    """
    src = str(path)
    doc = read_toml(path)
    base = Path(path).parent
    top = _layer({k: v for k, v in doc.items()}, _TOP_KEYS, src)
    if "plant" in top:
        top["plant"] = _resolve(top["plant"], base, True)
    jobs_doc = doc.get("job")
    if not isinstance(jobs_doc, dict) or not jobs_doc:
        raise ConfigError(f"{src}: no jobs; expected one or more [job.NAME] tables with a log")
    jobs = []
    for name, table in jobs_doc.items():
        where = f"{src}: job {name!r}"
        check_job_name(name, f"{src}, [job.{name}]")
        if not isinstance(table, dict):
            raise ConfigError(f"{where}: expected a table, found {table!r}")
        own = _layer(table, _JOB_KEYS, where)
        if "log" not in own:
            raise ConfigError(f"{where}: missing key 'log' (the log file of the job)")
        own["log"] = _resolve(own["log"], base, False)
        if "join" in own:
            own["join"] = JoinSpec(_resolve(own["join"].path, base, False), own["join"].offset)
        if "plant" in own:
            own["plant"] = _resolve(own["plant"], base, True)
        jobs.append(_build(name, _merge(defaults or {}, top, own), where))
    return jobs


def jobs_from_logs(logs: list[str], settings: Mapping[str, Any]) -> list[Job]:
    """One job per log, named by the log's file stem, all with the same ``settings``.

    Parameters
    ----------
    logs : list of str
        Log paths.
    settings : mapping
        The layered options (see :func:`read_jobs`).

    Returns
    -------
    list of Job

    Raises
    ------
    ConfigError
        Two logs with the same stem, or a stem that is not a plain name.
    """
    jobs: list[Job] = []
    seen: dict[str, str] = {}
    for log in logs:
        name = check_job_name(Path(log).stem, f"{log}")
        if name in seen:
            raise ConfigError(f"{log}: the job name {name!r} is taken by {seen[name]}; rename "
                              "one of the logs or use a jobs file with explicit names")
        seen[name] = log
        jobs.append(_build(name, {**settings, "log": log}, log))
    return jobs


class HashInterrupted(Exception):
    """:func:`job_hash` stopped between two blocks of a file because ``should_stop`` said so."""


#: Bytes hashed between two looks at ``should_stop``.
HASH_BLOCK = 1 << 20


def _file_digest(path: str, should_stop: Callable[[], bool] | None) -> str:
    h = hashlib.sha256()
    check_regular_file(Path(path), path, "a file")  # a FIFO or /dev/zero would never end
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(HASH_BLOCK), b""):
            h.update(block)
            if should_stop is not None and should_stop():
                raise HashInterrupted(path)
    return h.hexdigest()


def job_hash(job: Job, *, should_stop: Callable[[], bool] | None = None) -> str:
    """SHA-256 over the job's inputs: the log's bytes, the plant (file bytes, or the
    preset's values), the steps and options, and the flexsense version. Files are read in
    blocks of :data:`HASH_BLOCK` bytes, so memory stays flat on a day-long log.

    Parameters
    ----------
    job : Job
    should_stop : callable, optional
        Asked between blocks; when it returns True, hashing stops.

    Returns
    -------
    str
        Hex digest.

    Raises
    ------
    OSError
        When the log or plant file cannot be read (the caller records the job as failed).
    HashInterrupted
        When ``should_stop`` returned True (a SIGINT/SIGTERM during a long hash).
    """
    h = hashlib.sha256(b"flexsense-batch-job/1\n")
    h.update(__version__.encode())
    h.update(_file_digest(job.log, should_stop).encode())
    if job.join is not None:
        h.update(_file_digest(job.join.path, should_stop).encode())
    if Path(job.plant).exists() or job.plant not in PRESETS:
        h.update(_file_digest(job.plant, should_stop).encode())
    else:
        h.update(plant_to_toml(PRESETS[job.plant]).encode())
    h.update(json.dumps(job.options(), sort_keys=True).encode())
    return h.hexdigest()


def run_job(job: Job) -> JobOutcome:
    """Run one job's steps; never raises for a job's own failure (it is in the outcome).

    Runs in a worker process (or a Dask worker): it reads the job's inputs and returns
    everything it produced; the caller writes the outputs.

    Parameters
    ----------
    job : Job

    Returns
    -------
    JobOutcome
    """
    t0 = time.perf_counter()
    try:
        plant = load_plant(job.plant)
        log = read_log(job.log, columns=job.columns, units=job.units,
                       truth="estimate" in job.steps, join=job.join, resample=job.resample)
        check_drive_rate(log.fs, job.log)
        log = windowed(log, job.window)
        result: dict[str, Any] = {}
        texts: dict[str, str] = {}
        for step in job.steps:
            if step == "estimate":
                est = estimate_log(plant, log, job.estimate, plant_name=job.plant)
                texts["estimate.csv"] = format_table(est.columns)
                result[step] = dict(est.summary)
            else:
                options = job.identify_actuator if step == "identify-actuator" else job.identify_chain
                ident = identify_log(plant, log, options, plant_name=job.plant)
                plant = ident.plant
                doc = ident.to_dict()
                doc["solver"].pop("solve_time")  # a timing, not a result (see JobOutcome)
                result[step] = doc
        if any(s.startswith("identify") for s in job.steps):
            texts["plant.toml"] = plant_to_toml(plant)
        return JobOutcome(job.name, True, result, texts,
                          seconds=time.perf_counter() - t0)
    except FlexsenseError as exc:
        return JobOutcome(job.name, False, error_class=type(exc).__name__, message=str(exc),
                          seconds=time.perf_counter() - t0)
    except Exception as exc:  # a bug in flexsense: record it with where it happened
        where = traceback.extract_tb(exc.__traceback__)[-1]
        return JobOutcome(job.name, False, error_class=f"internal {type(exc).__name__}",
                          message=f"{exc} (at {Path(where.filename).name}:{where.lineno}; "
                          "a bug in flexsense, please report it)",
                          seconds=time.perf_counter() - t0)
