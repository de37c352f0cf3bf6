"""An estimate's accuracy: against the log's truth (a simulated log's ``true_tau_ext_*``,
less the known loads) and against its torque transducers, over the comparison window,
summed chunk by chunk so that a long log is never held whole.

Every NRMSE is given as it is and with the means removed: a mean that is most of a
torque hides the error in the part that varies.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..dsp import RowStore, chunk_ranges
from ..io import Log, LogSource
from ..observers import comparison_window

__all__ = ["sensor_agreement", "truth_errors", "unknown_truth", "truth_columns"]


@dataclass
class _Agreement:
    """Sums, over chunks, for an estimate's errors against a truth or a measurement."""

    n: int = 0
    error: float = 0.0  # Σ (estimate − measured)², formed directly (no cancellation)
    x: float = 0.0
    y: float = 0.0
    xx: float = 0.0
    yy: float = 0.0
    xy: float = 0.0

    def add(self, estimate: np.ndarray, measured: np.ndarray) -> None:
        self.n += measured.size
        self.error += float(np.sum((estimate - measured) ** 2))
        self.x += float(np.sum(estimate))
        self.y += float(np.sum(measured))
        self.xx += float(np.sum(estimate * estimate))
        self.yy += float(np.sum(measured * measured))
        self.xy += float(np.sum(estimate * measured))

    def result(self) -> dict[str, float | None]:
        """NRMSE (None for a zero reference), RMS error as
        :func:`flexsense.observers.estimate_errors`, the correlation, and the NRMSE with
        the means removed (``nrmse_varying``: the error's variation over the measured
        one's; a mean that is most of the signal hides an error in the part that varies).
        """
        err = float(np.sqrt(self.error / self.n))
        ref = float(np.sqrt(self.yy / self.n))
        sx = self.xx - self.x**2 / self.n
        sy = self.yy - self.y**2 / self.n
        cov = self.xy - self.x * self.y / self.n
        varying = max(self.error / self.n - ((self.x - self.y) / self.n) ** 2, 0.0)
        return {"nrmse": err / ref if ref > 0 else None, "rms_error": err,
                "correlation": float(cov / np.sqrt(sx * sy)) if sx > 0 and sy > 0 else None,
                "nrmse_varying": float(np.sqrt(varying / (sy / self.n))) if sy > 0 else None}


def sensor_agreement(log: LogSource, names: list[str], sensors: list[str], store: RowStore,
                   bw: float, chunk: int) -> dict[str, dict[str, float | None]]:
    """Each estimated shaft torque against the log's transducer, over the comparison
    window: NRMSE (RMS error over the measurement's RMS), the same with the means removed,
    RMS error [N·m], correlation.

    Parameters
    ----------
    log : Log or SpooledLog
    names : list of str
        The store's columns.
    sensors : list of str
        The ``shaft_torque_i`` columns estimated and measured.
    store : RowStore
        The estimate.
    bw : float
        The estimate's band [rad/s] (sets the comparison window).
    chunk : int
        Rows per read.

    Returns
    -------
    dict
        Per sensor: ``nrmse``, ``nrmse_varying``, ``rms_error``, ``correlation``.
    """
    win = comparison_window(log.n_samples, log.dt, bw)
    sums = {nm: _Agreement() for nm in sensors}
    for a, b in chunk_ranges(win.stop, chunk, start=win.start):
        part, rows = log[a:b], store.read(a, b)
        for nm, acc in sums.items():
            acc.add(rows[:, names.index(nm)], part.sensors[nm])
    return {nm: acc.result() for nm, acc in sums.items()}


def truth_errors(log: LogSource, names: list[str], store: RowStore, bw: float, chunk: int,
            known: Sequence[str]) -> dict[str, object]:
    """NRMSE (as it is and with the means removed) and RMS error against the log's truth
    (less the ``known`` loads the estimator took as inputs) over the comparison window, if
    any, and the share of its samples at which the ±2σ band holds the truth.

    Parameters
    ----------
    log : Log or SpooledLog
    names : list of str
        The store's columns.
    store : RowStore
        The estimate.
    bw : float
        The estimate's band [rad/s] (sets the comparison window).
    chunk : int
        Rows per read.
    known : sequence of str
        The known loads' columns.

    Returns
    -------
    dict
        ``nrmse``, ``nrmse_varying``, ``rms_error`` (each of ``tau_ext`` and, where the log
        has it, ``tau_ref``), ``nrmse_window_s`` and, with a band, ``band_coverage``;
        empty for a log without a truth.
    """
    truth_names = truth_columns(log)
    if not truth_names:
        return {}
    n, dt = log.n_samples, log.dt
    win = comparison_window(n, dt, bw)
    ext, ref = _Agreement(), _Agreement()
    has_ref = "true_tau_ref" in log.truth_names
    col_ext, col_ref = names.index("tau_ext"), names.index("tau_ref")
    band = [names.index(c) for c in ("tau_ext_lo", "tau_ext_hi") if c in names]
    held = 0
    for a, b in chunk_ranges(win.stop, chunk, start=win.start):
        part, rows = log[a:b], store.read(a, b)
        truth = unknown_truth(part, truth_names, known)
        ext.add(rows[:, col_ext], truth)
        if len(band) == 2:
            held += int(np.count_nonzero((rows[:, band[0]] <= truth) & (truth <= rows[:, band[1]])))
        if has_ref:
            ref.add(rows[:, col_ref], part.truth["true_tau_ref"])
    nrmse, varying, rms = {}, {}, {}
    for key, acc in (("tau_ext", ext), ("tau_ref", ref))[:1 + has_ref]:
        got = acc.result()
        nrmse[key], varying[key], rms[key] = got["nrmse"], got["nrmse_varying"], got["rms_error"]
    out: dict[str, object] = {
        "nrmse": nrmse, "nrmse_varying": varying, "rms_error": rms,
        "nrmse_window_s": [float(log[win.start:win.start + 2].time[0]),
                           float(log[win.stop - 2:win.stop].time[-1])]}
    if len(band) == 2:
        out["band_coverage"] = {"tau_ext": held / max(win.stop - win.start, 1)}
    return out


def unknown_truth(log: Log, truth_names: Sequence[str], load_names: Sequence[str]
                  ) -> np.ndarray:
    """The true external torque the estimate is compared with: the sum of the log's
    ``truth_names`` less the known loads ``load_names`` (inputs of the estimator).

    Parameters
    ----------
    log : Log
    truth_names, load_names : sequence of str

    Returns
    -------
    ndarray, shape (N,)
    """
    truth = np.sum([log.truth[nm] for nm in truth_names], axis=0)
    if load_names:
        truth = truth - np.sum([log.sensors[nm] for nm in load_names], axis=0)
    return np.asarray(truth)


def truth_columns(log: LogSource) -> list[str]:
    """The log's true external-torque columns, in the order they are summed.

    Parameters
    ----------
    log : Log or SpooledLog

    Returns
    -------
    list of str
    """
    return sorted(nm for nm in log.truth_names if nm.startswith("true_tau_ext_"))
