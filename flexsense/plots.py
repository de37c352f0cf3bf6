"""Figures for the command line (matplotlib, the optional ``plot`` extra).

Imported only when a ``--plot`` option is used; :func:`require_matplotlib` turns a missing
installation into a clear ``ConfigError``.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .errors import ConfigError

__all__ = ["require_matplotlib", "plot_excitation"]


def require_matplotlib():
    """The pyplot module with a non-interactive backend, or a ConfigError saying how to get it."""
    try:
        import matplotlib
    except ImportError:
        raise ConfigError("--plot needs matplotlib: pip install 'flexsense[plot]'") from None
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_excitation(path: str | Path, time: np.ndarray, current: np.ndarray, fs: float,
                    bands: list[tuple[float, float]]) -> None:
    """Current against time and its spectrum, with the resonance bands shaded."""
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
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
