"""Accuracy of an estimate against ground truth (for simulated logs and benchmarks)."""

from __future__ import annotations

import math

import numpy as np

__all__ = ["estimate_errors", "comparison_window"]


def comparison_window(n_samples: int, dt: float, bandwidth: float) -> slice:
    """Samples compared with the truth: start-up transients and the ends left out
    (``max(0.5 s, 20/bandwidth)`` at each end, at most a tenth of the log).

    Parameters
    ----------
    n_samples : int
    dt : float
        Sample interval [s].
    bandwidth : float
        The estimator's bandwidth [rad/s] (sets the transient left out).

    Returns
    -------
    slice
    """
    edge = int(math.ceil(max(0.5, 20.0 / bandwidth) / dt))
    if 2 * edge >= n_samples:
        edge = n_samples // 10
    return slice(edge, n_samples - edge)


def estimate_errors(estimate: np.ndarray, truth: np.ndarray) -> dict[str, float | None]:
    """RMS(estimate − truth) and NRMSE = RMS(estimate − truth) / RMS(truth)
    (None when the truth is zero throughout).

    Parameters
    ----------
    estimate, truth : ndarray, shape (N,)

    Returns
    -------
    dict
        ``rms_error`` and ``nrmse``.
    """
    err = float(np.sqrt(np.mean((np.asarray(estimate) - truth) ** 2)))
    ref = float(np.sqrt(np.mean(np.asarray(truth) ** 2)))
    return {"rms_error": err, "nrmse": err / ref if ref > 0 else None}
