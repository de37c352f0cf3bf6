"""The sensor columns beside the motor's, and what each measures on a plant."""

from __future__ import annotations

import re
from collections.abc import Sequence

from ..errors import ConfigError

__all__ = ["SENSOR_COLUMN", "sensor_targets"]

#: A sensor's column beside the motor's: ``shaft_torque_i``, a torque transducer on spring i
#: (joining mass i−1 to i), ``position_i``, an encoder on chain mass i, or
#: ``load_torque_i``, a known (measured) torque on chain mass i.
SENSOR_COLUMN = re.compile(r"^(shaft_torque|position|load_torque)_(\d+)$")


def sensor_targets(names: Sequence[str], n_masses: int, where: str) -> dict[str, tuple[str, int]]:
    """What each sensor column measures: ``("shaft_torque", spring)``, ``("position",
    mass)`` or ``("load_torque", mass)``, checked against the plant's springs and masses
    (both 1..n).

    Parameters
    ----------
    names : sequence of str
    n_masses : int
        Chain masses (and springs) of the plant.
    where : str
        The option or file, for the message.

    Returns
    -------
    dict of str to (str, int)

    Raises
    ------
    ConfigError
        A name that is not a sensor of one of the plant's springs or masses.
    """
    out = {}
    have = f"1..{n_masses}" if n_masses else "none (no chain)"
    for name in names:
        match = SENSOR_COLUMN.match(name)
        if match is None or not 1 <= int(match.group(2)) <= n_masses:
            what = {"position": "an encoder on a chain mass", "load_torque": "a load on a chain "
                    "mass"}.get(name.rsplit("_", 1)[0], "a torque transducer")
            raise ConfigError(f"{where}: {name!r} is not {what} of this plant; its springs and "
                              f"chain masses are {have} (shaft_torque_i, position_i, "
                              f"load_torque_i)")
        out[name] = (match.group(1), int(match.group(2)))
    return out
