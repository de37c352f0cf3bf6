"""Which columns of a file a log reads, under which canonical names, in which units.

Every column kind the log record knows has a canonical name: ``time``, ``current``,
``torque`` (the motor's input), ``position`` and ``velocity`` (the motor's encoder), the
chain's sensors ``position_i``, ``shaft_torque_i`` and ``load_torque_i``
(:data:`flexsense.io.sensors.SENSOR_COLUMN`) and the truth columns ``true_*``. A file
whose columns carry those names is read as it is. Otherwise ``columns`` maps canonical
names to the file's own (``{"position_2": "second encoder", "true_tau_ext_0":
"true_tau_ext"}``; any name the file has, spaces included), and ``units`` gives each
canonical column its unit (``{"position_2": "deg", "load_torque_4": "kN m"}``, tables in
:data:`UNITS` by kind). A file column mapped to a canonical name is read under that name
only, and a canonical name mapped to another column ignores the file's column of that
name: after ``columns={"position_2": "position_7"}`` the file's ``position_7`` is the
lumped plant's ``position_2``, not an encoder on mass 7.
"""

from __future__ import annotations

import difflib
import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np

from ..errors import DataError
from .encoder_steps import check_encoder_steps
from .sensors import SENSOR_COLUMN

__all__ = ["ColumnPlan", "UNITS", "REQUIRED", "OPTIONAL", "MOTOR_ENCODER_ADVICE", "unit_kind"]

REQUIRED = ("time", "current", "position")
OPTIONAL = ("velocity", "torque")
#: What a log must hold besides its time: the motor's input, and the motor's encoder or one
#: on a chain mass.
MOTOR_ENCODER_ADVICE = " or an encoder on a chain mass ('position_1', …)"
#: A truth column's name (``true_tau_ext_2``, ``true_theta_1``).
TRUTH_COLUMN = re.compile(r"^true_\w+$")

UNITS: Mapping[str, Mapping[str, float]] = MappingProxyType(
    {
        "time": MappingProxyType({"s": 1.0, "ms": 1e-3, "us": 1e-6}),
        "current": MappingProxyType({"A": 1.0, "mA": 1e-3}),
        "position": MappingProxyType(
            {"rad": 1.0, "mrad": 1e-3, "deg": math.pi / 180.0, "rev": 2.0 * math.pi,
             "m": 1.0, "mm": 1e-3, "um": 1e-6}
        ),
        "velocity": MappingProxyType(
            {"rad/s": 1.0, "deg/s": math.pi / 180.0, "rpm": 2.0 * math.pi / 60.0,
             "rev/s": 2.0 * math.pi, "m/s": 1.0, "mm/s": 1e-3}
        ),
        "torque": MappingProxyType(
            {"N m": 1.0, "Nm": 1.0, "mN m": 1e-3, "mNm": 1e-3, "N mm": 1e-3, "Nmm": 1e-3,
             "kN m": 1e3, "kNm": 1e3, "N": 1.0, "kN": 1e3}
        ),
    }
)

_KINDS = ("position", "shaft_torque", "load_torque")


def unit_kind(name: str) -> str | None:
    """The unit table (:data:`UNITS`) of canonical column ``name``; None for a name that
    is not one.

    Parameters
    ----------
    name : str

    Returns
    -------
    str or None
    """
    if name in ("time", "current", "velocity", "position", "torque"):
        return name
    match = SENSOR_COLUMN.match(name)
    if match:
        return "position" if match.group(1) == "position" else "torque"
    if TRUTH_COLUMN.match(name):
        return "position" if name.startswith("true_theta") else "torque"
    return None


def _suggest(key: str) -> str:
    """Close canonical names for an unknown ``key`` (``position2`` → ``position_2``)."""
    digits = re.findall(r"\d+", key) or ["1"]
    known = list(REQUIRED + OPTIONAL) + [f"{k}_{digits[-1]}" for k in _KINDS] \
        + [f"true_tau_ext_{digits[-1]}"]
    close = difflib.get_close_matches(key, known, n=3, cutoff=0.6)
    return f"; did you mean {' or '.join(repr(c) for c in close)}?" if close else ""


def _parse_map(option: str, mapping: Mapping[str, str] | None) -> dict[str, str]:
    out = dict(mapping or {})
    for key in out:
        if unit_kind(key) is None:
            raise DataError(
                f"--{option}: unknown column {key!r}{_suggest(key)} expected one of: "
                + ", ".join(REQUIRED + OPTIONAL)
                + ", position_i, shaft_torque_i, load_torque_i, true_*")
    return out


def _scales(units: Mapping[str, str] | None) -> dict[str, float]:
    scale = {}
    for key, unit in _parse_map("units", units).items():
        table = UNITS[unit_kind(key) or key]
        if unit not in table:
            raise DataError(
                f"--units: unknown unit {unit!r} for {key}; expected one of: " + ", ".join(table)
            )
        scale[key] = table[unit]
    return scale


