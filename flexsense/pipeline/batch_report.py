"""What a batch run reports: a record per job, the run's report, and the summary files
(``summary.json``, ``summary.csv``) that :func:`.batch.run_batch` writes into its folder.
"""

from __future__ import annotations

import csv
import io
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..io import atomic_write_text
from ..records import Record, json_document

__all__ = ["JobRecord", "BatchReport", "summary_doc", "write_summary", "SCHEMA_VERSION"]

SCHEMA_VERSION = 1
_SUMMARY_FIELDS = ("name", "status", "log", "plant", "steps", "seconds", "error_class", "message")


@dataclass(frozen=True)
class JobRecord(Record):
    """One line of the summary.

    Attributes
    ----------
    name, log, plant : str
    steps : tuple of str
    status : {"ok", "reused", "failed", "not-run"}
    seconds : float or None
        Wall time of the job where it ran [s] (None when not run now).
    error_class, message : str or None
        Why it failed.
    figures : mapping of str to float or None
        Headline numbers of the result (identified parameters, NRMSE), flattened as
        ``step.name`` for the summary CSV.
    """

    name: str
    log: str
    plant: str
    steps: tuple[str, ...]
    status: str
    seconds: float | None = None
    error_class: str | None = None
    message: str | None = None
    figures: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class BatchReport(Record):
    """All jobs' records, in the order given, and whether the run was stopped.

    Attributes
    ----------
    records : tuple of JobRecord
    interrupted : bool
        The run was stopped (SIGINT/SIGTERM) before every job ran.
    backend : str
        Where the jobs ran (``local (2 workers)``, ``dask (tcp://…)``, ``none``).
    stale_parts : tuple of str
        Temporary files that an interrupted earlier run had left in the folder, removed at
        the start.
    """

    records: tuple[JobRecord, ...]
    interrupted: bool
    backend: str
    stale_parts: tuple[str, ...] = ()

    def count(self, status: str) -> int:
        """The number of jobs with ``status``.

        Parameters
        ----------
        status : {"ok", "reused", "failed", "not-run"}

        Returns
        -------
        int
        """
        return sum(r.status == status for r in self.records)

    @property
    def n_failed(self) -> int:
        return self.count("failed")


def summary_doc(report: BatchReport) -> dict[str, Any]:
    """The ``summary.json`` object (also ``batch --json``).

    Parameters
    ----------
    report : BatchReport

    Returns
    -------
    dict
    """
    counts = {s: report.count(s) for s in ("ok", "reused", "failed", "not-run")}
    return {"schema_version": SCHEMA_VERSION, "kind": "batch", "backend": report.backend,
            "interrupted": report.interrupted, "counts": counts,
            "jobs": [{"name": r.name, "status": r.status, "log": r.log, "plant": r.plant,
                      "steps": list(r.steps), "seconds": r.seconds, "error_class": r.error_class,
                      "message": r.message, "figures": dict(r.figures)} for r in report.records]}


def write_summary(folder: Path, report: BatchReport) -> None:
    """``summary.json`` and ``summary.csv`` (one row per job, figures as extra columns).

    Parameters
    ----------
    folder : Path
        The output folder.
    report : BatchReport

    Raises
    ------
    DataError
        The folder cannot be written.
    """
    doc = summary_doc(report)
    text = json_document(doc)
    figure_names: list[str] = []
    for r in report.records:
        figure_names += [k for k in r.figures if k not in figure_names]
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(list(_SUMMARY_FIELDS) + figure_names)
    for r in report.records:
        row = [r.name, r.status, r.log, r.plant, " ".join(r.steps),
               "" if r.seconds is None else f"{r.seconds:.3f}", r.error_class or "", r.message or ""]
        for k in figure_names:
            v = r.figures.get(k)
            row.append("" if v is None else (" ".join(map(repr, v)) if isinstance(v, list) else repr(v)))
        w.writerow(row)
    csv_text = buf.getvalue()
    atomic_write_text(folder / "summary.csv", csv_text)
    atomic_write_text(folder / "summary.json", text)
