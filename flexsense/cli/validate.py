"""``flexsense validate``: check a log against the contract and describe it."""

from __future__ import annotations

import argparse

from ..io import read_log, sampling_report
from .common import add_log_options, emit_json


def configure(p: argparse.ArgumentParser) -> None:
    """The ``validate`` command's arguments (its parser is made by :mod:`.main`)."""
    p.description = ("Check a CSV log against the log contract and print its "
                       "sampling rate, duration, columns and jitter; exit 3 on a problem.")
    p.add_argument("log", metavar="LOG.csv")
    add_log_options(p)
    p.add_argument("--json", action="store_true", help="print the report as JSON on stdout")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    log = read_log(args.log, columns=args.columns, units=args.units)
    rep = sampling_report(log.time, source=log.source)
    canon = {"time", "current", "position", "velocity"}
    mapped = set((args.columns or {}).values())
    truth = [c for c in log.columns if c.startswith("true_")]
    ignored = [c for c in log.columns if c not in canon | mapped and not c.startswith("true_")]
    notes = []
    if log.velocity is None:
        notes.append("no velocity column: estimators derive velocity from position")
    if ignored:
        notes.append(f"ignored columns: {', '.join(ignored)}")
    body = {"file": args.log, "n_samples": rep.n_samples, "fs": rep.fs, "duration": rep.duration,
            "jitter_percent": 100 * rep.jitter, "worst_jitter_row": rep.worst_row,
            "columns": list(log.columns), "velocity": log.velocity is not None,
            "truth_columns": truth, "ignored_columns": ignored, "notes": notes, "ok": True}
    if args.json:
        emit_json("validate", body)
    else:
        print(f"{args.log}: ok")
        print(f"  samples     {rep.n_samples}")
        print(f"  sampling    {rep.fs:.6g} Hz (duration {rep.duration:.6g} s)")
        print(f"  jitter      {100 * rep.jitter:.3g} % (worst at row {rep.worst_row})")
        print(f"  columns     {', '.join(log.columns)}")
        print(f"  truth       {', '.join(truth) if truth else 'none'}")
        for note in notes:
            print(f"  note        {note}")
    return 0
