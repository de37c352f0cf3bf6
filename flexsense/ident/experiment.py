"""One identification experiment: the arrays of a log and what is known about it."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import DataError

__all__ = ["Experiment"]


@dataclass(frozen=True)
class Experiment:
    """Motor-side record of one experiment (time on axis 0, SI units).

    Parameters
    ----------
    time, current, position : ndarray, shape (N,)
        [s], [A] (held over each sample), [rad] (sampled at the sample instants).
    velocity : ndarray, shape (N,), optional
        Logged motor velocity [rad/s].
    added_inertia : float
        Known inertia added to the motor for this run [kg·m²] (0 for the plain run);
        a second run with a known added inertia resolves the scale of experiment 1.
    current_timing : {"held", "sampled"}
        ``held``: current k is the one applied over [t_k, t_k+1) (a drive's zero-order
        hold, and flexsense's simulator); it is then aligned to the central differences
        as the mean of currents k−1 and k. ``sampled``: current k was measured at t_k,
        like the position (data loggers that sample both channels together, such as the
        EMPS benchmark); no shift. Half a sample of skew is enough to bias friction and
        damping (DESIGN.md, point 5), so this is a property of the log to state.
    source : str
        Name for messages.
    """

    time: np.ndarray
    current: np.ndarray
    position: np.ndarray
    velocity: np.ndarray | None = None
    added_inertia: float = 0.0
    current_timing: str = "held"
    source: str = "<experiment>"

    def __post_init__(self) -> None:
        t = np.asarray(self.time, dtype=float)
        for name in ("current", "position") + (("velocity",) if self.velocity is not None else ()):
            arr = np.asarray(getattr(self, name), dtype=float)
            if arr.shape != t.shape or t.ndim != 1:
                raise DataError(f"{self.source}: {name}: expected shape {t.shape}, got {arr.shape}")
        if self.current_timing not in ("held", "sampled"):
            raise DataError(f"{self.source}: current_timing: expected 'held' or 'sampled', "
                            f"found {self.current_timing!r}")
        if not (isinstance(self.added_inertia, (int, float)) and math.isfinite(self.added_inertia)
                and self.added_inertia >= 0):
            raise DataError(f"{self.source}: added_inertia must be >= 0, found {self.added_inertia!r}")

    @property
    def fs(self) -> float:
        return (self.time.size - 1) / float(self.time[-1] - self.time[0])
