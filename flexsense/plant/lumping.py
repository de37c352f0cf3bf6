"""Lumping a long chain into one whose modes a sampled log can hold.

A chain described element by element (every coupling hub, shaft and gear stage its own mass
and spring) has modes far above the Nyquist frequency of any log: a stiff coupling between
grams of inertia rings at 1e5 rad/s. The estimators need a model the log can see, so
:func:`lump_chain` removes degrees of freedom one at a time until every free mode lies at
or below a limit (by default the Nyquist frequency π·fs), by two reductions:

- **condensing a mass** between two springs (static, or Guyan, condensation with the mass
  matrix lumped by row sums): the mass moves with its neighbours in the proportion its two
  springs set, ``w = k_a / (k_a + k_b)`` towards the left one, so its inertia goes ``w`` to
  the left neighbour and ``1 − w`` to the right; the two springs join in series,
  ``1/k = 1/k_a + 1/k_b``, and their dampers by the series element's low-frequency
  equivalent, ``c = k² (c_a/k_a² + c_b/k_b²)`` (a plain series of dashpots would lose all
  damping beside an undamped spring);
- **making a spring rigid**: its two masses become one, in the units of the one that must
  keep its own (a sensor's, a load's, the motor's).

Each quantity is carried in its own mass's units through the gears (module
:mod:`flexsense.plant.parameters`): a mass whose speed is ρ times the reference's adds
``ρ² J``, its viscous friction to the frame ``ρ² g``, its Coulomb friction ``|ρ| f``. At
each step the reduction taken is the one whose element rings fastest (a mass between its
neighbours held still, or two masses against each other on their spring), among those
that ring above the limit: the stiff, light elements go first and the soft shafts that set
the low modes stay; :attr:`Lumping.worst_mode_error` says how far the modes below the
limit moved. Masses that carry a sensor or a known load, the motor
and the last mass (where an external torque is estimated by default) are never condensed
and never merged with each other, and a spring that carries a torque transducer stays as
it is, the mass it drives in its own units (so that the torque is too); where those rules
leave no reduction and a mode is still above the limit, the request is refused, naming the
element that rings too fast.
"""

from __future__ import annotations

import math
from collections.abc import Collection
from dataclasses import dataclass, replace

import numpy as np
import scipy.linalg

from ..errors import ConfigError
from ..records import Record
from .linear import mass_damping_stiffness
from .parameters import Actuator, Chain, Plant, require_chain

__all__ = ["Lumping", "lump_chain", "lump_command"]


@dataclass(frozen=True)
class _Form:
    """The plant as per-DOF lists (DOF 0 the motor, spring s joins DOF s−1 and s)."""

    inertia: tuple[float, ...]
    stiffness: tuple[float, ...]
    damping: tuple[float, ...]
    ratio: tuple[float, ...]
    viscous: tuple[float, ...]      # friction to the frame per DOF (0 at the motor: added)
    coulomb: tuple[float, ...]
    members: tuple[tuple[tuple[int, float], ...], ...]  # (original DOF, share of its J)
    springs: tuple[tuple[int, ...], ...]                # original springs, in series
    pinned: tuple[int | None, ...]                      # the original DOF whose units stay


@dataclass(frozen=True)
class Lumping(Record):
    """A lumped plant and how it was made from the full one.

    Attributes
    ----------
    plant : Plant
        The lumped plant.
    masses : tuple of tuple of (int, float)
        For each lumped DOF (0 the motor), the full plant's DOFs it holds and the share of
        each one's inertia it took (1 for a whole mass).
    springs : tuple of tuple of int
        For each lumped spring (1-based in the full plant's numbering), the full plant's
        springs it joins in series.
    limit : float
        The highest free mode allowed [rad/s].
    modes_full, modes_lumped : ndarray
        The free modes of the full plant below ``limit`` and of the lumped plant [rad/s].
    """

    plant: Plant
    masses: tuple[tuple[tuple[int, float], ...], ...]
    springs: tuple[tuple[int, ...], ...]
    limit: float
    modes_full: np.ndarray
    modes_lumped: np.ndarray

    def mass_of(self, mass: int) -> int:
        """The lumped DOF that holds all of the full plant's DOF ``mass`` (0 the motor).

        Parameters
        ----------
        mass : int

        Returns
        -------
        int

        Raises
        ------
        ConfigError
            A mass that was condensed (shared between two lumped DOFs).
        """
        for d, members in enumerate(self.masses):
            if (mass, 1.0) in members:
                return d
        raise ConfigError(f"mass {mass} was condensed into its neighbours; keep it to name it")

    def spring_of(self, spring: int) -> int:
        """The lumped spring (1-based) that is the full plant's spring ``spring`` alone.

        Parameters
        ----------
        spring : int

        Returns
        -------
        int

        Raises
        ------
        ConfigError
            A spring made rigid or joined in series with another.
        """
        for s, members in enumerate(self.springs, start=1):
            if members == (spring,):
                return s
        raise ConfigError(f"spring {spring} was made rigid or joined in series; keep it to "
                          f"name it")

    @property
    def worst_mode_error(self) -> float:
        """The largest relative error of a kept mode (lumped against full; 0 when none)."""
        m = len(self.modes_full)
        if m == 0:
            return 0.0
        return float(np.max(np.abs(self.modes_lumped[:m] / self.modes_full - 1.0)))


