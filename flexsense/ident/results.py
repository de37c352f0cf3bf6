"""Typed results of the identifications, with the JSON contract of DESIGN.md."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Mapping

import numpy as np

from ..plant.parameters import Plant

__all__ = ["SolverInfo", "FitSeries", "IdentificationResult", "Value"]

Value = float | tuple[float, ...]


@dataclass(frozen=True)
class SolverInfo:
    """Which solver ran, how it ended and how long it took [s]."""

    name: str
    status: str
    solve_time: float


@dataclass(frozen=True)
class FitSeries:
    """The fitted quantity, measured and as the identified model gives it.

    Attributes
    ----------
    time : ndarray, shape (N,)
        [s], of the samples used in the fit.
    measured, model : ndarray, shape (N,)
        The quantity the fit matched, from the log and from the identified model.
    quantity : str
        What it is, with its unit (``"motor torque k_t i [N m]"``, ``"reflected torque [N m]"``).
    """

    time: np.ndarray = field(repr=False)
    measured: np.ndarray = field(repr=False)
    model: np.ndarray = field(repr=False)
    quantity: str = ""

    @property
    def residual(self) -> np.ndarray:
        """``measured − model``, shape (N,)."""
        return self.measured - self.model


@dataclass(frozen=True)
class IdentificationResult:
    """An identification: estimates, uncertainty, fit quality and the identified plant.

    Attributes
    ----------
    kind : {"actuator", "chain"}
    method : str
    parameters : mapping
        Estimates named as in the plant TOML (``inertia``, ``viscous_friction``,
        ``coulomb_friction``, ``torque_constant``, ``offset``, ``stiffness``,
        ``damping``); per-spring values are tuples.
    stderr : mapping
        Standard errors from the least-squares covariance (white-residual assumption;
        the residuals of filtered data are correlated, so treat them as optimistic).
    rms_residual : float
        RMS of the torque residual [N·m].
    fit_percent : float
        ``100 (1 − ‖r‖/‖b‖)`` of the fitted torque.
    condition_number : float
        Of the equilibrated regressor matrix (or Gauss–Newton Jacobian).
    n_samples : int
    solver : SolverInfo
    plant : Plant
        The input plant with the identified values filled in.
    details : mapping of str to float
        Method-specific figures (Δk_t and ΔJ_m, integration constants, correction factor,
        excitation energy fractions, …).
    notes : tuple of str
        What the user should know (anchoring, scale ambiguity, excitation check).
    series : FitSeries or None
        Measured and model series of the fit (for plots; not part of ``to_dict``).
    """

    kind: str
    method: str
    parameters: Mapping[str, Value]
    stderr: Mapping[str, Value]
    rms_residual: float
    fit_percent: float
    condition_number: float
    n_samples: int
    solver: SolverInfo
    plant: Plant = field(repr=False)
    details: Mapping[str, float] = field(default_factory=dict)
    notes: tuple[str, ...] = ()
    series: FitSeries | None = field(default=None, repr=False, compare=False)

    def interval95(self, name: str) -> tuple[float, float] | tuple[tuple[float, float], ...]:
        """95 % interval ``estimate ± 1.96 stderr`` of one parameter."""
        v, s = self.parameters[name], self.stderr[name]
        if isinstance(v, tuple):
            return tuple((a - 1.96 * b, a + 1.96 * b) for a, b in zip(v, s))  # type: ignore[arg-type]
        return (v - 1.96 * s, v + 1.96 * s)  # type: ignore[operator]

    def to_dict(self) -> dict:
        """The ``identify --json`` object (without ``schema_version``)."""

        def plain(v):
            if isinstance(v, tuple):
                return [plain(x) for x in v]
            return None if isinstance(v, float) and not math.isfinite(v) else float(v)

        return {
            "kind": self.kind,
            "method": self.method,
            "parameters": {k: plain(v) for k, v in self.parameters.items()},
            "stderr": {k: plain(v) for k, v in self.stderr.items()},
            "interval95": {k: plain(self.interval95(k)) for k in self.parameters},
            "fit": {"rms_residual": self.rms_residual, "fit_percent": self.fit_percent,
                    "condition_number": plain(self.condition_number),
                    "n_samples": self.n_samples},
            "solver": {"name": self.solver.name, "status": self.solver.status,
                       "solve_time": self.solver.solve_time},
            "details": {k: plain(v) for k, v in self.details.items()},
            "notes": list(self.notes),
        }
