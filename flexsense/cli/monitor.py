"""``flexsense monitor``: the identifications over windows of a long log or over many logs,
each parameter's trend, and the changes in it."""

from __future__ import annotations

import argparse
import math
import re
import signal
from pathlib import Path
from typing import Any

from ..errors import ConfigError, UsageError
from ..io import load_plant
from ..pipeline import STEPS, Job
from ..pipeline.batch import CONNECT_TIMEOUT
from ..pipeline.changes import DEFAULT_BASELINE, DEFAULT_RATE
from ..pipeline.monitor import MonitorResult, monitor_doc, run_monitor
from ..pipeline.options import CHAIN_METHODS
from .batch import jobs_of, settings_of, steps_option, stopped_by_signals
from .common import (
    ProgressBar,
    add_log_options,
    add_plot_option,
    emit_json,
    load_plots,
    positive_float,
    say,
)

_UNITS = {"ms": 1e-3, "s": 1.0, "min": 60.0, "h": 3600.0, "d": 86400.0}


def duration(option: str, text: str) -> float:
    """A duration: seconds, or a number with one of ms, s, min, h, d (``60s``, ``2min``).

    Parameters
    ----------
    option : str
        The option's name, for the message.
    text : str

    Returns
    -------
    float
        [s], positive.

    Raises
    ------
    ConfigError
        Not a positive duration.
    """
    match = re.fullmatch(r"\s*([0-9.eE+-]+)\s*(ms|s|min|h|d)?\s*", text)
    try:
        value = float(match.group(1)) * _UNITS[match.group(2) or "s"] if match else math.nan
    except ValueError:
        value = math.nan
    if not (value > 0 and math.isfinite(value)):
        raise ConfigError(f"--{option}: expected a positive duration (60, 60s, 2min, 1h), "
                          f"found {text!r}")
    return value


def configure(p: argparse.ArgumentParser) -> None:
    """The ``monitor`` command's arguments (its parser is made by :mod:`.main`)."""
    p.description = (
        "Identify the rig over windows of a long log (--window, --step) or over many logs "
        "(a list, a glob, or a jobs file), and watch each parameter's series for changes: a "
        "two-sided CUSUM of the values standardised by their intervals, set for --rate false "
        "alarms per window. Windows whose identification fails or warns are recorded and "
        "not used. Writes into --out the windows' results (as flexsense batch does), "
        "monitor.csv, monitor.parquet and monitor.json.")
    p.add_argument("logs", nargs="*", metavar="LOG", help="logs, quoted globs or folders (a "
                   "folder: its logs in name order), in time order")
    p.add_argument("--jobs", metavar="JOBS.toml", help="a jobs file instead of a list of logs")
    p.add_argument("--plant", metavar="P", help="plant TOML file or preset name")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder")
    p.add_argument("--window", default=None, metavar="DURATION",
                   help="cut each log into windows this long (60, 60s, 2min, 1h)")
    p.add_argument("--step", default=None, metavar="DURATION",
                   help="between the windows' starts (default --window)")
    p.add_argument("--steps", type=_steps, default=None, metavar="STEP[,STEP...]",
                   help="the identifications: identify-actuator, identify-chain (default: the "
                   "chain's for a plant with a chain, else the actuator's)")
    p.add_argument("--chain-method", choices=CHAIN_METHODS, default=None,
                   help="identify-chain: the method")
    p.add_argument("--per-spring", action="store_true",
                   help="identify-chain, model method: one value per spring")
    p.add_argument("--free", default=None, metavar="NAME,...",
                   help="identify-chain, model method: the parameters estimated")
    p.add_argument("--current-timing", choices=("held", "sampled"), default=argparse.SUPPRESS,
                   help="the current as logged: held over each sample (a drive's command) or "
                   "sampled (a sensor's reading)")
    p.add_argument("--rate", type=positive_float("rate"), default=DEFAULT_RATE,
                   metavar="R", help=f"false alarms per window (of each parameter's series) the detector is set for "
                   f"(default {DEFAULT_RATE:g})")
    p.add_argument("--baseline", type=int, default=DEFAULT_BASELINE, metavar="N",
                   help=f"usable windows that set each reference (default {DEFAULT_BASELINE})")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="local worker processes (default: the number of cores)")
    p.add_argument("--scheduler", metavar="ADDR",
                   help="run on a Dask cluster at ADDR (tcp://host:8786; the 'dask' extra)")
    p.add_argument("--connect-timeout", type=positive_float("connect-timeout"),
                   default=CONNECT_TIMEOUT, metavar="SECONDS",
                   help=f"how long to wait for the Dask scheduler (default {CONNECT_TIMEOUT:g})")
    add_log_options(p)
    add_plot_option(p, "each parameter's trend with its intervals and the alarms")
    p.add_argument("--quiet", action="store_true", help="no progress bar or messages")
    p.add_argument("--json", action="store_true", help="print monitor.json on stdout")
    p.set_defaults(run=run)


