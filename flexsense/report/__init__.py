"""A report a person reads in a browser: one self-contained HTML page for an
identification, an estimate, a batch folder or a monitor run (``flexsense report``).

The page holds everything it shows: inline style, figures as inline SVG
(:mod:`.svg`), no script, font or image fetched. Each input is recognised by what it is: a
folder with ``monitor.json`` (a monitor run) or ``summary.json`` (a batch run), a JSON
file that flexsense wrote (``identify --json``, ``estimate --json``, a batch job's
``NAME.json``, ``monitor.json``, ``summary.json``), or an estimate's table.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import DataError
from ..io import load_plant, read_log
from ..io.tables import read_columns
from ..version import __version__
from .page import page, section
from .sections import (
    batch_overview,
    bode_section,
    estimate_section,
    identification_section,
    monitor_section,
    plant_section,
)

__all__ = ["build_report", "REPORT_KINDS"]

#: The JSON kinds a report reads.
REPORT_KINDS = ("actuator", "chain", "estimate", "batch-job", "batch", "monitor")
#: The batch jobs a report details; the rest are in the overview table.
MAX_JOBS = 50


def _json(path: Path) -> dict[str, Any]:
    """A flexsense JSON result, or a DataError naming the file and what it is not."""
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise DataError(f"{path}: cannot be read ({exc.strerror})") from None
    except json.JSONDecodeError as exc:
        raise DataError(f"{path}: expected a flexsense JSON result, found text that is not "
                        f"JSON ({exc.msg} at line {exc.lineno})") from None
    except UnicodeDecodeError:
        raise DataError(f"{path}: expected a flexsense JSON result, found bytes that are not "
                        f"UTF-8 text") from None
    kind = doc.get("kind") if isinstance(doc, dict) else None
    if kind not in REPORT_KINDS or "schema_version" not in doc:
        raise DataError(f"{path}: expected a flexsense result (kind one of "
                        f"{', '.join(REPORT_KINDS)}), found "
                        f"{'kind ' + repr(kind) if isinstance(doc, dict) else type(doc).__name__}")
    return dict(doc)


def _estimate_table(path: Path) -> dict[str, np.ndarray]:
    """An estimate's table (time, tau_ext, its band)."""
    _, columns = read_columns(path, {"time": "time", "tau_ext": "tau_ext"},
                              lambda name: name in ("time", "tau_ext", "tau_ext_lo",
                                                    "tau_ext_hi"))
    return columns


def _truth(log_path: str | None, options: Mapping[str, Any], n: int) -> np.ndarray | None:
    """The log's true external torque, if it has one of the estimate's length: its
    ``true_tau_ext_*`` column that is not all zero (the last mass's where several are)."""
    if not log_path or not Path(log_path).is_file():
        return None
    log = read_log(log_path, columns=options.get("columns") or None,
                   units=options.get("units") or None, truth=True)
    names = [k for k in sorted(log.truth) if k.startswith("true_tau_ext")
             and np.any(log.truth[k] != 0) and log.truth[k].shape[0] == n]
    return np.asarray(log.truth[names[-1]], dtype=float) if names else None


def _job_sections(folder: Path, doc: Mapping[str, Any]) -> list[str]:
    """A batch job's results: each identification with its plant file and frequency
    response, and its estimate with its torque."""
    name, options = str(doc.get("name")), doc.get("options") or {}
    out = []
    for step, result in (doc.get("result") or {}).items():
        title = f"{name}: {step}"
        if step == "estimate":
            table = folder / f"{name}.estimate.csv"
            if table.is_file():
                columns = _estimate_table(table)
                out.append(estimate_section(title, result, columns,
                                            _truth(doc.get("log"), options, columns["time"].size)))
            continue
        extra = []
        plant_file = folder / f"{name}.plant.toml"
        if plant_file.is_file():
            extra.append(plant_section(plant_file.read_text(encoding="utf-8")))
            log_path = doc.get("log")
            if log_path and Path(log_path).is_file():
                log = read_log(log_path, columns=options.get("columns") or None,
                               units=options.get("units") or None)
                if log.has_motor_encoder:
                    extra.append(bode_section(log, load_plant(str(plant_file))))
        out.append(identification_section(title, result, *extra))
    return out


def _folder(path: Path) -> list[str]:
    """A monitor run's or a batch run's sections."""
    if (path / "monitor.json").is_file():
        return [monitor_section(_json(path / "monitor.json"))]
    if not (path / "summary.json").is_file():
        raise DataError(f"{path}: expected a flexsense results folder (with monitor.json or "
                        f"summary.json), found neither")
    summary = _json(path / "summary.json")
    parts = [batch_overview(summary)]
    jobs = [j for j in summary.get("jobs", []) if j.get("status") in ("ok", "reused")]
    for job in jobs[:MAX_JOBS]:
        job_file = path / f"{job.get('name')}.json"
        if job_file.is_file():
            parts += _job_sections(path, _json(job_file))
    if len(jobs) > MAX_JOBS:
        parts.append(f"<p>{len(jobs) - MAX_JOBS} more jobs: in summary.csv.</p>")
    return parts


def _file(path: Path, log: str | None, plant: str | None) -> list[str]:
    """A JSON result's sections, or an estimate table's."""
    if path.suffix.lower() != ".json":
        columns = _estimate_table(path)
        return [estimate_section(f"Estimate: {path.name}", {}, columns,
                                 _truth(log, {}, columns["time"].size))]
    doc = _json(path)
    kind = doc["kind"]
    if kind == "monitor":
        return [monitor_section(doc)]
    if kind == "batch":
        return [batch_overview(doc)]
    if kind == "batch-job":
        return _job_sections(path.parent, doc)
    if kind == "estimate":
        table = Path(str(doc.get("out", "")))
        if not table.is_file():
            raise DataError(f"{path}: its estimate table {table} is not there; give the table "
                            f"itself")
        columns = _estimate_table(table)
        return [estimate_section(f"Estimate: {table.name}", doc, columns,
                                 _truth(log, {}, columns["time"].size))]
    extra = [plant_section(Path(plant).read_text(encoding="utf-8"))] if plant else []
    if log and plant:
        found = read_log(log)
        if found.has_motor_encoder:
            extra.append(bode_section(found, load_plant(plant)))
    return [identification_section(f"{kind.capitalize()} identification: {path.name}", doc,
                                    *extra)]


def build_report(inputs: Sequence[str | os.PathLike[str]], *, log: str | None = None,
                 plant: str | None = None, title: str = "flexsense report") -> str:
    """The report page of ``inputs`` (module notes).

    Parameters
    ----------
    inputs : sequence of path
        Results folders, JSON results and estimate tables.
    log : str, optional
        The log of an identification or estimate given as a file (for its frequency
        response, or its truth).
    plant : str, optional
        The identified plant file of an identification given as a file.
    title : str, optional

    Returns
    -------
    str
        The HTML document.

    Raises
    ------
    DataError
        An input that does not exist or is not a flexsense result, naming it.
    """
    body: list[str] = []
    for item in inputs:
        path = Path(item)
        if not path.exists():
            raise DataError(f"{path}: no such file or folder")
        parts = _folder(path) if path.is_dir() else _file(path, log, plant)
        body.append(section(str(path), *parts, level=2) if len(inputs) > 1 else "".join(parts))
    return page(title, body, f"made by flexsense {__version__}")
