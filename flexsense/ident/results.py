"""Typed results of the identifications, with the JSON contract of the docs/conventions.md, "Exit
codes and JSON"."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..plant.parameters import Directional, Plant
from ..records import Finding, FrozenMapping, Record, plain
from .diagnostics import Diagnostics

__all__ = ["SolverInfo", "FitSeries", "IdentificationResult", "Value", "SERIES_POINTS"]

#: Most samples kept in the fit series of a result (for plots): a longer log is shown
#: every m-th sample.
SERIES_POINTS = 1_000_000

#: A parameter's value: a number, one per spring, or one per direction of motion.
Value = float | tuple[float, ...] | Directional


@dataclass(frozen=True)
class SolverInfo(Record):
    """Which solver ran, how it ended and how long it took [s].

    Attributes
    ----------
    name : str
        ``clarabel`` (through cvxpy) or ``casadi-levenberg-marquardt``.
    status : str
        The solver's final status (``optimal``, ``converged``, …).
    solve_time : float
        [s].
    """

    name: str
    status: str
    solve_time: float


@dataclass(frozen=True)
class FitSeries(Record):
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
        return np.asarray(self.measured - self.model)


@dataclass(frozen=True)
class IdentificationResult(Record):
    """An identification: estimates, uncertainty, fit quality and the identified plant.

    Attributes
    ----------
    kind : {"actuator", "chain"}
    method : str
    parameters : mapping
        Estimates named as in the plant TOML (``inertia``, ``viscous_friction``,
        ``coulomb_friction``, ``torque_constant``, ``offset``, ``stiffness``,
        ``damping``). Actuator values are floats, or :class:`flexsense.plant.Directional`
        for a friction fitted per direction; per-spring values (``stiffness``,
        ``damping``) are always tuples of length n.
    stderr : mapping
        Standard errors: the sandwich of block scores (valid for the coloured residuals of
        filtered data), or the white-residual covariance for a log too short for blocks
        (a note says which; :mod:`.lsq`).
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
    notes : tuple of Finding
        What the user should know (anchoring, scale ambiguity, excitation check), each
        with a code a script tests (``start``, ``covariance``, ``delay``, …).
    series : FitSeries or None
        Measured and model series of the fit (for plots; not part of ``to_dict``).
    is_uniform : bool
        Chain results: the per-spring values are one common value (a uniform fit), which
        ``to_dict`` writes as one number, as the plant file's ``stiffness = 1.2``.
    diagnostics : Diagnostics
        The named checks of :mod:`.diagnostics` (``failed`` ones: not to be used).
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
    notes: tuple[Finding, ...] = ()
    series: FitSeries | None = field(default=None, repr=False, compare=False)
    is_uniform: bool = True
    diagnostics: Diagnostics = field(default_factory=Diagnostics)

    def __post_init__(self) -> None:
        # read-only copies: a result whose figures could be changed after the fact would
        # no longer agree with its plant
        for name in ("parameters", "stderr", "details"):
            object.__setattr__(self, name, FrozenMapping(getattr(self, name)))

    def values(self, name: str) -> tuple[float, ...]:
        """One parameter's estimate as a tuple (length 1 for an actuator value, n per
        spring, (positive, negative) per direction).

        Parameters
        ----------
        name : str
            A key of ``parameters``.

        Returns
        -------
        tuple of float
        """
        return _as_tuple(self.parameters[name])

    def errors(self, name: str) -> tuple[float, ...]:
        """One parameter's standard error as a tuple, like :meth:`values`.

        Parameters
        ----------
        name : str
            A key of ``stderr``.

        Returns
        -------
        tuple of float
        """
        return _as_tuple(self.stderr[name])

    def interval95(self, name: str) -> tuple[tuple[float, float], ...]:
        """95 % interval ``estimate ± 1.96 stderr`` of one parameter, one pair per value
        (one for an actuator value, n per spring).

        Parameters
        ----------
        name : str
            A key of ``parameters``.

        Returns
        -------
        tuple of (float, float)
        """
        return tuple((a - 1.96 * b, a + 1.96 * b)
                     for a, b in zip(self.values(name), self.errors(name)))

    def to_dict(self) -> dict[str, Any]:
        """The ``identify --json`` object (without ``schema_version``).

        Returns
        -------
        dict
            Plain data: per-spring values as lists, or as one number when
            :attr:`is_uniform`; non-finite numbers as None.
        """

        def one(name: str) -> bool:  # written as one number (or one interval)
            return not isinstance(self.parameters[name], tuple) or self.is_uniform

        def value(v: Value, single: bool) -> Any:
            if isinstance(v, Directional):
                return {"positive": plain(v.positive), "negative": plain(v.negative)}
            vals = _as_tuple(v)
            return plain(vals[0]) if single else [plain(x) for x in vals]

        def interval(name: str) -> Any:
            pairs = [[plain(lo), plain(hi)] for lo, hi in self.interval95(name)]
            if isinstance(self.parameters[name], Directional):
                return {"positive": pairs[0], "negative": pairs[1]}
            return pairs[0] if one(name) else pairs

        return {
            "kind": self.kind,
            "method": self.method,
            "parameters": {k: value(v, one(k)) for k, v in self.parameters.items()},
            "stderr": {k: value(v, one(k)) for k, v in self.stderr.items()},
            "interval95": {k: interval(k) for k in self.parameters},
            "fit": {"rms_residual": self.rms_residual, "fit_percent": self.fit_percent,
                    "condition_number": plain(self.condition_number),
                    "n_samples": self.n_samples},
            "solver": {"name": self.solver.name, "status": self.solver.status,
                       "solve_time": self.solver.solve_time},
            "details": {k: plain(v) for k, v in self.details.items()},
            "notes": [note.to_dict() for note in self.notes],
            "diagnostics": self.diagnostics.to_dict(),
        }


def _as_tuple(v: Value) -> tuple[float, ...]:
    if isinstance(v, Directional):
        return v.positive, v.negative
    return v if isinstance(v, tuple) else (float(v),)