@dataclass(frozen=True)
class ColumnPlan:
    """Which columns of a file to read and how to bring them to canonical names in SI
    units (from the ``columns`` and ``units`` maps of :func:`flexsense.read_log`).

    Attributes
    ----------
    file_name : mapping of str to str
        Canonical name → the file's name, for time, current, position, velocity and torque.
    mapped : mapping of str to str
        Canonical name → the file's name, for the sensor and truth columns ``columns``
        names.
    scale : mapping of str to float
        Canonical name → factor to SI.
    truth : bool
        Also read the ``true_*`` columns.
    """

    file_name: Mapping[str, str]
    mapped: Mapping[str, str]
    scale: Mapping[str, float]
    truth: bool

    @classmethod
    def of(cls, columns: Mapping[str, str] | None, units: Mapping[str, str] | None,
           truth: bool) -> ColumnPlan:
        """The plan of :func:`flexsense.read_log`'s arguments.

        Parameters
        ----------
        columns, units : mapping or None
        truth : bool

        Returns
        -------
        ColumnPlan

        Raises
        ------
        DataError
            An unknown canonical name or unit, or one file column given for two names.
        """
        colmap = _parse_map("columns", columns)
        seen: dict[str, str] = {}
        for canon, file in colmap.items():
            if file in seen:
                raise DataError(f"--columns: the file's column {file!r} is given for both "
                                f"{seen[file]} and {canon}")
            seen[file] = canon
        core = REQUIRED + OPTIONAL
        return cls({c: colmap.get(c, c) for c in core},
                   {c: f for c, f in colmap.items() if c not in core}, _scales(units), truth)

    @property
    def required(self) -> dict[str, str | tuple[str, ...]]:
        """Canonical → file name of the required columns (the current's alternative, the
        torque, beside it; the position is checked by :meth:`check_encoder`, as a chain
        encoder may stand in for it)."""
        return {"time": self.file_name["time"],
                "current": (self.file_name["current"], self.file_name["torque"])}

    def check_encoder(self, source: str, found: Sequence[str], names: Sequence[str],
                      hint: str = "") -> None:
        """Refuse a log with neither the motor's encoder nor one on a chain mass, or
        without a column that ``columns`` named.

        Parameters
        ----------
        source : str
            The file, for the message.
        found : sequence of str
            The canonical columns read.
        names : sequence of str
            The file's columns, for the message.
        hint : str, optional
            Appended to the message.

        Raises
        ------
        DataError
        """
        for canon, file in self.mapped.items():
            if canon not in found and (self.truth or not canon.startswith("true_")):
                raise DataError(f"{source}: row 1: missing column {file!r} ({canon}, as "
                                f"--columns names it); found columns: {', '.join(names)}"
                                f"{hint}")
        if "position" not in found and not any(nm.startswith("position_") for nm in found):
            raise DataError(f"{source}: row 1: missing required column "
                            f"{self.file_name['position']!r} (position){MOTOR_ENCODER_ADVICE}; "
                            f"found columns: {', '.join(names)}{hint}")

    def file_column(self, canon: str) -> str:
        """The file's name of canonical column ``canon``, for messages.

        Parameters
        ----------
        canon : str

        Returns
        -------
        str
        """
        return {**self.file_name, **self.mapped}.get(canon, canon)

    def check_encoders(self, cols: Mapping[str, np.ndarray], source: str,
                       first_row: int = 2) -> None:
        """Refuse an encoder column with a glitch or a stuck stretch
        (:func:`flexsense.io.encoder_steps.check_encoder_steps`).

        Parameters
        ----------
        cols : mapping of str to ndarray
            By canonical name.
        source : str
        first_row : int, optional
            The file row of the columns' first value.

        Raises
        ------
        DataError
        """
        for canon, values in cols.items():
            if canon == "position" or (canon.startswith("position_")
                                       and SENSOR_COLUMN.match(canon)):
                check_encoder_steps(values, self.file_column(canon), source, first_row)

    def _literal(self, name: str) -> bool:
        """A file column read under its own name: a sensor's or (when read) a truth
        column's, neither mapped from nor shadowed by ``columns``."""
        if name in self.mapped or name in self.mapped.values():
            return False
        return bool(SENSOR_COLUMN.match(name)) or (self.truth and name.startswith("true_"))

    def wanted(self, name: str) -> bool:
        """Whether the file's column ``name`` is read.

        Parameters
        ----------
        name : str

        Returns
        -------
        bool
        """
        return (name in self.file_name.values() or self._literal(name)
                or any(f == name and (self.truth or not c.startswith("true_"))
                       for c, f in self.mapped.items()))

    def canonical(self, data: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        """The file's columns under canonical names, in SI units.

        Parameters
        ----------
        data : mapping of str to ndarray
            By the file's names.

        Returns
        -------
        dict of str to ndarray
        """
        named = {**self.file_name, **self.mapped}
        named.update({nm: nm for nm in data if self._literal(nm)})
        cols = {}
        for canon, file in named.items():
            if file in data and (self.truth or not canon.startswith("true_")):
                v = data[file]
                cols[canon] = v * self.scale[canon] if canon in self.scale else v
        return cols
