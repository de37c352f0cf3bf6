"""Plain data from result records: the one ``to_dict()`` that the frozen result types share.

A result record is a frozen dataclass; :class:`Record` gives it ``to_dict()``, which turns
its fields into JSON-ready data: arrays and tuples become lists, mappings dicts with string
keys, nested records dicts, numpy scalars Python numbers, and non-finite floats None (JSON
has no NaN). Types with a contract of their own (the ``identify --json`` object) override it.
"""

from __future__ import annotations

import dataclasses
import enum
import json
import math
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["Record", "Finding", "FrozenMapping", "plain", "json_document"]


class FrozenMapping(Mapping[str, Any]):
    """A read-only mapping of its own (a copy of what it is given) that pickles, unlike
    ``types.MappingProxyType``: a record's mapping fields, sent to a worker process.

    Parameters
    ----------
    data : mapping or iterable of (str, object), optional

    Examples
    --------
    >>> from flexsense.records import FrozenMapping
    >>> m = FrozenMapping({"k": 1.2})
    >>> m["k"], dict(m) == {"k": 1.2}
    (1.2, True)
    """

    def __init__(self, data: Mapping[str, Any] | Any = ()) -> None:
        self._data = dict(data)

    def __getitem__(self, key: str) -> Any:
        return self._data[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self._data)

    def __len__(self) -> int:
        return len(self._data)

    def __repr__(self) -> str:
        return f"FrozenMapping({self._data!r})"

    def __reduce__(self) -> tuple[type, tuple[dict[str, Any]]]:
        return FrozenMapping, (self._data,)


def plain(value: Any) -> Any:
    """``value`` as JSON-ready data (see the module notes).

    Parameters
    ----------
    value : object
        A number, string, bool, None, array, sequence, mapping or dataclass instance.

    Returns
    -------
    object
        Built of dict, list, str, int, float, bool and None only.

    Raises
    ------
    TypeError
        For a value of any other type (a callable, a file, ...).

    Examples
    --------
    >>> import numpy as np
    >>> from flexsense.records import plain
    >>> plain({"a": np.array([1.0, np.nan]), "b": (1, 2)})
    {'a': [1.0, None], 'b': [1, 2]}
    """
    if value is None or isinstance(value, (bool, str)):
        return value
    if isinstance(value, enum.Enum):
        return plain(value.value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        x = float(value)
        return x if math.isfinite(x) else None
    if isinstance(value, (complex, np.complexfloating)):
        return [plain(value.real), plain(value.imag)]
    if isinstance(value, np.ndarray):
        return [plain(v) for v in value.tolist()] if value.ndim else plain(value.item())
    if isinstance(value, Mapping):
        return {str(k): plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    if isinstance(value, Record):
        return value.to_dict()
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: plain(getattr(value, f.name)) for f in dataclasses.fields(value)}
    raise TypeError(f"no plain-data form for {type(value).__name__}")


class Record:
    """Mixin of the frozen result dataclasses: ``to_dict()`` of every field."""

    def to_dict(self) -> dict[str, Any]:
        """The record as JSON-ready data (see :func:`plain`).

        Returns
        -------
        dict
            Field name → plain data.

        Raises
        ------
        TypeError
            On a subclass that is not a dataclass, or a field without a plain-data form.
        """
        if not dataclasses.is_dataclass(self):
            raise TypeError(f"{type(self).__name__} is not a dataclass")
        return {f.name: plain(getattr(self, f.name)) for f in dataclasses.fields(self)}


@dataclass(frozen=True)
class Finding(Record):
    """A warning or a note: a code a script tests (the check or the part it comes from) and
    the message a user reads; printed as ``code: message``, in JSON ``{"code", "message"}``.

    Attributes
    ----------
    code : str
        A name such as ``plant_agreement``, ``tuning`` or ``encoder``.
    message : str
        What was found and what to do.

    Examples
    --------
    >>> from flexsense.records import Finding
    >>> str(Finding("tuning", "give --torque-intensity"))
    'tuning: give --torque-intensity'
    """

    code: str
    message: str

    def __str__(self) -> str:
        return f"{self.code}: {self.message}"

    @classmethod
    def of(cls, value: Any) -> Finding:
        """A finding from what a JSON document holds: ``{"code", "message"}``, a finding,
        or a ``code: message`` line.

        Parameters
        ----------
        value : mapping, Finding or str

        Returns
        -------
        Finding
        """
        if isinstance(value, Finding):
            return value
        if isinstance(value, Mapping):
            return cls(str(value.get("code", "")), str(value.get("message", "")))
        code, _, message = str(value).partition(": ")
        return cls(code, message)


def json_document(doc: Mapping[str, Any]) -> str:
    """``doc`` as indented JSON text ending in a newline, through :func:`plain` (a NaN or an
    infinity anywhere becomes null: one non-finite figure never costs the whole document).

    Parameters
    ----------
    doc : mapping

    Returns
    -------
    str

    Examples
    --------
    >>> from flexsense.records import json_document
    >>> print(json_document({"nrmse": float("nan")}), end="")
    {
      "nrmse": null
    }
    """
    return json.dumps(plain(doc), indent=2, allow_nan=False) + "\n"
