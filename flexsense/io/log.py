"""Logs: the only code that knows column names and units.

A log is a table with named columns: a comma-separated text file with one header row
(plain, or gzip-compressed as ``.csv.gz``) or a Parquet file (:mod:`.tables` reads all
three). Required columns: ``time`` [s], ``current`` [A] (or ``torque`` [N·m], the motor
torque, from a drive that logs it), ``position`` [rad]; optional ``velocity`` [rad/s];
sensors beside the motor's (:data:`SENSOR_COLUMN`): ``shaft_torque_i`` [N·m], a torque
transducer on spring i (compared with the estimate of that shaft's torque),
``position_i`` [rad], an encoder on chain mass i (a measurement of the Kalman filter and
smoother), and ``load_torque_i`` [N·m], a known torque on chain mass i (an input of the
Kalman filter and smoother, not something to estimate). Ground-truth columns start with
``true_`` and are never read by estimators; other columns are ignored. A UTF-8
byte-order mark and Windows line endings are accepted; columns may come in any order.
``columns`` maps the canonical names to the file's own (``{"time": "t", "position":
"qm"}``) and ``units`` scales them to SI (``{"position": "deg", "current": "mA"}``), for
every column kind (:mod:`.columns`).
"""

from __future__ import annotations

import copy
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any, Literal

import numpy as np

from ..errors import DataError
from ..plant.simulate import DEFAULT_ENCODER_RESOLUTION, SimulationResult
from ..records import FrozenMapping
from .columns import UNITS, ColumnPlan
from .merge import JoinSpec, ResampleSpec, Table, check_increasing, prepare
from .sampling import MIN_SAMPLES, check_jitter, sampling_report
from .sensors import SENSOR_COLUMN, sensor_targets
from .tables import Required, read_columns, write_table

__all__ = [
    "Log",
    "CURRENT_TIMINGS",
    "INPUTS",
    "UNITS",
    "read_log",
    "read_signal",
    "write_log",
    "log_from_simulation",
    "ColumnPlan",
    "SENSOR_COLUMN",
    "sensor_targets",
]

#: Where the motor's input comes from: a current [A] (times k_t), or a torque [N·m].
INPUTS = ("current", "torque")

CurrentTiming = Literal["held", "sampled"]
CURRENT_TIMINGS: tuple[str, ...] = ("held", "sampled")


def _real(source: str, name: str, values: Any) -> np.ndarray:
    """``values`` as a read-only float array of its own; complex values refused (a cast
    would drop their imaginary part silently)."""
    if np.iscomplexobj(values):
        raise DataError(f"{source}: {name}: expected real numbers, found complex values")
    try:
        out = np.array(values, dtype=float)  # a copy, read-only: the record owns its data
    except (TypeError, ValueError):
        raise DataError(f"{source}: {name}: expected numbers, found "
                        f"{type(values).__name__}") from None
    out.flags.writeable = False
    return out


def _finite(source: str, name: str, values: np.ndarray) -> None:
    """Refuse a NaN or infinite value, naming its row (the sample's index)."""
    bad = np.flatnonzero(~np.isfinite(values))
    if bad.size:
        r = int(bad[0])
        raise DataError(f"{source}: row {r}, column {name!r}: expected a finite number, found "
                        f"{float(values[r])!r}")


