"""The number checks every frozen record of the plant shares: a finite number, > 0 or
>= 0, as a float, or a ConfigError naming the record's field."""

from __future__ import annotations

import math

import numpy as np

from ..errors import ConfigError

__all__ = ["check_finite", "check_positive", "check_nonnegative"]


def check_finite(owner: str, name: str, value: object) -> float:
    """``value`` as a float if it is a finite number, else a ConfigError naming
    ``owner.name``.

    Parameters
    ----------
    owner, name : str
        The record and field, for the message (``chain.stiffness[2]``).
    value : object

    Returns
    -------
    float

    Raises
    ------
    ConfigError
        Not a number (bools included), or not finite.
    """
    if isinstance(value, np.ndarray) and value.ndim == 0:  # a 0-d array is a number
        value = value[()]
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer,
                                                                     np.floating)):
        raise ConfigError(f"{owner}.{name}: expected a number, found {value!r}")
    try:
        value = float(value)
    except OverflowError:  # an integer of hundreds of digits
        raise ConfigError(f"{owner}.{name}: expected a finite number, found an integer of "
                          f"{len(str(abs(value)))} digits") from None
    if not math.isfinite(value):
        raise ConfigError(f"{owner}.{name}: expected a finite number, found {value!r}")
    return value


def check_positive(owner: str, name: str, value: object) -> float:
    """``value`` as a float if it is a finite number > 0, else a ConfigError naming
    ``owner.name`` (shared by every frozen record's validation).

    Parameters
    ----------
    owner, name : str
        The record and field, for the message.
    value : object

    Returns
    -------
    float

    Raises
    ------
    ConfigError
        Not a finite number, or not > 0.
    """
    v = check_finite(owner, name, value)
    if v <= 0.0:
        raise ConfigError(f"{owner}.{name}: must be > 0, found {v!r}")
    return v


def check_nonnegative(owner: str, name: str, value: object) -> float:
    """``value`` as a float if it is a finite number >= 0, else a ConfigError.

    Parameters
    ----------
    owner, name : str
        The record and field, for the message.
    value : object

    Returns
    -------
    float

    Raises
    ------
    ConfigError
        Not a finite number, or negative.
    """
    v = check_finite(owner, name, value)
    if v < 0.0:
        raise ConfigError(f"{owner}.{name}: must be >= 0, found {v!r}")
    return v