_IDENTIFY = tuple(s for s in STEPS if s.startswith("identify"))


def _steps(text: str) -> list[str]:
    steps = [s.strip() for s in text.split(",")]
    bad = [s for s in steps if s not in _IDENTIFY]
    if bad:
        raise argparse.ArgumentTypeError(f"unknown step {bad[0]!r}; expected any of "
                                          f"{', '.join(_IDENTIFY)}")
    return steps_option(text)


def _settings(args: argparse.Namespace) -> dict[str, Any]:
    """The batch settings of the command line, with the monitor's identification steps."""
    settings = settings_of(args)
    steps = args.steps
    if steps is None:
        has_chain = bool(args.plant) and load_plant(args.plant).chain is not None
        steps = ["identify-chain" if has_chain else "identify-actuator"]
    settings["steps"] = steps
    chain = {k: v for k, v in (("method", args.chain_method),
                               ("per_spring", args.per_spring or None),
                               ("free", args.free)) if v is not None}
    if chain:
        settings["identify-chain"] = chain
    return settings


def _checked(jobs: list[Job]) -> list[Job]:
    """``jobs``, each of which must identify something."""
    for job in jobs:
        if not any(s.startswith("identify") for s in job.steps):
            raise ConfigError(f"job {job.name}: steps {', '.join(job.steps)} identify "
                              f"nothing; a monitor needs identify-actuator or identify-chain")
    return jobs


def run(args: argparse.Namespace) -> int:
    if args.step is not None and args.window is None:
        raise UsageError("--step: give --window too")
    window = None if args.window is None else duration("window", args.window)
    step = None if args.step is None else duration("step", args.step)
    plots = load_plots(args.plot)
    jobs = _checked(jobs_of(args, _settings(args)))
    progress = ProgressBar(None if window else len(jobs), "window", args.quiet)
    with stopped_by_signals() as caught:
        try:
            result = run_monitor(jobs, args.out, window=window, step=step, rate=args.rate,
                                 baseline=args.baseline,
                                 workers=args.workers, scheduler=args.scheduler,
                                 timeout=args.connect_timeout,
                                 on_record=lambda rec: progress.update(f"{rec.name}: "
                                                                       f"{rec.status}"),
                                 should_stop=lambda: bool(caught),
                                 inputs=[args.jobs] if args.jobs else [])
        finally:
            progress.close()
    if caught:
        say(f"flexsense monitor: stopped by {signal.Signals(caught[0]).name}; run the same "
            f"command again to resume")
        return 128 + caught[0]
    if plots is not None:
        plots.plot_trends(args.plot, *_trends(result))
    if args.json:
        emit_json("monitor", {k: v for k, v in monitor_doc(result).items()
                              if k not in ("schema_version", "kind")})
    if not args.quiet:
        _report(result, Path(args.out))
    return 0


def _trends(result: MonitorResult) -> tuple[dict[str, Any], list[tuple[int, str]]]:
    """The plot's series, each parameter's (values, standard errors, usable), and the
    alarms as (window, parameter)."""
    series = {name: ([w.values.get(name, math.nan) for w in result.windows],
                     [w.stderrs.get(name, math.nan) for w in result.windows],
                     [w.status == "ok" for w in result.windows])
              for name in result.parameters}
    return series, [(a.window, a.parameter) for a in result.alarms]


def _report(result: MonitorResult, out: Path) -> None:
    """The alarms and the windows not used, one line each, and where the table is."""
    names = [w.name for w in result.windows]
    for a in result.alarms:
        say(f"alarm: {a.parameter} {a.direction} at {names[a.window]} (since {names[a.start]}): "
            f"{a.before:.4g} -> {a.after:.4g} ({100 * a.relative:+.1f} %, {a.sigmas:.1f} "
            f"standard errors){'; ' + a.context if a.context else ''}")
    for w in result.windows:
        if w.status != "ok":
            say(f"window {w.name}: {w.status}, not used: {w.reasons[0] if w.reasons else ''}")
    counts = ", ".join(f"{n} {status}" for status, n in result.counts().items())
    say(f"monitor: {len(result.windows)} windows ({counts}), {len(result.alarms)} alarms at "
        f"{result.rate:g} false alarms per window; table in {out / 'monitor.csv'}")
