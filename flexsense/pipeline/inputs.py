"""What a log's columns mean for the plant: the input it gives (a current, or the motor
torque itself) and the chain its truth columns describe. The identification and the
estimation steps both read them here, so neither loads the other's solvers."""

from __future__ import annotations

import re
from dataclasses import replace

from ..errors import DataError
from ..io import LogSource
from ..plant import Plant

__all__ = ["check_truth_matches", "plant_for_input", "torque_input", "TRUE_INDEXED"]

#: A truth column of a mass: ``true_theta_i``, ``true_omega_i``, ``true_tau_ext_i``.
TRUE_INDEXED = re.compile(r"^true_(theta|omega|tau_ext)_(\d+)$")


def plant_for_input(plant: Plant, log: LogSource) -> Plant:
    """The plant the estimators and the chain identifications see for ``log``: ``plant``
    itself for a current, or with k_t = 1 for a log of the motor torque (``torque``
    column), so that ``k_t i`` is the logged torque.

    Parameters
    ----------
    plant : Plant
    log : Log or SpooledLog

    Returns
    -------
    Plant
    """
    return plant if log.input != "torque" else torque_input(plant)


def torque_input(plant: Plant) -> Plant:
    """``plant`` for a drive that gives its motor torque instead of the current: k_t = 1,
    so that ``k_t i`` is the torque.

    Parameters
    ----------
    plant : Plant

    Returns
    -------
    Plant
    """
    return replace(plant, actuator=replace(plant.actuator, torque_constant=1.0))


def check_truth_matches(log: LogSource, plant: Plant) -> None:
    """A log's ``true_*_i`` columns must belong to a chain of the plant's length.

    Parameters
    ----------
    log : Log or SpooledLog
    plant : Plant

    Raises
    ------
    DataError
        When they do not.
    """
    n = plant.n_masses
    masses = {int(m.group(2)) for c in log.columns if (m := TRUE_INDEXED.match(c))}
    thetas = {int(m.group(2)) for c in log.columns
              if (m := TRUE_INDEXED.match(c)) and m.group(1) == "theta"}
    if (masses and max(masses) > n) or (thetas and thetas != set(range(1, n + 1))):
        found = max(masses | thetas)
        raise DataError(
            f"{log.source}: the log's true_* columns describe a chain of {found} mass(es), "
            f"the plant has {n}; use the plant the log was made with"
        )