@dataclass(frozen=True)
class Log:
    """One log, from the file to the estimators: motor signals in SI units, time on axis 0,
    and what is known about how they were taken.

    Parameters
    ----------
    time : ndarray, shape (N,)
        [s], increasing, uniformly sampled (N >= 2).
    current : ndarray, shape (N,)
        Motor current [A].
    position : ndarray of shape (N,), or None
        Motor position [rad] at ``t_k``; None for a rig without a motor encoder, whose
        ``sensors`` then hold at least one ``position_i`` (the motor-side methods refuse
        it, :meth:`motor_position`).
    velocity : ndarray, shape (N,), optional
        Motor velocity [rad/s] when logged.
    truth : mapping of str to ndarray, optional
        ``true_*`` columns (simulator ground truth), never used by estimators.
    sensors : mapping of str to ndarray, optional
        Measured columns beside the motor's, by name: ``shaft_torque_i`` [N·m],
        ``position_i`` [rad], ``load_torque_i`` [N·m].
    source : str, optional
        Where the log came from (file name), for messages.
    columns : tuple of str, optional
        Every column of the file, in file order.
    current_timing : {"held", "sampled"}, optional
        ``held`` (default): current k is the one applied over [t_k, t_k+1) (a drive's
        zero-order hold, and flexsense's simulator); the identifications then align it to
        the central differences as the mean of currents k−1 and k. ``sampled``: current k
        was measured at t_k together with the position (data loggers that sample both
        channels, such as the EMPS benchmark). Half a sample of skew is enough to bias
        friction and damping (docs/conventions.md, "What the paper leaves out", 5), so this is a property of the log.
    added_inertia : float, optional
        Known inertia added to the motor for this run [kg·m²] (0 for the plain run); a
        second run with a known added inertia resolves the scale of experiment 1.
    input : {"current", "torque"}, optional
        What ``current`` holds: the motor current [A] (default), or — from a log's
        ``torque`` column, a drive that logs its torque — the motor torque [N·m], which
        the estimators and identifications then take as it is (k_t is not used).
    preparation : mapping, optional
        What :func:`read_log` did to the files: ``join`` and ``resample`` reports
        (JSON-ready; empty for a file read as it is).

    Attributes
    ----------
    dt : float
        Mean sample interval [s], computed once from ``time``.

    Raises
    ------
    DataError
        Arrays of different shapes, fewer than two samples, an unknown timing or a negative
        added inertia.

    Examples
    --------
    >>> import numpy as np
    >>> from flexsense import Log
    >>> t = np.arange(1000) * 1e-3
    >>> log = Log(t, np.zeros_like(t), np.sin(t))
    >>> log.fs, log[100:].n_samples
    (1000.0, 900)
    """

    time: np.ndarray
    current: np.ndarray
    position: np.ndarray | None
    velocity: np.ndarray | None = None
    truth: Mapping[str, np.ndarray] = field(default_factory=lambda: MappingProxyType({}))
    sensors: Mapping[str, np.ndarray] = field(default_factory=lambda: MappingProxyType({}))
    source: str = "<memory>"
    columns: tuple[str, ...] = ()
    current_timing: CurrentTiming = "held"
    added_inertia: float = 0.0
    preparation: Mapping[str, Any] = field(default_factory=lambda: MappingProxyType({}),
                                           compare=False)
    input: str = "current"
    dt: float = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        t = _real(self.source, "time", self.time)
        if t.ndim != 1 or t.size < 2:
            raise DataError(f"{self.source}: time: expected shape (N,) with N >= 2, found "
                            f"{t.shape}")
        _finite(self.source, "time", t)
        check_increasing(t, self.source, first_row=0)
        step = float((t[-1] - t[0]) / (t.size - 1))
        jitter = np.abs(np.diff(t) - step) / step
        worst = int(np.argmax(jitter))
        check_jitter(self.source, t.size, float(t[0]), float(t[-1]), float(jitter[worst]),
                     worst + 1, JITTER_ADVICE)
        object.__setattr__(self, "time", t)
        names = (("current",) + (("position",) if self.position is not None else ())
                 + (("velocity",) if self.velocity is not None else ()))
        if self.position is None and not any(nm.startswith("position_") for nm in self.sensors):
            raise DataError(f"{self.source}: position: a log without a motor encoder needs an "
                            f"encoder on a chain mass (a position_i column)")
        for name in names:
            arr = _real(self.source, name, getattr(self, name))
            if arr.shape != t.shape:
                raise DataError(f"{self.source}: {name}: expected shape {t.shape}, found "
                                f"{arr.shape}")
            _finite(self.source, name, arr)
            object.__setattr__(self, name, arr)
        sensors = {}
        for key, values in self.sensors.items():
            arr = _real(self.source, key, values)
            _finite(self.source, key, arr)
            sensors[key] = arr
        object.__setattr__(self, "sensors", FrozenMapping(sensors))
        object.__setattr__(self, "truth", FrozenMapping(
            {key: _real(self.source, key, values) for key, values in self.truth.items()}))
        object.__setattr__(self, "preparation", FrozenMapping(self.preparation))
        if self.input not in INPUTS:
            raise DataError(f"{self.source}: input: expected 'current' or 'torque', found "
                            f"{self.input!r}")
        if self.current_timing not in CURRENT_TIMINGS:
            raise DataError(f"{self.source}: current_timing: expected 'held' or 'sampled', "
                            f"found {self.current_timing!r}")
        added = self.added_inertia
        if (isinstance(added, bool) or not isinstance(added, (int, float))
                or not math.isfinite(added) or added < 0):
            raise DataError(f"{self.source}: added_inertia: expected a number >= 0 [kg m^2], "
                            f"found {added!r}")
        object.__setattr__(self, "dt", float((t[-1] - t[0]) / (t.size - 1)))

    @property
    def n_samples(self) -> int:
        """Number of samples N."""
        return int(self.time.size)

    @property
    def has_velocity(self) -> bool:
        """Whether the log has a velocity column."""
        return self.velocity is not None

    @property
    def has_motor_encoder(self) -> bool:
        """Whether the log has a ``position`` column (an encoder on the motor)."""
        return self.position is not None

    def motor_position(self, who: str) -> np.ndarray:
        """The motor encoder's positions, for a method that needs them.

        Parameters
        ----------
        who : str
            The method, for the message.

        Returns
        -------
        ndarray, shape (N,)

        Raises
        ------
        DataError
            When the log has no motor encoder.
        """
        if self.position is None:
            encoders = ", ".join(nm for nm in self.sensors if nm.startswith("position_"))
            raise DataError(f"{self.source}: position: {who} needs the motor's encoder (a "
                            f"position column); this log has encoders on chain masses only "
                            f"({encoders})")
        return self.position

    @property
    def truth_names(self) -> tuple[str, ...]:
        """The ``true_*`` columns held (as :attr:`.SpooledLog.truth_names`)."""
        return tuple(self.truth)

    @property
    def sensor_names(self) -> tuple[str, ...]:
        """The sensor columns held (as :attr:`.SpooledLog.sensor_names`)."""
        return tuple(self.sensors)

    @property
    def fs(self) -> float:
        """Sampling rate [Hz]: (N − 1) / duration (the identifications' band is set from
        it, so it is computed this way and no other)."""
        return (self.time.size - 1) / float(self.time[-1] - self.time[0])

    def __getitem__(self, rows: slice) -> Log:
        """The same log over a contiguous range of rows (``log[3000:]``), truth included:
        read-only views of this log's checked arrays (a slice is not copied or checked
        again; the chunked estimators slice a long log thousands of times)."""
        if not isinstance(rows, slice) or rows.step not in (None, 1):
            raise TypeError(f"a log is indexed by a contiguous slice of rows, found {rows!r}")
        part = copy.copy(self)
        t = self.time[rows]
        if t.size < 2:
            raise DataError(f"{self.source}: time: expected shape (N,) with N >= 2, found "
                            f"{t.shape}")
        views = {"time": t, "current": self.current[rows],
                 "position": None if self.position is None else self.position[rows],
                 "velocity": None if self.velocity is None else self.velocity[rows],
                 "truth": FrozenMapping({k: v[rows] for k, v in self.truth.items()}),
                 "sensors": FrozenMapping({k: v[rows] for k, v in self.sensors.items()}),
                 "dt": float((t[-1] - t[0]) / (t.size - 1))}
        for name, value in views.items():
            object.__setattr__(part, name, value)
        return part


