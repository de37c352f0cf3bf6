"""Figures for the command line (matplotlib, the optional ``plot`` extra).

Imported only when a ``--plot`` option is used; :func:`require_matplotlib` turns a missing
installation into a clear ``ConfigError``. Figures are written atomically, like every other
output (rendered in memory, then temporary file + rename).
"""

from __future__ import annotations

import io
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from .errors import ConfigError
from .ident import FitSeries
from .ident.frf import FrequencyResponse
from .io import atomic_write_bytes

__all__ = ["require_matplotlib", "save_figure", "plot_excitation", "plot_fit", "plot_estimate",
           "plot_estimates", "plot_frf", "plot_trends"]


def require_matplotlib() -> Any:
    """The pyplot module with a non-interactive backend, or a ConfigError saying how to get it.

    Returns
    -------
    module
        ``matplotlib.pyplot`` on the Agg backend.

    Raises
    ------
    ConfigError
        matplotlib is not installed (the ``plot`` extra).
    """
    try:
        import matplotlib
    except ImportError:
        raise ConfigError("--plot needs matplotlib: pip install 'flexsense[plot]'") from None
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_excitation(path: str | Path, time: np.ndarray, current: np.ndarray, fs: float,
                    bands: list[tuple[float, float]]) -> None:
    """Current against time and its spectrum, with the resonance bands shaded.

    Parameters
    ----------
    path : path-like
        The PNG to write.
    time, current : ndarray, shape (N,)
        [s], [A].
    fs : float
        Sampling rate [Hz].
    bands : list of (float, float)
        Resonance bands [rad/s] to shade.
    """
    plt = require_matplotlib()
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(8, 6))
    a1.plot(time, current, lw=0.6)
    a1.set_xlabel("time [s]")
    a1.set_ylabel("current [A]")
    spec = np.abs(np.fft.rfft(current - current.mean())) / current.size
    w = 2 * math.pi * np.fft.rfftfreq(current.size, 1.0 / fs)
    a2.loglog(w[1:], spec[1:] + 1e-300, lw=0.6)
    for lo, hi in bands:
        a2.axvspan(max(lo, w[1]), hi, color="tab:red", alpha=0.2)
    a2.set_ylim(bottom=max(spec[1:].max() * 1e-8, 1e-300))
    a2.set_xlabel("frequency [rad/s]")
    a2.set_ylabel("|I| [A]")
    save_figure(fig, path)


def save_figure(fig: Any, path: str | Path) -> None:
    """Render ``fig`` as PNG and write it to ``path`` atomically; closes the figure.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    path : path-like
        The PNG to write.
    """
    plt = require_matplotlib()
    buf = io.BytesIO()
    try:
        fig.tight_layout()
        fig.savefig(buf, format="png", dpi=110)
    finally:
        plt.close(fig)
    atomic_write_bytes(path, buf.getvalue())


def plot_fit(path: str | Path, series: FitSeries, title: str) -> None:
    """Measured against model (top) and the residual (bottom) of an identification.

    Parameters
    ----------
    path : path-like
        The PNG to write.
    series : FitSeries
    title : str
    """
    plt = require_matplotlib()
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    a1.plot(series.time, series.measured, lw=0.8, label="measured")
    a1.plot(series.time, series.model, lw=0.8, label="identified model")
    a1.set_ylabel(series.quantity)
    a1.set_title(title)
    a1.legend(loc="upper right", fontsize=8)
    a2.plot(series.time, series.residual, lw=0.6, color="tab:red")
    a2.set_ylabel("residual")
    a2.set_xlabel("time [s]")
    save_figure(fig, path)


def plot_frf(path: str | Path, frf: FrequencyResponse, models: Mapping[str, np.ndarray],
             title: str) -> None:
    """Bode plot of a measured frequency response with its coherence and models' responses.

    Parameters
    ----------
    path : path-like
        The PNG to write.
    frf : FrequencyResponse
    models : mapping of str to ndarray of complex, shape (F,)
        By label (the plant's, the fitted one's): the response at ``frf.frequency``.
    title : str
    """
    plt = require_matplotlib()
    fig, (a1, a2, a3) = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
    w = frf.frequency
    # bins without excitation in grey: there a closed loop's current follows the position
    # through the controller, and the "response" is the controller's
    shown = np.where(frf.excited, frf.response, np.nan)
    a1.loglog(w, np.abs(frf.response), lw=0.6, color="0.8", label="measured, not excited")
    a1.loglog(w, np.abs(shown), lw=0.8, color="tab:blue", label=f"measured ({frf.method})")
    a2.semilogx(w, np.angle(frf.response, deg=True), lw=0.6, color="0.8")
    a2.semilogx(w, np.angle(shown, deg=True), lw=0.8, color="tab:blue")
    for label, model in models.items():
        a1.loglog(w, np.abs(model), lw=0.8, ls="--", label=label)
        a2.semilogx(w, np.angle(model, deg=True), lw=0.8, ls="--")
    a1.set_ylabel("magnitude")
    a1.set_title(title)
    a1.legend(loc="upper right", fontsize=8)
    a2.set_ylabel("phase [deg]")
    a3.semilogx(w, frf.coherence, lw=0.8, color="tab:green")
    a3.set_ylabel("coherence")
    a3.set_ylim(0.0, 1.05)
    a3.set_xlabel("frequency [rad/s]")
    save_figure(fig, path)


