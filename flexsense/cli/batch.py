"""``flexsense batch``: many logs, one command, on local workers or a Dask cluster."""

from __future__ import annotations

import argparse
import contextlib
import glob
import signal
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from ..errors import ConfigError, UsageError
from ..io.bench_files import BENCH_FORMATS
from ..pipeline import (
    STEP_OPTIONS,
    STEPS,
    Job,
    jobs_from_logs,
    read_jobs,
    run_batch,
    summary_doc,
)
from ..pipeline.batch import CONNECT_TIMEOUT
from ..pipeline.jobs import check_steps
from ..pipeline.options import CHAIN_METHODS
from .common import ProgressBar, add_log_options, emit_json, positive_float, say
from .estimate import add_estimate_options

_ESTIMATE_FIELDS = tuple(STEP_OPTIONS["estimate"])  # the jobs file's [estimate] options


def configure(p: argparse.ArgumentParser) -> None:
    """The ``batch`` command's arguments (its parser is made by :mod:`.main`)."""
    p.description = ("Run jobs over many logs: a jobs TOML (one [job.NAME] table per job) or a "
        "list/glob of logs with one plant. Each job's result is written atomically into --out "
        "(NAME.json last, NAME.estimate.csv, NAME.plant.toml), with summary.csv and "
        "summary.json. Re-running the same command reuses jobs whose inputs are unchanged. "
        "Exit 5 when any job failed; SIGINT/SIGTERM/SIGHUP stop cleanly (exit 130/143/129) and the "
        "next run resumes.")
    p.add_argument("logs", nargs="*", metavar="LOG.csv", help="logs, quoted globs or folders "
                   "(a folder: its logs in name order)")
    p.add_argument("--jobs", metavar="JOBS.toml", help="a jobs file instead of a list of logs")
    p.add_argument("--plant", metavar="P", help="plant TOML file or preset name (with --jobs: "
                   "the default for jobs that name none)")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="local worker processes (default: the number of cores)")
    p.add_argument("--scheduler", metavar="ADDR",
                   help="run on a Dask cluster at ADDR (tcp://host:8786; the 'dask' extra); "
                   "the log and plant paths are sent as absolute paths")
    p.add_argument("--connect-timeout", type=positive_float("connect-timeout"),
                   default=CONNECT_TIMEOUT, metavar="SECONDS",
                   help=f"how long to wait for the Dask scheduler (default {CONNECT_TIMEOUT:g})")
    p.add_argument("--steps", type=steps_option, default=argparse.SUPPRESS,
                   metavar="STEP[,STEP...]", help=f"steps of every job: {', '.join(STEPS)} "
                   "(default estimate)")
    add_estimate_options(p, defaults=False)
    p.add_argument("--chain-method", choices=CHAIN_METHODS,
                   default=argparse.SUPPRESS, help="identify-chain step: the method")
    add_log_options(p)
    p.add_argument("--quiet", action="store_true", help="no progress bar or messages")
    p.add_argument("--json", action="store_true", help="print the summary as JSON on stdout")
    p.set_defaults(run=run)


def steps_option(text: str) -> list[str]:
    """``--steps``: names of the jobs' steps, each once, in their order (argparse's type;
    the jobs file's rule, :func:`flexsense.pipeline.jobs.check_steps`)."""
    try:
        return list(check_steps([s.strip() for s in text.split(",")], "steps"))
    except ConfigError as exc:
        raise argparse.ArgumentTypeError(str(exc).removeprefix("steps: ")) from None


def settings_of(args: argparse.Namespace) -> dict[str, Any]:
    """Settings given on the command line (below the jobs file's).

    Parameters
    ----------
    args : argparse.Namespace

    Returns
    -------
    dict
    """
    out: dict[str, Any] = {}
    if args.plant:
        out["plant"] = args.plant
    if hasattr(args, "steps"):
        out["steps"] = args.steps
    if hasattr(args, "current_timing"):
        out["current_timing"] = args.current_timing
    for key in ("columns", "units", "resample"):
        if getattr(args, key) is not None:
            out[key] = getattr(args, key)
    est = {k: getattr(args, k) for k in _ESTIMATE_FIELDS if hasattr(args, k)}
    if est:
        out["estimate"] = est
    if hasattr(args, "chain_method"):
        out["identify-chain"] = {"method": args.chain_method}
    return out