#: What the refusals of a jittering log and of a missing column advise.
JITTER_ADVICE = "; give --resample HZ to make it uniform"
MISSING_ADVICE = " (or --join the file that has it)"


def read_log(
    path: str | os.PathLike[str],
    *,
    columns: Mapping[str, str] | None = None,
    units: Mapping[str, str] | None = None,
    truth: bool = False,
    join: JoinSpec | None = None,
    resample: ResampleSpec | None = None,
) -> Log:
    """Read and validate a log (CSV, gzip CSV or Parquet), optionally joined with a second
    file on the same clock and resampled onto a uniform time base.

    Parameters
    ----------
    path : path-like
    columns : mapping, optional
        Canonical name -> name in the file(s), e.g. ``{"time": "t", "position_2": "second
        encoder"}``, for any column kind (:mod:`flexsense.io.columns`).
    units : mapping, optional
        Canonical name -> unit of the file(s), e.g. ``{"position": "deg", "load_torque_1":
        "kN m"}``; see :data:`UNITS`.
    truth : bool, optional
        Also parse the ``true_*`` columns into ``Log.truth`` (for evaluation; estimators
        never need them, so by default they are skipped, as are unknown columns).
    join : JoinSpec, optional
        A second file on the log's clock whose columns are interpolated onto the log's
        time base (:mod:`.merge`); the required columns may come from either file.
    resample : ResampleSpec, optional
        Put the log on a uniform grid at this rate (anti-aliased where it decimates); a
        jittering log needs it.

    Returns
    -------
    Log
        With what the join and the resampling did in ``preparation``.

    Raises
    ------
    DataError
        One message naming the file, the row or column, what was expected and found.

    Examples
    --------
    >>> import os, tempfile
    >>> import numpy as np
    >>> from flexsense import read_log
    >>> tmp = tempfile.TemporaryDirectory()
    >>> path = os.path.join(tmp.name, "run.csv")
    >>> t = np.arange(200) * 1e-3
    >>> table = np.column_stack([t, np.full(t.size, 0.1), np.degrees(t)])
    >>> np.savetxt(path, table, delimiter=",", header="t,i_m,qm_deg", comments="")
    >>> log = read_log(path, columns={"time": "t", "current": "i_m", "position": "qm_deg"},
    ...                units={"position": "deg"})
    >>> log.n_samples, round(log.fs), round(float(log.position[-1]), 6)
    (200, 1000, 0.199)
    >>> tmp.cleanup()
    """
    path = Path(path)
    source = str(path)
    plan = ColumnPlan.of(columns, units, truth)
    file_name = plan.file_name

    def table(where: Path, required: Required, hint: str = "") -> tuple[list[str], Table]:
        names, data = read_columns(where, required, plan.wanted, missing_hint=hint)
        cols = plan.canonical(data)
        plan.check_encoders(cols, str(where))
        time = cols.pop("time")
        return names, Table(str(where), time, cols)

    if join is None:
        names, main = table(path, plan.required, MISSING_ADVICE)
        plan.check_encoder(source, list(main.columns), names, MISSING_ADVICE)
        other = None
    else:
        names, main = table(path, {"time": file_name["time"]})
        other_names, other = table(Path(join.path), {"time": file_name["time"]})
        other = Table(other.source, other.time + join.offset, other.columns)
        check_increasing(other.time, other.source)
        if not any(c in main.columns or c in other.columns for c in ("current", "torque")):
            raise DataError(
                f"{source}: row 1: missing required column {file_name['current']!r} (current) "
                f"in {source} and in {other.source}; found columns: "
                f"{', '.join(names + other_names)}")
        plan.check_encoder(f"{source}", list(main.columns) + list(other.columns),
                           names + other_names, f" (in {source} and in {other.source})")
        names = names + [nm for nm in other_names if nm != file_name["time"]]
    if resample is None:
        sampling_report(main.time, source=source, jitter_advice=JITTER_ADVICE)
    else:
        check_increasing(main.time, source)
    time, cols, report = prepare(main, other, join, resample)
    if time.size < MIN_SAMPLES:
        raise DataError(f"{source}: expected at least {MIN_SAMPLES} samples after the join and "
                        f"resampling, found {time.size}")
    kind = "current" if "current" in cols else "torque"
    interpolated = resample is not None or (other is not None and kind in other.columns)
    if interpolated:
        report["current_timing"] = "sampled"  # an interpolated current is its value at t_k
    return Log(
        time=time,
        current=cols[kind],
        input=kind,
        position=cols.get("position"),
        velocity=cols.get("velocity"),
        truth=MappingProxyType({nm: v for nm, v in cols.items() if nm.startswith("true_")}),
        sensors=MappingProxyType({nm: v for nm, v in cols.items() if SENSOR_COLUMN.match(nm)}),
        source=source,
        columns=tuple(names),
        preparation=MappingProxyType(report),
        current_timing="sampled" if interpolated else "held",
    )


