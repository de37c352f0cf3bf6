"""Plant TOML files (SI units); the schema (docs/plant-files.md).

::

    [actuator]
    inertia = 2.09e-5          # J_mo, kg m^2
    torque_constant = 0.0406   # k_to, N m / A
    viscous_friction = 0.0     # B_m, N m s / rad   (optional; or per direction:
    coulomb_friction = 0.0     # F_c, N m            { positive = …, negative = … })
    offset = 0.0               # constant load torque, N m (optional)
    [chain]                    # optional; absent = actuator alone
    inertias = [5.1529e-4, 5.1529e-4, 6.1927e-4]
    stiffness = 1.2            # one value (uniform) or a list of n
    damping = 0.004            # one value or a list of n
    ground_damping = 0.0       # viscous friction of each mass to the frame (optional)
    ground_coulomb = 0.0       # Coulomb friction of each mass to the frame, N m (optional)
    gear_ratios = 1.0          # spring i: speed of mass i-1 / speed of mass i (optional)
    [observer]                 # optional
    g_dist = 100.0             # rad/s
    g_ref = 100.0              # rad/s

Unknown keys are errors (a typo must not be silently ignored). Files are parsed with
:mod:`tomllib`, which only builds data: nothing in a plant file is evaluated. Values are
written with ``repr``, so write → read gives the same floats.
"""

from __future__ import annotations

import difflib
import os
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ..errors import ConfigError, DataError
from ..plant.parameters import Actuator, Chain, Directional, ObserverGains, Plant, check_nonnegative
from ..plant.presets import PRESETS
from .atomic import atomic_write_text
from .tables import check_regular_file

__all__ = ["read_plant", "read_toml", "write_plant", "plant_to_toml", "plant_from_mapping", "load_plant"]

_SCHEMA: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    # table: (required keys, optional keys)
    "actuator": (("inertia", "torque_constant"),
                 ("viscous_friction", "coulomb_friction", "offset")),
    "chain": (("inertias", "stiffness", "damping"),
              ("ground_damping", "ground_coulomb", "gear_ratios")),
    "observer": ((), ("g_dist", "g_ref")),
}


def _unknown(where: str, key: str, allowed: tuple[str, ...]) -> ConfigError:
    close = difflib.get_close_matches(key, allowed, n=1)
    hint = f" (did you mean {close[0]!r}?)" if close else ""
    return ConfigError(
        f"{where}: unknown key {key!r}{hint}; expected one of: {', '.join(allowed)}"
    )


def plant_from_mapping(doc: Mapping[str, Any], *, source: str = "<plant>") -> Plant:
    """Build a :class:`Plant` from parsed TOML data, checking every key.

    Parameters
    ----------
    doc : mapping
        Parsed TOML (tables ``actuator``, ``chain``, ``observer``).
    source : str, optional
        Name for messages.

    Returns
    -------
    Plant

    Raises
    ------
    ConfigError
        Naming ``source``, the table and key, the rule and the value found.
    """
    for table in doc:
        if table not in _SCHEMA:
            raise _unknown(source, table, tuple(_SCHEMA))
    if "actuator" not in doc:
        raise ConfigError(f"{source}: missing table [actuator]")
    parts: dict[str, dict[str, Any]] = {}
    for table, (required, optional) in _SCHEMA.items():
        if table not in doc:
            continue
        body = doc[table]
        if not isinstance(body, Mapping):
            raise ConfigError(f"{source}: {table}: expected a table [{table}], found {body!r}")
        for key in body:
            if key not in required + optional:
                raise _unknown(f"{source}: [{table}]", key, required + optional)
        for key in required:
            if key not in body:
                raise ConfigError(f"{source}: [{table}]: missing required key {key!r}")
        parts[table] = dict(body)
    try:
        actuator = _actuator(parts["actuator"])
        chain = None
        if "chain" in parts:
            c = parts["chain"]
            if not isinstance(c["inertias"], list):
                raise ConfigError(
                    f"chain.inertias: expected a list of inertias, found {c['inertias']!r}"
                )
            chain = Chain(inertias=tuple(c["inertias"]), stiffness=c["stiffness"],
                          damping=c["damping"], ground_damping=c.get("ground_damping", 0.0),
                          gear_ratios=c.get("gear_ratios", 1.0),
                          ground_coulomb=c.get("ground_coulomb", 0.0))
        observer = ObserverGains(**parts.get("observer", {}))
    except ConfigError as exc:
        raise ConfigError(f"{source}: {exc}") from None
    return Plant(actuator=actuator, chain=chain, observer=observer)


def _actuator(body: dict[str, Any]) -> Actuator:
    """The [actuator] table; a friction may be a table ``{positive, negative}``."""
    keys = dict(body)
    for name in ("viscous_friction", "coulomb_friction"):
        value = keys.get(name)
        if isinstance(value, Mapping):
            extra = sorted(set(value) - {"positive", "negative"})
            missing = sorted({"positive", "negative"} - set(value))
            if extra or missing:
                raise ConfigError(
                    f"actuator.{name}: expected a number or {{ positive = …, negative = … }}, "
                    f"found the keys {sorted(value)}")
            pair = (value["positive"], value["negative"])
            for side, v in zip(("positive", "negative"), pair):
                check_nonnegative("actuator", f"{name}.{side}", v)
            keys[name.replace("_friction", "_directions")] = Directional(*map(float, pair))
            del keys[name]
    return Actuator(**keys)