def _form(plant: Plant, pinned: Collection[int]) -> _Form:
    chain = require_chain(plant, "lumping", error=ConfigError)
    n = chain.n
    return _Form(
        inertia=plant.inertias, stiffness=chain.stiffness, damping=chain.damping,
        ratio=chain.gear_ratios, viscous=(0.0,) + chain.ground_damping,
        coulomb=(0.0,) + chain.ground_coulomb,
        members=tuple(((d, 1.0),) for d in range(n + 1)),
        springs=tuple((s,) for s in range(1, n + 1)),
        pinned=tuple(d if d in pinned else None for d in range(n + 1)))


def _reflect(form: _Form, d: int, rho: float) -> tuple[float, float, float]:
    """DOF d's inertia, viscous and Coulomb friction to the frame seen at a DOF whose
    angle is ``θ_d / ρ`` (θ_d = ρ θ)."""
    return form.inertia[d] * rho**2, form.viscous[d] * rho**2, form.coulomb[d] * abs(rho)


def _rigid(form: _Form, s: int) -> _Form:
    """Spring s (1-based) made rigid: DOF s−1 and s become one, in the pinned one's units
    (the left one's when neither is pinned)."""
    a, b, r = s - 1, s, form.ratio[s - 1]          # θ_a = r θ_b
    keep_right = form.pinned[b] is not None
    if keep_right:
        ja, ga, fa = _reflect(form, a, r)
        jb, gb, fb = form.inertia[b], form.viscous[b], form.coulomb[b]
    else:
        ja, ga, fa = form.inertia[a], form.viscous[a], form.coulomb[a]
        jb, gb, fb = _reflect(form, b, 1.0 / r)
    k, c, ratio = list(form.stiffness), list(form.damping), list(form.ratio)
    if keep_right and a > 0:       # the spring into a now reaches b's units
        k[a - 1], c[a - 1], ratio[a - 1] = k[a - 1] * r**2, c[a - 1] * r**2, ratio[a - 1] * r
    if not keep_right and b < len(k):   # the spring out of b now starts in a's units
        ratio[b] = ratio[b] * r
    del k[s - 1], c[s - 1], ratio[s - 1]
    return _Form(
        inertia=_merged(form.inertia, a, ja + jb), stiffness=tuple(k), damping=tuple(c),
        ratio=tuple(ratio), viscous=_merged(form.viscous, a, ga + gb),
        coulomb=_merged(form.coulomb, a, fa + fb),
        members=form.members[:a] + (_joined(form.members[a], form.members[b], 1.0),)
        + form.members[b + 1:],
        springs=form.springs[:s - 1] + form.springs[s:],
        pinned=form.pinned[:a] + (form.pinned[b] if keep_right else form.pinned[a],)
        + form.pinned[b + 1:])


def _joined(into: tuple[tuple[int, float], ...], taken: tuple[tuple[int, float], ...],
            share: float) -> tuple[tuple[int, float], ...]:
    """The members of a DOF that took ``share`` of another's: each full DOF once, its
    shares summed, in order."""
    out: dict[int, float] = dict(into)
    for d, part in taken:
        out[d] = out.get(d, 0.0) + part * share
    return tuple(sorted(out.items()))