def plot_estimate(path: str | Path, time: np.ndarray, tau_ext: np.ndarray,
                  band: tuple[np.ndarray, np.ndarray] | None, truth: np.ndarray | None,
                  title: str) -> None:
    """The external-torque estimate, its ±2σ band when given, and the truth when known.

    Parameters
    ----------
    path : path-like
        The PNG to write.
    time, tau_ext : ndarray, shape (N,)
        [s], [N·m].
    band : (ndarray, ndarray) or None
        Lower and upper edge of the ±2σ band.
    truth : ndarray, shape (N,), or None
    title : str
    """
    plt = require_matplotlib()
    fig, ax = plt.subplots(figsize=(9, 4))
    if band is not None:
        ax.fill_between(time, band[0], band[1], color="tab:blue", alpha=0.25, lw=0,
                        label="±2σ")
    if truth is not None:
        ax.plot(time, truth, lw=1.6, color="black", label="true")
    ax.plot(time, tau_ext, lw=0.8, color="tab:blue", label="estimate")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("external torque [N m]")
    ax.set_title(title)
    ax.legend(loc="upper right", fontsize=8)
    save_figure(fig, path)


def plot_estimates(path: str | Path, time: np.ndarray, truth: np.ndarray,
                   estimates: Mapping[str, np.ndarray], title: str) -> None:
    """Several external-torque estimates against the truth (the demo's figure).

    Parameters
    ----------
    path : path-like
        PNG to write (atomically).
    time : ndarray, shape (N,)
        [s].
    truth : ndarray, shape (N,)
        True external torque [N·m].
    estimates : mapping of str to ndarray, each shape (N,)
        Label → estimate [N·m].
    title : str

    Raises
    ------
    ConfigError
        Without matplotlib.
    """
    plt = require_matplotlib()
    fig, ax = plt.subplots(figsize=(9, 4))
    ax.plot(time, truth, lw=2, label="true")
    for name, v in estimates.items():
        ax.plot(time, v, lw=0.8, label=name)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("external torque [N m]")
    ax.set_title(title)
    ax.legend(loc="upper right", fontsize=8)
    save_figure(fig, path)


def plot_trends(path: str | Path,
                series: Mapping[str, tuple[list[float], list[float], list[bool]]],
                alarms: list[tuple[int, str]]) -> None:
    """Each parameter's value per window with its 95 % interval (windows not used
    hollow), and its alarms as vertical lines (a monitor's figure).

    Parameters
    ----------
    path : path-like
        PNG to write (atomically).
    series : mapping of str to (values, standard errors, usable)
        Per parameter, each a list over the windows.
    alarms : list of (int, str)
        (window index, parameter).

    Raises
    ------
    ConfigError
        Without matplotlib.
    """
    plt = require_matplotlib()
    names = list(series)
    fig, axes = plt.subplots(max(len(names), 1), 1, figsize=(9, 1.9 * max(len(names), 1) + 0.8),
                             sharex=True, squeeze=False)
    for ax, name in zip(axes[:, 0], names):
        x, s, ok = (np.asarray(v, dtype=float) for v in series[name])
        index = np.arange(x.size)
        used = ok.astype(bool)
        ax.errorbar(index[used], x[used], yerr=1.96 * np.nan_to_num(s[used]), fmt="o", ms=3,
                    lw=0.8, color="tab:blue")
        ax.plot(index[~used], x[~used], "o", ms=4, mfc="none", color="tab:gray")
        for at, which in alarms:
            if which == name:
                ax.axvline(at, color="tab:red", lw=1.2)
        ax.set_ylabel(name.split(".")[-1], fontsize=8)
    axes[-1, 0].set_xlabel("window")
    fig.suptitle("trends (95 % intervals; hollow: not used; red: alarm)", fontsize=9)
    save_figure(fig, path)
