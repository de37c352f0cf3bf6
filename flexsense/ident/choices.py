"""The choices the actuator identification offers, here so that the option records and
the command line can check them without loading the solvers."""

from __future__ import annotations

__all__ = ["FRICTIONS", "METHODS"]

#: Coulomb friction the same both ways, or one value per direction.
FRICTIONS = ("symmetric", "asymmetric")
#: The regression (``lsq``), the output-error fit (``model``), or the one the log suits.
METHODS = ("auto", "lsq", "model")
