"""``flexsense report``: one self-contained HTML page for results a person reads in a
browser."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..io import atomic_write_text
from ..io.atomic import check_destination
from ..io.guard import refuse_outputs_on_inputs
from ..report import build_report
from .common import say


def configure(p: argparse.ArgumentParser) -> None:
    """The ``report`` command's arguments (its parser is made by :mod:`.main`)."""
    p.description = (
        "Write one HTML page (inline SVG figures; nothing fetched to view it) for results: a "
        "monitor or batch folder, JSON that flexsense wrote (identify/estimate --json, a "
        "batch job's NAME.json, monitor.json, summary.json) or an estimate's table. Shows "
        "the parameters with their intervals and the plant file, every check with its "
        "status and what to do, the measured frequency response with its coherence and the "
        "model over it, the estimated torque with its band and the truth, the trends and "
        "the alarms.")
    p.add_argument("results", nargs="+", metavar="RESULT", help="folders and files")
    p.add_argument("--out", required=True, metavar="REPORT.html", help="the page to write")
    p.add_argument("--log", metavar="LOG", default=None,
                   help="the log of an identification or estimate given as a file (its "
                   "frequency response, its truth)")
    p.add_argument("--plant", metavar="P.toml", default=None,
                   help="the identified plant file of an identification given as a file")
    p.add_argument("--title", default="flexsense report", help="the page's title")
    p.set_defaults(run=run)


def _read(args: argparse.Namespace) -> list[str]:
    """Every file the report may read (a folder's files included)."""
    found = [str(p) for r in args.results for p in
             (sorted(Path(r).iterdir()) if Path(r).is_dir() else [Path(r)])]
    return found + [p for p in (args.log, args.plant) if p]


def run(args: argparse.Namespace) -> int:
    check_destination(args.out)
    refuse_outputs_on_inputs({"--out": args.out}, _read(args))
    html = build_report(args.results, log=args.log, plant=args.plant, title=args.title)
    atomic_write_text(args.out, html)
    say(f"wrote {args.out}: {len(html) // 1024} KiB, {html.count('<svg')} figures")
    return 0