def read_signal(path: str | os.PathLike[str]) -> tuple[np.ndarray, np.ndarray]:
    """Read an excitation file (columns ``time`` [s], ``current`` [A]), as ``excite`` writes.

    Parameters
    ----------
    path : path-like

    Returns
    -------
    time, current : ndarray, shape (N,)
    """
    path = Path(path)
    _, data = read_columns(path, {"time": "time", "current": "current"},
                          lambda nm: nm in ("time", "current"))
    sampling_report(data["time"], source=str(path))
    return data["time"], data["current"]


def log_from_simulation(result: SimulationResult, *, source: str = "<simulation>",
                        sensors: Sequence[str] = (),
                        encoder_resolution: float = DEFAULT_ENCODER_RESOLUTION) -> Log:
    """The log a rig would record in ``result`` (no velocity column), with its truth.

    Parameters
    ----------
    result : SimulationResult
    source : str, optional
        Name for messages.
    sensors : sequence of str, optional
        Extra measured columns to record: ``shaft_torque_i`` (spring i's true torque, an
        ideal transducer), ``position_i`` (mass i's angle through an encoder),
        ``load_torque_i`` (the whole external torque on mass i, as a known load).
    encoder_resolution : float, optional
        Quantum of the ``position_i`` encoders [rad] (default the simulator's; 0: exact).

    Returns
    -------
    Log
        Time, current and position (and the sensors asked for), with the ``true_*``
        columns in ``truth``.

    Raises
    ------
    ConfigError
        A sensor that is not a ``shaft_torque_i`` or ``position_i`` of the simulated chain.
    """
    truth = result.truth()
    shafts = result.shaft_torques()
    q = encoder_resolution
    measured = {}
    for name, (kind, i) in sensor_targets(sensors, shafts.shape[1], "sensors").items():
        if kind == "shaft_torque":
            measured[name] = shafts[:, i - 1].copy()
        elif kind == "load_torque":  # all the external torque on the mass, known
            measured[name] = result.tau_ext[:, i - 1].copy()
        else:  # an encoder like the motor's
            measured[name] = q * np.floor(result.theta[:, i] / q + 0.5) if q > 0 else result.theta[:, i].copy()
    return Log(
        time=result.time,
        current=result.current,
        position=result.position,
        velocity=None,
        truth=MappingProxyType(truth),
        sensors=MappingProxyType(measured),
        source=source,
        columns=("time", "current", "position") + tuple(measured) + tuple(truth),
    )


def write_log(path: str | os.PathLike[str], log: Log) -> None:
    """Write ``log`` (SI units, with its truth columns) as CSV, atomically.

    Parameters
    ----------
    path : path-like
        The CSV file to write (replaced atomically).
    log : Log
    """
    cols: dict[str, np.ndarray] = {"time": log.time, log.input: log.current}
    if log.position is not None:
        cols["position"] = log.position
    if log.velocity is not None:
        cols["velocity"] = log.velocity
    cols.update(log.sensors)
    cols.update(log.truth)
    write_table(path, cols)