#: The files a folder given as a log stands for (its logs, in name order).
LOG_SUFFIXES = (".csv", ".csv.gz", ".parquet", *BENCH_FORMATS)


def _expand(patterns: list[str]) -> list[str]:
    """The logs of the command line: globs expanded, a folder's logs in name order."""
    logs: list[str] = []
    for pat in patterns:
        if Path(pat).is_dir():
            found = sorted(str(p) for p in Path(pat).iterdir() if p.is_file()
                           and p.name.lower().endswith(LOG_SUFFIXES))
            if not found:
                raise ConfigError(f"{pat}: a folder with no log in it (expected files ending "
                                  f"in {', '.join(LOG_SUFFIXES)})")
            logs += found
        elif any(c in pat for c in "*?[") and not Path(pat).exists():
            found = sorted(glob.glob(pat))
            if not found:
                raise ConfigError(f"{pat}: no file matches this pattern")
            logs += found
        else:
            logs.append(pat)
    return logs


def jobs_of(args: argparse.Namespace, settings: dict[str, Any] | None = None) -> list[Job]:
    """The jobs the command line asks for: a jobs file's, or one per log given (with
    ``--plant``), the command's options below the file's.

    Parameters
    ----------
    args : argparse.Namespace
    settings : dict, optional
        The options below the jobs file's (default the command line's, :func:`settings_of`).

    Returns
    -------
    list of Job

    Raises
    ------
    UsageError
        Both or neither of --jobs and logs, --join, or logs without --plant.
    """
    if args.jobs and args.logs:
        raise UsageError("give either --jobs JOBS.toml or a list of logs, not both")
    if args.join is not None:
        raise UsageError("--join: each log has its own second file; give join = "
                          "\"OTHER[:OFFSET_S]\" in the job's table of a jobs file")
    if args.scheduler and args.workers is not None:
        raise UsageError("--workers applies to local workers; with --scheduler the cluster "
                          "decides")
    settings = settings_of(args) if settings is None else settings
    if args.jobs:
        return read_jobs(args.jobs, defaults=settings)
    if args.logs:
        if not args.plant:
            raise UsageError("--plant: required with a list of logs")
        return jobs_from_logs(_expand(args.logs), settings)
    raise UsageError("no jobs: give --jobs JOBS.toml or one or more logs")


@contextlib.contextmanager
def stopped_by_signals() -> Iterator[list[int]]:
    """The signals caught (SIGINT, SIGTERM, SIGHUP) while the block runs, in a list the
    block polls: a run stops at its next poll, never in the middle of a write."""
    caught: list[int] = []

    def on_signal(signum: int, frame: object) -> None:
        caught.append(signum)

    stops = [signal.SIGINT, signal.SIGTERM, *([signal.SIGHUP] if hasattr(signal, "SIGHUP") else [])]
    previous = {s: signal.signal(s, on_signal) for s in stops}
    try:
        yield caught
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)


def run(args: argparse.Namespace) -> int:
    jobs = jobs_of(args)
    progress = ProgressBar(len(jobs), "job", args.quiet)
    with stopped_by_signals() as caught:
        try:
            report = run_batch(jobs, args.out, workers=args.workers, scheduler=args.scheduler,
                               timeout=args.connect_timeout,
                               on_record=lambda rec: progress.update(f"{rec.name}: {rec.status}"),
                               should_stop=lambda: bool(caught),
                               inputs=[args.jobs] if args.jobs else [])
        finally:
            progress.close()
    if args.json:
        emit_json("batch", {k: v for k, v in summary_doc(report).items()
                            if k not in ("schema_version", "kind")})
    if not args.quiet:
        for part in report.stale_parts:
            say(f"removed {part}: left by an interrupted run")
        for rec in report.records:
            if rec.status == "failed":
                say(f"job {rec.name}: {rec.error_class}: {rec.message}")
        counts = ", ".join(f"{report.count(s)} {s}" for s in ("ok", "reused", "failed", "not-run"))
        say(f"batch ({report.backend}): {counts}; summary in {Path(args.out) / 'summary.csv'}")
    if caught:
        say(f"flexsense batch: stopped by {signal.Signals(caught[0]).name}; run the same "
            f"command again to resume")
        return 128 + caught[0]
    return 5 if report.n_failed else 0