def _friction(value: float, directions: Directional | None) -> str:
    if directions is None:
        return repr(value)
    return f"{{ positive = {directions.positive!r}, negative = {directions.negative!r} }}"


def read_plant(path: str | os.PathLike[str]) -> Plant:
    """Read a plant TOML file.

    Parameters
    ----------
    path : path-like

    Returns
    -------
    Plant

    Raises
    ------
    ConfigError
        Missing file, TOML syntax error (with its line), unknown key, invalid value.
    """
    return plant_from_mapping(read_toml(path), source=str(path))


#: The largest TOML file read [bytes]: a jobs file of 100,000 jobs is some 10 MB.
MAX_TOML_BYTES = 64 << 20


def read_toml(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Parse a TOML file into plain data (``tomllib``: nothing in it is evaluated).

    Parameters
    ----------
    path : path-like

    Returns
    -------
    dict

    Raises
    ------
    ConfigError
        Missing file, not a regular file, larger than :data:`MAX_TOML_BYTES`, binary data,
        nesting too deep, or a TOML syntax error (with its line).
    """
    p = Path(path)
    try:
        check_regular_file(p, str(p), "a TOML file")
        if p.stat().st_size > MAX_TOML_BYTES:
            raise ConfigError(f"{p}: {p.stat().st_size} bytes, expected a TOML file of at most "
                              f"{MAX_TOML_BYTES} (a plant or jobs file is a few kB)")
        raw = p.read_bytes()
    except DataError as exc:
        raise ConfigError(str(exc)) from None
    except OSError as exc:
        raise ConfigError(f"{p}: cannot read ({exc.strerror})") from None
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{p}: byte {exc.start}: expected UTF-8 text, found binary data") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{p}: TOML syntax error: {exc}") from None
    except RecursionError:
        raise ConfigError(f"{p}: arrays or tables nested too deeply to read (a plant or jobs "
                          f"file nests two levels)") from None


def _value(v: float | tuple[float, ...]) -> str:
    if isinstance(v, tuple):
        if len(set(v)) == 1:
            return repr(v[0])
        return "[" + ", ".join(repr(x) for x in v) + "]"
    return repr(v)


def plant_to_toml(plant: Plant) -> str:
    """The TOML text of ``plant`` (a uniform chain is written with scalar k and c).

    Parameters
    ----------
    plant : Plant

    Returns
    -------
    str
    """
    a = plant.actuator
    lines = [
        "[actuator]",
        f"inertia = {a.inertia!r}",
        f"torque_constant = {a.torque_constant!r}",
        f"viscous_friction = {_friction(a.viscous_friction, a.viscous_directions)}",
        f"coulomb_friction = {_friction(a.coulomb_friction, a.coulomb_directions)}",
        f"offset = {a.offset!r}",
    ]
    if plant.chain is not None:
        c = plant.chain
        lines += [
            "",
            "[chain]",
            "inertias = [" + ", ".join(repr(x) for x in c.inertias) + "]",
            f"stiffness = {_value(c.stiffness)}",
            f"damping = {_value(c.damping)}",
        ]
        if any(c.ground_damping):
            lines.append(f"ground_damping = {_value(c.ground_damping)}")
        if c.has_ground_coulomb:
            lines.append(f"ground_coulomb = {_value(c.ground_coulomb)}")
        if c.is_geared:
            lines.append(f"gear_ratios = {_value(c.gear_ratios)}")
    lines += ["", "[observer]", f"g_dist = {plant.observer.g_dist!r}",
              f"g_ref = {plant.observer.g_ref!r}"]
    return "\n".join(lines) + "\n"


def write_plant(path: str | os.PathLike[str], plant: Plant) -> None:
    """Write ``plant`` as TOML, atomically.

    Parameters
    ----------
    path : path-like
        The TOML file to write (replaced atomically).
    plant : Plant
    """
    text = plant_to_toml(plant)
    atomic_write_text(path, text)


def load_plant(spec: str | os.PathLike[str]) -> Plant:
    """A plant from a preset name (``table1``, …) or a TOML file path.

    A name that is both a preset and an existing file is read as the file.

    Parameters
    ----------
    spec : str or path-like
        A preset name (:data:`~flexsense.PRESETS`) or a plant TOML file.

    Returns
    -------
    Plant

    Raises
    ------
    ConfigError
        Neither an existing file nor a preset, or a plant file that breaks the schema.

    Examples
    --------
    >>> from flexsense import load_plant
    >>> load_plant("table1").n_masses
    3
    """
    p = Path(spec)
    if p.exists():
        return read_plant(p)
    if str(spec) in PRESETS:
        return PRESETS[str(spec)]
    raise ConfigError(
        f"{spec}: no such plant file, and not a preset (presets: {', '.join(sorted(PRESETS))})"
    )