def _merged(values: tuple[float, ...], a: int, value: float) -> tuple[float, ...]:
    """``values`` with entries a and a+1 replaced by one ``value``."""
    return values[:a] + (value,) + values[a + 2:]


def _condensed(form: _Form, m: int) -> _Form:
    """Interior DOF m condensed (module notes): its inertia shared between DOF m−1 and
    m+1 by its springs' static shape, springs m and m+1 joined in series."""
    ka, ca, ra = form.stiffness[m - 1], form.damping[m - 1], form.ratio[m - 1]
    kb, cb, rb = form.stiffness[m], form.damping[m], form.ratio[m]
    ka_, ca_ = ka * rb**2, ca * rb**2              # spring m in DOF m+1's units
    w = ka_ / (ka_ + kb)                           # the share that moves with the left side
    k = 1.0 / (1.0 / ka_ + 1.0 / kb)
    c = k**2 * (ca_ / ka_**2 + cb / kb**2)
    left, right = _reflect(form, m, 1.0 / ra), _reflect(form, m, rb)

    def shared(values: tuple[float, ...], i: int) -> tuple[float, ...]:
        out = list(values)
        out[m - 1] += w * left[i]
        out[m + 1] += (1.0 - w) * right[i]
        del out[m]
        return tuple(out)

    members = list(form.members)
    members[m - 1] = _joined(members[m - 1], form.members[m], w)
    members[m + 1] = _joined(members[m + 1], form.members[m], 1.0 - w)
    del members[m]
    return _Form(
        inertia=shared(form.inertia, 0), viscous=shared(form.viscous, 1),
        coulomb=shared(form.coulomb, 2),
        stiffness=form.stiffness[:m - 1] + (k,) + form.stiffness[m + 1:],
        damping=form.damping[:m - 1] + (c,) + form.damping[m + 1:],
        ratio=form.ratio[:m - 1] + (ra * rb,) + form.ratio[m + 1:],
        members=tuple(members),
        springs=form.springs[:m - 1] + (form.springs[m - 1] + form.springs[m],)
        + form.springs[m + 1:],
        pinned=form.pinned[:m] + form.pinned[m + 1:])


def _candidates(form: _Form, springs_kept: Collection[int]) -> list[tuple[str, int]]:
    """The reductions the rules allow (module notes): ``("condense", m)`` and
    ``("rigid", s)``."""
    out: list[tuple[str, int]] = []
    kept = {i for i, members in enumerate(form.springs, start=1)
            if any(s in springs_kept for s in members)}
    for m in range(1, len(form.inertia) - 1):
        if form.pinned[m] is None and m not in kept and m + 1 not in kept:
            out.append(("condense", m))
    for s in range(1, len(form.inertia)):
        if s not in kept and (form.pinned[s - 1] is None or form.pinned[s] is None):
            out.append(("rigid", s))
    return out


def _frequencies(plant: Plant) -> np.ndarray:
    """The free undamped natural frequencies [rad/s], ascending, the rigid one left out."""
    m, _, k = mass_damping_stiffness(plant)
    lam = scipy.linalg.eigh(k, m, eigvals_only=True)
    return np.asarray(np.sqrt(np.clip(lam[1:], 0.0, None)))


def _local(form: _Form, kind: str, i: int) -> float:
    """The squared frequency of the element a reduction removes: a mass ringing between
    its neighbours held still (condensed), or two masses against each other on their
    spring (made rigid)."""
    if kind == "condense":
        rb = form.ratio[i]
        return (form.stiffness[i - 1] * rb**2 + form.stiffness[i]) / (form.inertia[i] * rb**2)
    r = form.ratio[i - 1]
    return form.stiffness[i - 1] * (1.0 / (form.inertia[i - 1] * r**2) + 1.0 / form.inertia[i])


