"""Exception hierarchy of flexsense.

Every error the toolkit raises on purpose derives from :class:`FlexsenseError` and also
from the built-in exception a Python user would expect, so ``except ValueError`` keeps
working (the same pattern as python-control's exceptions).

The command line maps them to exit codes (docs/bad-input.md, "What a bad input gets"):
``DataError``,
``ConfigError`` and ``DesignError`` exit 3, ``UsageError`` (options of a command that do
not go together) exits 2, ``IdentificationError`` and ``NumericalError`` exit 4.
"""

from __future__ import annotations

__all__ = [
    "FlexsenseError",
    "DataError",
    "ConfigError",
    "UsageError",
    "DesignError",
    "ObserverDesignError",
    "IdentificationError",
    "NumericalError",
]


class FlexsenseError(Exception):
    """Base class of every error raised by flexsense on purpose."""


class DataError(FlexsenseError, ValueError):
    """A log or an array does not satisfy the data contract (shape, values, sampling)."""


class ConfigError(FlexsenseError, ValueError):
    """A parameter, a plant file or an option is invalid."""


class UsageError(ConfigError):
    """A command's options that do not go together (a usage error: exit 2)."""


class DesignError(FlexsenseError, ValueError):
    """An excitation or an observer cannot be designed as asked (infeasible limits, bands)."""


class ObserverDesignError(DesignError):
    """Observer gains or filter settings that give no stable discrete observer."""


class IdentificationError(FlexsenseError, RuntimeError):
    """An identification could not produce a trustworthy estimate (rank, solver status)."""


class NumericalError(FlexsenseError, ArithmeticError):
    """A computation diverged or overflowed (an estimate or a simulation that is not
    finite): nothing is written, and the message says what diverged and where."""
