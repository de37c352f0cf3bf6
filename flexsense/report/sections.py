"""What a report page shows for each kind of result: an identification's parameters with
their intervals, its checks and what to do, the measured frequency response with the
model over it; an estimate's figures, checks and torque with its band and truth; a batch
run's or a monitor run's overview, trends and alarms."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from html import escape
from typing import Any

import numpy as np

from ..ident.agreement import friction_current
from ..ident.frf import PEAK_COHERENCE, frequency_response, model_response
from ..io import Log
from ..plant import Plant
from ..records import Finding
from .page import fmt, section, status_cell, table
from .svg import Axis, Band, Chart, Line, Points, chart_svg

__all__ = ["identification_section", "estimate_section", "bode_section", "monitor_section",
           "batch_overview", "plant_section", "parameters_table", "checks_table"]


def _pairs(value: Any) -> list[tuple[float, float] | None]:
    """An interval entry as a list of (lo, hi): one pair, or one per element."""
    if isinstance(value, (list, tuple)) and len(value) == 2 and all(
            isinstance(v, (int, float)) for v in value):
        return [(float(value[0]), float(value[1]))]
    if isinstance(value, (list, tuple)):
        return [p if p is None else (float(p[0]), float(p[1])) for p in value]
    return [None]


def parameters_table(doc: Mapping[str, Any]) -> str:
    """Each identified parameter (a tuple's elements one per row), its standard error and
    95 % interval.

    Parameters
    ----------
    doc : mapping
        An identification's JSON object.

    Returns
    -------
    str
    """
    rows = []
    intervals = doc.get("interval95") or {}
    stderrs = doc.get("stderr") or {}
    for name, value in (doc.get("parameters") or {}).items():
        values = value if isinstance(value, (list, tuple)) else [value]
        errs = stderrs.get(name)
        errs = errs if isinstance(errs, (list, tuple)) else [errs] * len(values)
        pairs = _pairs(intervals.get(name))
        pairs = pairs if len(pairs) == len(values) else pairs[:1] * len(values)
        for i, v in enumerate(values):
            label = f"{name}[{i + 1}]" if len(values) > 1 else name
            lo_hi = pairs[i]
            rows.append([label, v, errs[i] if i < len(errs) else None,
                         "—" if lo_hi is None else f"{fmt(lo_hi[0])} … {fmt(lo_hi[1])}"])
    return table(["parameter", "value", "standard error", "95 % interval"], rows)


def checks_table(checks: Sequence[Mapping[str, Any]]) -> str:
    """Every check: its status, value against its limit, and what it says to do.

    Parameters
    ----------
    checks : sequence of mapping
        The ``diagnostics.checks`` of an identification's JSON object.

    Returns
    -------
    str
    """
    rows = [[c.get("name", ""), status_cell(str(c.get("status", ""))), c.get("value"),
             c.get("limit"), c.get("message") or ""] for c in checks]
    return table(["check", "status", "value", "limit", "what it found / what to do"], rows,
                 raw=(1,))


def identification_section(title: str, doc: Mapping[str, Any], *extra: str) -> str:
    """An identification (``identify --json``): method, parameters, fit, checks, notes.

    Parameters
    ----------
    title : str
    doc : mapping
        The identification's JSON object.
    *extra : str
        More HTML (the plant file, the frequency response).

    Returns
    -------
    str
    """
    fit = doc.get("fit") or {}
    head = (f"<p>{escape(str(doc.get('kind', '')))} identification, method "
            f"<b>{escape(str(doc.get('method', '')))}</b>; fit {fmt(fit.get('fit_percent'))} %, "
            f"{fmt(fit.get('n_samples'))} samples.</p>")
    checks = (doc.get("diagnostics") or {}).get("checks", [])
    notes = "".join(f"<li>{escape(str(n['message'] if isinstance(n, Mapping) else n))}</li>"
                    for n in doc.get("notes", []))  # {code, message}, or an older file's line
    return section(title, head, parameters_table(doc),
                   section("Checks", checks_table(checks), level=3),
                   section("Notes", f"<ul>{notes}</ul>", level=3) if notes else "", *extra)


def plant_section(text: str) -> str:
    """The plant file, as written.

    Parameters
    ----------
    text : str

    Returns
    -------
    str
    """
    return section("Plant file", f"<pre>{escape(text)}</pre>", level=3)


def bode_section(log: Log, plant: Plant) -> str:
    """The log's measured response from the current to the motor's position with its
    coherence, the plant's response over it.

    Parameters
    ----------
    log : Log
        With a motor encoder.
    plant : Plant

    Returns
    -------
    str
    """
    position = log.motor_position("the report's response")
    seen = log.current - friction_current(plant, position, log.dt)
    frf = frequency_response(seen, position, log.fs, excited_by=log.current)
    keep = _excited_span(frf.frequency, frf.excited)
    w, h, coherence, excited = (frf.frequency[keep], frf.response[keep], frf.coherence[keep],
                                frf.excited[keep])
    f = w / (2 * math.pi)
    model = model_response(plant, w, dt=log.dt)
    good = excited & (coherence > PEAK_COHERENCE)
    mag = Chart(Axis("frequency [Hz]", log=True), Axis("|position / current| [rad/A]", log=True),
                lines=[Line(f, np.where(excited, np.abs(h), np.nan), "measured (excited bins)"),
                       Line(f, np.abs(model), "model", colour="#D55E00")],
                title="Frequency response")
    phase = Chart(Axis("frequency [Hz]", log=True), Axis("phase [deg]"),
                  lines=[Line(f, np.where(excited, np.degrees(np.unwrap(np.angle(h))), np.nan),
                              "measured"),
                         Line(f, np.degrees(np.unwrap(np.angle(model))), "model",
                              colour="#D55E00")])
    coh = Chart(Axis("frequency [Hz]", log=True), Axis("coherence"),
                lines=[Line(f, coherence, "coherence", colour="#009E73")])
    return section("Measured frequency response and the model",
                   f"<p>The current less the plant's friction outside its linear model, to the "
                   f"motor's position: {int(good.sum())} excited bins with a coherence above "
                   f"{PEAK_COHERENCE:g}; {frf.n_averages} averages of {frf.segment} samples."
                   f"</p>", chart_svg(mag), chart_svg(phase), chart_svg(coh), level=3)


def _excited_span(frequency: np.ndarray, excited: np.ndarray) -> np.ndarray:
    """The bins from half the lowest excited frequency to twice the highest (all of them
    when none is excited)."""
    if not excited.any():
        return np.ones(frequency.size, dtype=bool)
    lo, hi = frequency[excited].min() / 2, frequency[excited].max() * 2
    return np.asarray((frequency >= lo) & (frequency <= hi))


def estimate_section(title: str, summary: Mapping[str, Any],
                     columns: Mapping[str, np.ndarray], truth: np.ndarray | None) -> str:
    """An estimate: its method and figures, its warnings and skipped checks, and the
    external torque with its ±2σ band and the truth where the log has one.

    Parameters
    ----------
    title : str
    summary : mapping
        The estimate's JSON object (may be empty).
    columns : mapping of str to ndarray
        The estimate's table (``time``, ``tau_ext``, ``tau_ext_lo``, ``tau_ext_hi``).
    truth : ndarray or None

    Returns
    -------
    str
    """
    t = np.asarray(columns["time"], dtype=float)
    chart = Chart(Axis("time [s]"), Axis("external torque [N m]"),
                  lines=[Line(t, np.asarray(columns["tau_ext"], float), "estimate")]
                  + ([Line(t, truth, "truth", colour="#000000", width=1.6)]
                     if truth is not None else []),
                  bands=[Band(t, np.asarray(columns["tau_ext_lo"], float),
                              np.asarray(columns["tau_ext_hi"], float), "±2σ")]
                  if "tau_ext_lo" in columns else [],
                  title="Estimated external torque")
    figures = [[k, summary[k]] for k in ("method", "variant", "n_samples", "fs", "bandwidth",
                                         "plant_agreement", "current_coherence",
                                         "torque_scale") if k in summary]
    for key in ("nrmse", "nrmse_varying", "band_coverage"):
        figures += [[f"{key} {name}", v] for name, v in (summary.get(key) or {}).items()]
    checks = [[w.code, status_cell("warning"), w.message]
              for w in map(Finding.of, summary.get("warnings", []))]
    checks += [[name, status_cell("skipped"), why]
               for name, why in (summary.get("skipped_checks") or {}).items()]
    return section(title, table(["figure", "value"], figures) if figures else "",
                   section("Checks", table(["check", "status", "what it found / what to do"],
                                           checks, raw=(1,)) if checks else
                           "<p class=ok>every check passed</p>", level=3),
                   chart_svg(chart))


def monitor_section(doc: Mapping[str, Any]) -> str:
    """A monitor run: the detector, the alarms, the windows and every parameter's trend.

    Parameters
    ----------
    doc : mapping
        ``monitor.json``.

    Returns
    -------
    str
    """
    det = doc.get("detector", {})
    windows = doc.get("windows", [])
    alarms = doc.get("alarms", [])
    head = (f"<p>{len(windows)} windows ({_counts(doc.get('counts'))}); a two-sided CUSUM at "
            f"{fmt(det.get('rate_per_window'))} false alarms per window (h = "
            f"{fmt(det.get('threshold'))}, reference {fmt(det.get('baseline_windows'))} "
            f"windows).</p>")
    alarm_rows = [[a.get("parameter"), a.get("at"), a.get("since"), a.get("before"),
                   a.get("after"), f"{100 * a.get('relative', 0.0):+.1f} %", a.get("sigmas"),
                   a.get("context", "")] for a in alarms]
    trends = [chart_svg(_trend(name, windows, alarms)) for name in doc.get("parameters", [])]
    rows = [[w.get("name"), status_cell(str(w.get("status"))), w.get("start"), w.get("end"),
             "; ".join(w.get("reasons", []))] for w in windows]
    return section("Monitor", head,
                   section("Alarms", table(["parameter", "at", "since", "from", "to", "change",
                                            "standard errors", "context"], alarm_rows)
                           if alarm_rows else "<p class=ok>no alarm</p>", level=3),
                   section("Trends", "<p>95 % intervals; hollow: a window not used (failed "
                           "or warned); red: an alarm.</p>", *trends, level=3),
                   section("Windows", table(["window", "status", "start [s]", "end [s]",
                                             "reasons"], rows, raw=(1,)), level=3))


def _trend(name: str, windows: Sequence[Mapping[str, Any]],
           alarms: Sequence[Mapping[str, Any]]) -> Chart:
    """One parameter's values over the windows that have it, with 95 % intervals."""
    index = [i for i, w in enumerate(windows) if name in w.get("values", {})]
    x = np.asarray(index, dtype=float)
    y = np.asarray([_num(windows[i]["values"][name]) for i in index])
    err = 1.96 * np.asarray([_num(windows[i].get("stderrs", {}).get(name)) for i in index])
    hollow = np.asarray([windows[i].get("status") != "ok" for i in index], dtype=bool)
    marks = [(float(a["window"]), f"alarm: {a.get('parameter')} at {a.get('at')}")
             for a in alarms if a.get("parameter") == name]
    return Chart(Axis("window", integer=True), Axis(name.split(".")[-1]),
                 points=[Points(x, y, name.split(".")[-1], err, hollow)], markers=marks,
                 title=name)


def _counts(counts: Any) -> str:
    """``{"ok": 3, "failed": 1}`` as "3 ok, 1 failed"."""
    if not isinstance(counts, Mapping):
        return ""
    return ", ".join(f"{v} {k}" for k, v in counts.items())


def _num(value: Any) -> float:
    return float(value) if isinstance(value, (int, float)) else math.nan


def batch_overview(doc: Mapping[str, Any]) -> str:
    """A batch run's summary: each job's status, time and headline figures.

    Parameters
    ----------
    doc : mapping
        ``summary.json``.

    Returns
    -------
    str
    """
    jobs = doc.get("jobs", [])
    figures: list[str] = []
    for j in jobs:
        figures += [k for k in j.get("figures", {}) if k not in figures]
    rows = [[j.get("name"), status_cell(str(j.get("status"))), j.get("seconds"),
             *[j.get("figures", {}).get(k) for k in figures], j.get("message") or ""]
            for j in jobs]
    return section("Batch run", f"<p>{len(jobs)} jobs ({_counts(doc.get('counts'))}), "
                   f"{escape(str(doc.get('backend', '')))}.</p>",
                   table(["job", "status", "seconds", *figures, "message"], rows, raw=(1,)))