def lump_chain(plant: Plant, limit: float, *, keep_masses: Collection[int] = (),
               keep_springs: Collection[int] = (), name: str = "plant") -> Lumping:
    """Reduce ``plant``'s chain until its free modes lie at or below ``limit``.

    Parameters
    ----------
    plant : Plant
        With a chain.
    limit : float
        The highest free mode allowed [rad/s] (π·fs for the Nyquist frequency), > 0.
    keep_masses : collection of int, optional
        DOFs (0 the motor, 1..n the chain's masses) that carry a sensor or a known load:
        never condensed, never merged with each other, each in its own units. The motor
        and the last mass are always kept.
    keep_springs : collection of int, optional
        Springs (1..n) with a torque transducer: kept as they are, and the mass each
        drives kept in its units.
    name : str, optional
        The plant's file or preset, for messages.

    Returns
    -------
    Lumping

    Raises
    ------
    ConfigError
        A plant without a chain, a mass or spring it does not have, a limit that is not a
        positive number, or a limit that no lumping under the rules reaches.
    """
    chain = require_chain(plant, "lumping", name=name)
    if not (isinstance(limit, (int, float)) and math.isfinite(limit) and limit > 0):
        raise ConfigError(f"limit: expected a positive frequency in rad/s, found {limit!r}")
    for what, given, first in (("mass", keep_masses, 0), ("spring", keep_springs, 1)):
        for i in given:
            if not first <= i <= chain.n:
                raise ConfigError(f"{name}: keep {what} {i}: the plant has "
                                  f"{'masses' if what == 'mass' else 'springs'} "
                                  f"{first}..{chain.n}")
    # a transducer's spring keeps the units of the mass it drives, so its torque does too
    form, lumped = _form(plant, {0, chain.n, *keep_masses, *keep_springs}), plant
    full = _frequencies(plant)
    target = full[full <= limit]
    while (now := _frequencies(lumped)).size and now[-1] > limit:
        options = [o for o in _candidates(form, keep_springs) if _local(form, *o) > limit**2]
        if not options:
            raise ConfigError(_refusal(form, now[-1], limit, name))
        kind, i = max(options, key=lambda o: _local(form, *o))
        form = _rigid(form, i) if kind == "rigid" else _condensed(form, i)
        lumped = _plant(plant, form)
    return Lumping(plant=lumped, masses=form.members, springs=form.springs,
                   limit=float(limit), modes_full=target, modes_lumped=_frequencies(lumped))


def _refusal(form: _Form, top: float, limit: float, name: str) -> str:
    """Why no reduction is left: the spring whose mode is highest, between kept masses."""
    local = [_local(form, "rigid", s) for s in range(1, len(form.inertia))]
    s = int(np.argmax(local))
    full = "+".join(str(i) for i in form.springs[s])
    ends = " and ".join(f"mass {p}" for p in form.pinned[s:s + 2] if p is not None)
    return (f"{name}: no lumping keeps the kept masses and springs with every mode at or "
            f"below {limit:.6g} rad/s: a mode at {top:.6g} rad/s remains, and spring "
            f"{full} rings at {math.sqrt(local[s]):.6g} rad/s (kept: {ends or 'the spring'}); "
            f"keep fewer sensors, log faster, or allow faster modes")


def _plant(plant: Plant, form: _Form) -> Plant:
    """The lumped plant: the motor's DOF takes what was merged into it as inertia and
    friction, the chain the rest."""
    a = plant.actuator
    b, f = a.viscous, a.coulomb
    actuator = Actuator.with_directions(
        form.inertia[0], a.torque_constant, offset=a.offset,
        viscous=(b.positive + form.viscous[0], b.negative + form.viscous[0]),
        coulomb=(f.positive + form.coulomb[0], f.negative + form.coulomb[0]))
    chain = Chain(list(form.inertia[1:]), list(form.stiffness), list(form.damping),
                  ground_damping=list(form.viscous[1:]), gear_ratios=list(form.ratio),
                  ground_coulomb=list(form.coulomb[1:]))
    return replace(plant, actuator=actuator, chain=chain)



def lump_command(plant_name: str, fs: float, sensors: Collection[str]) -> str:
    """The command that lumps ``plant_name`` for a log at ``fs`` keeping its ``sensors``
    (what a refusal of a plant too stiff for its log advises).

    Parameters
    ----------
    plant_name : str
        The plant's file.
    fs : float
        The log's rate [Hz].
    sensors : collection of str
        The log's sensor and load columns.

    Returns
    -------
    str
    """
    keep = f" --keep {','.join(sorted(sensors))}" if sensors else ""
    stem = plant_name[:-5] if plant_name.endswith(".toml") else plant_name
    return f"run `flexsense lump {plant_name} --fs {fs:.6g}{keep} --out {stem}_lumped.toml`"
