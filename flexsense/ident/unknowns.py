"""The chain fits' unknowns: which parameters are free, as log-scales of families.

A free family (``stiffness``, ``damping``, ``ground_damping``, ``inertias``; see
:class:`.anchored.Family`) is a set of directions, each moving some of its elements
together: one scale on the plant's relative profile (uniform), one per spring or mass
(``per_spring``), or one element alone (``stiffness_3``). The output-error fit
(:mod:`.model`) and the fit to the frequency response (:mod:`.frf_fit`) share them, so
both estimate the same unknowns from the same start.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Sequence

import numpy as np

from ..errors import ConfigError, IdentificationError
from ..plant.parameters import Chain, Plant
from .anchored import FAMILIES, Family

__all__ = ["FREE_PARAMETERS", "DEFAULT_FREE", "parse_free", "split_name", "free_elements",
           "families_for", "scaled", "estimates_of", "start_values", "free_remedy"]

#: Chain parameters the fits can estimate (``--free``; ``name_i`` for one element), and
#: those they estimate by default.
FREE_PARAMETERS = FAMILIES
DEFAULT_FREE = ("stiffness", "damping")
#: Floor of the starting damping relative to the stiffness (log c needs c > 0).
MIN_DAMPING_RATIO = 1e-6
_FREE_NAME = re.compile(r"^(stiffness|damping|ground_damping|inertias)(?:_(\d+))?$")


def parse_free(names: str | Sequence[str]) -> tuple[str, ...]:
    """The ``--free`` list checked: names of :data:`FREE_PARAMETERS` (a whole family) or
    ``name_i`` (element i, 1-based, alone), each once.

    Parameters
    ----------
    names : str or sequence of str
        ``"stiffness,damping"``, ``"stiffness_3,damping_3"`` or a list.

    Returns
    -------
    tuple of str
        In :data:`FREE_PARAMETERS` order, elements by index.

    Raises
    ------
    ConfigError
        An unknown or repeated name, a family given whole and by element, or an empty list.
    """
    items = [s.strip() for s in names.split(",")] if isinstance(names, str) else list(names)
    if not items or any(not isinstance(s, str) for s in items):
        raise ConfigError(f"free: expected a list of {', '.join(FREE_PARAMETERS)}, found "
                          f"{names!r}")
    keys = []
    for s in items:
        name, index = split_name(s)
        keys.append((FREE_PARAMETERS.index(name), index, s))
    if len(set(items)) != len(items):
        raise ConfigError(f"free: each name once, found {items!r}")
    whole = {k[0] for k in keys if k[1] == 0}
    for rank, index, s in keys:
        if index and rank in whole:
            raise ConfigError(f"free: {s!r} and {FREE_PARAMETERS[rank]!r} both given; "
                              f"name the whole family or its elements")
    return tuple(name for *_, name in sorted(keys))


def free_remedy(free: Sequence[str], sizes: dict[str, int]) -> Callable[[str], str]:
    """What ``identify chain`` can do about a parameter its log does not determine: the
    ``--free`` list without it, as an option to give.

    Parameters
    ----------
    free : sequence of str
        The fit's ``--free`` list (:func:`parse_free`'s).
    sizes : dict of str to int
        Elements of each family (springs, masses).

    Returns
    -------
    callable
        From a fit's label (``"damping"``, ``"stiffness 2"``, ``"the initial state 3"``)
        to the advice.
    """
    def remedy(label: str) -> str:
        family, _, index = label.partition(" ")
        family = "inertias" if family == "inertia" else family
        if family not in FREE_PARAMETERS:  # an initial state
            return "start the log with the chain at rest"
        rest: list[str] = []
        for name in free:
            fam, i = split_name(name)
            if fam != family:
                rest.append(name)
            elif index and i == 0:  # one element of a family fitted per element
                rest += [f"{fam}_{j}" for j in range(1, sizes.get(fam, 0) + 1)
                         if str(j) != index]
            elif index and str(i) != index:
                rest.append(name)
        if not rest:
            return "fix it in the plant (it is the only free parameter)"
        return f"fix it in the plant (--free {','.join(rest)})"
    return remedy


def split_name(name: str) -> tuple[str, int]:
    """``"stiffness_3"`` → ("stiffness", 3); a whole family → (family, 0).

    Parameters
    ----------
    name : str

    Returns
    -------
    family : str
    index : int
        1-based element, 0 for the whole family.

    Raises
    ------
    ConfigError
        A name that is no free parameter.
    """
    match = _FREE_NAME.match(name)
    if match is None or (match.group(2) is not None and int(match.group(2)) < 1):
        extra = (" (the Coulomb friction to the frame is taken from the plant; the model "
                 "fit does not estimate it)" if name.startswith("ground_coulomb") else "")
        raise ConfigError(f"free: expected names among {', '.join(FREE_PARAMETERS)} (or "
                          f"name_i for element i), found {name!r}{extra}")
    return match.group(1), 0 if match.group(2) is None else int(match.group(2))


def free_elements(free: tuple[str, ...], n: int, anchor: int, per_spring: bool
                  ) -> dict[str, list[list[int]]]:
    """Family → its free directions, each a list of 0-based elements of the anchored chain
    (masses and springs ``anchor+1..n``) that one log-scale moves together.

    Parameters
    ----------
    free : tuple of str
        As :func:`parse_free` returns.
    n : int
        The whole chain's masses.
    anchor : int
        The anchor mass (0: the motor).
    per_spring : bool
        A whole family as one direction per element instead of one scale.

    Returns
    -------
    dict of str to list of list of int

    Raises
    ------
    ConfigError
        An element the chain does not have.
    IdentificationError
        An element upstream of the anchor.
    """
    out: dict[str, list[list[int]]] = {}
    for name in free:
        family, index = split_name(name)
        if not index:
            own = list(range(n - anchor))
            out[family] = [[i] for i in own] if per_spring else [own]
            continue
        if index > n:
            raise ConfigError(f"free: {name!r}: the chain has {n} "
                              f"{'masses' if family in ('inertias', 'ground_damping') else 'springs'}")
        if index <= anchor:
            raise IdentificationError(
                f"the log does not determine {name}: it is upstream of the first encoder (mass "
                f"{anchor}), and the log has no motor encoder")
        out.setdefault(family, []).append([index - anchor - 1])
    return out


def families_for(plant: Plant, start: Chain, free: dict[str, list[list[int]]]) -> list[Family]:
    """The four families of the anchored chain ``start`` with their starting values.

    Parameters
    ----------
    plant : Plant
        Its motor's viscous friction starts an unknown ground damping.
    start : Chain
        The anchored chain's starting values.
    free : dict
        As :func:`free_elements` returns.

    Returns
    -------
    list of Family
        In :data:`FREE_PARAMETERS` order.
    """
    k0 = np.asarray(start.stiffness)
    start_values = {
        "stiffness": k0,
        "damping": np.maximum(np.asarray(start.damping), MIN_DAMPING_RATIO * k0),
        "ground_damping": np.asarray(start.ground_damping),
        "inertias": np.asarray(start.inertias),
    }
    if "ground_damping" in free and not np.all(start_values["ground_damping"] > 0):
        # log g needs g > 0: start where unknown at the motor's own viscous friction
        b_m = plant.actuator.viscous.mean
        floor = b_m if b_m > 0 else float(MIN_DAMPING_RATIO * k0.mean())
        start_values["ground_damping"] = np.where(start_values["ground_damping"] > 0,
                                                  start_values["ground_damping"], floor)
    out = []
    for name in FREE_PARAMETERS:
        v = start_values[name]
        base = None
        if name in free:
            base = np.zeros((v.size, len(free[name])))
            for j, elements in enumerate(free[name]):
                base[elements, j] = v[elements]
        out.append(Family(name, v, base))
    return out


def scaled(families: list[Family], scale: float) -> np.ndarray:
    """Log-parameters with every free stiffness × ``scale`` and damping × √scale (the
    damping ratios kept).

    Parameters
    ----------
    families : list of Family
    scale : float
        > 0.

    Returns
    -------
    ndarray, shape (nq,)
    """
    q = []
    for f in families:
        step = {"stiffness": 1.0, "damping": 0.5}.get(f.name, 0.0) * math.log(scale)
        q += [step] * f.size
    return np.array(q)


def estimates_of(families: list[Family], z: np.ndarray, sq: np.ndarray, full: Chain,
                 anchor: int
                 ) -> tuple[dict[str, tuple[float, ...]], dict[str, tuple[float, ...]]]:
    """Each free family over the whole chain and its standard errors (NaN where not
    estimated: the elements it does not move keep the plant's values).

    Parameters
    ----------
    families : list of Family
    z : ndarray, shape (≥ nq,)
        The log-parameters first.
    sq : ndarray, shape (nq,)
        Their standard errors.
    full : Chain
        The whole chain (the values of the elements not estimated).
    anchor : int
        The anchor mass.

    Returns
    -------
    estimates, errors : dict of str to tuple of float
        By family, length n.
    """
    estimates, errors, at = {}, {}, 0
    for f in families:
        if f.base is None:
            continue
        e = np.exp(z[at:at + f.size])
        moved = np.any(f.base != 0, axis=1)
        values = np.array(getattr(full, f.name), dtype=float)
        err = np.full(full.n, math.nan)
        values[anchor:][moved] = (f.base @ e)[moved]
        # d value / d q = value (log parameters)
        err[anchor:][moved] = (f.base @ (e * sq[at:at + f.size]))[moved]
        estimates[f.name] = tuple(map(float, values))
        errors[f.name] = tuple(map(float, err))
        at += f.size
    return estimates, errors


def start_values(f: Family, full: Chain, anchor: int) -> tuple[float, ...]:
    """A free family's starting values over the whole chain.

    Parameters
    ----------
    f : Family
    full : Chain
    anchor : int

    Returns
    -------
    tuple of float
    """
    values = np.array(getattr(full, f.name), dtype=float)
    values[anchor:] = f.values
    return tuple(map(float, values))
