"""Physical parameters of an actuator driving a chain of lumped masses.

All values are SI (rad, kg·m², N·m/rad, N·m·s/rad, N·m, A). A linear axis works the same
way with m, kg, N/m, N·s/m and N; the code never assumes rotation.

Sign conventions (used by every module of flexsense)
----------------------------------------------------
Motor::

    J_m θ̈_m = k_t i_m − B_m θ̇_m − F_c sign(θ̇_m) − offset − τ_ref

With direction-dependent friction (B_m± and F_c± for θ̇_m > 0 and < 0) the friction is
split into its mean and half its difference, ``B_m = (B_m+ + B_m−)/2``,
``ΔB_m = (B_m+ − B_m−)/2`` (and alike for F_c)::

    B_m± θ̇_m + F_c± sign(θ̇_m) = B_m θ̇_m + ΔB_m |θ̇_m| + F_c sign(θ̇_m) + ΔF_c |sign θ̇_m|

so every model that knows only the symmetric terms uses the mean values.

Reflected torque (the paper's eq. 11), the torque the motor transmits into the chain::

    τ_ref = k_1 (θ_m − θ_1) + c_1 (θ̇_m − θ̇_1)

Chain masses are numbered 1..n, mass 1 next to the motor; spring/damper i joins mass
i−1 (0 = motor) to mass i. ``τ_ext,i`` acts on mass i, positive in the direction of
positive θ_i, so that ``Σ J_i θ̈_i = τ_ref + Σ τ_ext,i`` (eq. 37 rearranged).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from ..errors import ConfigError, FlexsenseError
from .checks import check_finite, check_nonnegative, check_positive

__all__ = ["Actuator", "Directional", "Chain", "ObserverGains", "Plant", "check_finite",
           "check_positive", "check_nonnegative", "require_chain"]


@dataclass(frozen=True)
class Directional:
    """A friction value per direction of motion (the plant file's ``{positive, negative}``).

    Parameters
    ----------
    positive, negative : float
        For θ̇_m > 0 and θ̇_m < 0.
    """

    positive: float
    negative: float

    @property
    def mean(self) -> float:
        """(positive + negative) / 2."""
        return 0.5 * (self.positive + self.negative)

    @property
    def asymmetry(self) -> float:
        """(positive − negative) / 2."""
        return 0.5 * (self.positive - self.negative)

    def to_dict(self) -> dict[str, float]:
        """``{"positive": …, "negative": …}``.

        Returns
        -------
        dict
        """
        return {"positive": self.positive, "negative": self.negative}


@dataclass(frozen=True)
class Actuator:
    """The motor: inertia, torque constant and friction.

    Parameters
    ----------
    inertia : float
        Rotor inertia J_m (nominal J_mo in the paper) [kg·m²], > 0.
    torque_constant : float
        Torque constant k_t (nominal k_to) [N·m/A], > 0.
    viscous_friction : float, optional
        Viscous friction B_m [N·m·s/rad], >= 0: the mean of the two directions when they
        differ (see the module notes).
    coulomb_friction : float, optional
        Coulomb friction F_c [N·m], >= 0, likewise.
    offset : float, optional
        Constant load torque on the motor [N·m] (gravity, bias of the current sensor
        referred to torque); enters the motor equation with a minus sign.
    viscous_directions, coulomb_directions : Directional, optional
        Per-direction values B_m± and F_c± (each >= 0), when they differ: then
        ``viscous_friction`` / ``coulomb_friction`` are their mean (set from them; a
        different number given as well is refused). :meth:`with_directions` takes pairs.

    Raises
    ------
    ConfigError
        A value that is not finite, a negative or non-positive one where it must not be,
        or a friction given both as a number and per direction with another mean.

    Examples
    --------
    >>> from flexsense import Actuator
    >>> act = Actuator.with_directions(95.15, 1.0, viscous=(166.7, 240.4), coulomb=(20.14, 20.63))
    >>> act.viscous.negative, round(act.viscous_friction, 2), act.is_symmetric
    (240.4, 203.55, False)
    """

    inertia: float
    torque_constant: float
    viscous_friction: float = 0.0
    coulomb_friction: float = 0.0
    offset: float = 0.0
    viscous_directions: Directional | None = None
    coulomb_directions: Directional | None = None

    @classmethod
    def with_directions(cls, inertia: float, torque_constant: float, *,
                        viscous: float | tuple[float, float] | Directional = 0.0,
                        coulomb: float | tuple[float, float] | Directional = 0.0,
                        offset: float = 0.0) -> Actuator:
        """An actuator from per-direction friction values (a number: both directions).

        Parameters
        ----------
        inertia, torque_constant : float
        viscous, coulomb : float, (positive, negative) or Directional
        offset : float, optional

        Returns
        -------
        Actuator

        Raises
        ------
        ConfigError
            As the constructor; a direction's value that is negative is named.
        """
        b, f = _directional("viscous_friction", viscous), _directional("coulomb_friction", coulomb)
        return cls(inertia, torque_constant, offset=offset,
                   viscous_directions=None if b.positive == b.negative else b,
                   coulomb_directions=None if f.positive == f.negative else f,
                   viscous_friction=b.positive if b.positive == b.negative else 0.0,
                   coulomb_friction=f.positive if f.positive == f.negative else 0.0)

    @property
    def viscous(self) -> Directional:
        """B_m per direction."""
        v = self.viscous_friction
        return self.viscous_directions or Directional(v, v)

    @property
    def coulomb(self) -> Directional:
        """F_c per direction."""
        f = self.coulomb_friction
        return self.coulomb_directions or Directional(f, f)

    @property
    def viscous_asymmetry(self) -> float:
        """ΔB_m = (B_m+ − B_m−)/2 (0 when symmetric)."""
        return self.viscous.asymmetry

    @property
    def coulomb_asymmetry(self) -> float:
        """ΔF_c = (F_c+ − F_c−)/2 (0 when symmetric)."""
        return self.coulomb.asymmetry

    @property
    def is_symmetric(self) -> bool:
        """Whether the friction is the same in both directions."""
        return self.viscous_asymmetry == 0.0 and self.coulomb_asymmetry == 0.0

    def coulomb_torque(self, sign: ArrayLike) -> np.ndarray:
        """``F_c sign θ̇ + ΔF_c |sign θ̇|`` [N·m]: F_c+ or −F_c− by the direction of motion
        (a filtered sign in between), the Coulomb torque opposing it.

        Parameters
        ----------
        sign : array_like
            sign(θ̇_m), or a filtered sign.

        Returns
        -------
        ndarray
        """
        s = np.asarray(sign, dtype=float)
        if self.coulomb_asymmetry:
            return np.asarray(self.coulomb_friction * s + self.coulomb_asymmetry * np.abs(s))
        return np.asarray(self.coulomb_friction * s)

    def friction_torque(self, velocity: ArrayLike) -> np.ndarray:
        """The motor's friction outside its linear model, :meth:`coulomb_torque` of
        ``sign θ̇`` plus the direction-dependent viscous part ``ΔB_m |θ̇|`` [N·m] (the mean
        ``B_m θ̇`` is in the linear model), opposing the motion.

        Parameters
        ----------
        velocity : array_like
            θ̇_m [rad/s] (an estimate).

        Returns
        -------
        ndarray
        """
        v = np.asarray(velocity, dtype=float)
        out = self.coulomb_torque(np.sign(v))
        if self.viscous_asymmetry:
            out = out + self.viscous_asymmetry * np.abs(v)
        return out

    def __post_init__(self) -> None:
        o = "actuator"
        object.__setattr__(self, "inertia", check_positive(o, "inertia", self.inertia))
        object.__setattr__(
            self, "torque_constant", check_positive(o, "torque_constant", self.torque_constant)
        )
        object.__setattr__(
            self, "viscous_friction", check_nonnegative(o, "viscous_friction", self.viscous_friction)
        )
        object.__setattr__(
            self, "coulomb_friction", check_nonnegative(o, "coulomb_friction", self.coulomb_friction)
        )
        object.__setattr__(self, "offset", check_finite(o, "offset", self.offset))
        for name in ("viscous", "coulomb"):
            given: Directional | None = getattr(self, f"{name}_directions")
            if given is None:
                continue
            if not isinstance(given, Directional):
                raise ConfigError(f"{o}.{name}_directions: expected a Directional, found "
                                  f"{given!r}")
            both = _directional(f"{name}_friction", given)
            number = getattr(self, f"{name}_friction")
            if number not in (0.0, both.mean):
                raise ConfigError(
                    f"{o}.{name}_friction: given twice, as the number {number!r} and per "
                    f"direction {both.to_dict()} (mean {both.mean!r}); give one of the two")
            object.__setattr__(self, f"{name}_friction", both.mean)
            object.__setattr__(self, f"{name}_directions", both)


def _directional(name: str, value: float | tuple[float, float] | Directional) -> Directional:
    if isinstance(value, Directional):
        pair: tuple[object, object] = (value.positive, value.negative)
    elif isinstance(value, tuple):
        if len(value) != 2:
            raise ConfigError(f"actuator.{name}: expected a number or (positive, negative), "
                              f"found {len(value)} values")
        pair = value
    else:
        pair = (value, value)
    return Directional(check_nonnegative("actuator", f"{name}.positive", pair[0]),
                       check_nonnegative("actuator", f"{name}.negative", pair[1]))


def _per_spring(name: str, value: object, n: int, rule: Callable[[str, str, object], float],
                each: str = "one per spring") -> tuple[float, ...]:
    if isinstance(value, np.ndarray) and value.ndim == 1:  # numbers, one per spring or mass
        value = value.tolist()
    if isinstance(value, (list, tuple)):
        if len(value) != n:
            raise ConfigError(
                f"chain.{name}: expected one value or a list of {n} ({each}, as "
                f"many as inertias), found a list of {len(value)}"
            )
        return tuple(rule("chain", f"{name}[{i}]", v) for i, v in enumerate(value))
    return (rule("chain", name, value),) * n


#: The longest chain taken [masses]: 100 masses set up in 0.4 s, 300 in 36 s, and a
#: 3,000-mass chain hung the commands.
MAX_MASSES = 100
#: A mass or spring reflected to the motor must stay within 1e±this (a double's range, with
#: room for the products the models form of them).
MAX_REFLECTED_DECADES = 150.0


@dataclass(frozen=True, init=False)
class Chain:
    """A chain of n lumped masses joined by springs and dampers.

    Parameters
    ----------
    inertias : sequence of float, length n >= 1
        J_1..J_n [kg·m²], J_1 next to the motor, each > 0.
    stiffness : float or sequence of float
        k_1..k_n [N·m/rad], each > 0; one value means a uniform chain. Spring i joins
        mass i−1 (0 = motor) to mass i.
    damping : float or sequence of float
        c_1..c_n [N·m·s/rad], each >= 0; one value means uniform.
    ground_damping : float or sequence of float, optional
        g_1..g_n [N·m·s/rad], each >= 0: viscous friction of mass i to the frame
        (``−g_i θ̇_i`` on mass i; default 0, the paper's free chain).
    ground_coulomb : float or sequence of float, optional
        f_1..f_n [N·m], each >= 0: Coulomb friction of mass i to the frame (``−f_i
        sign(θ̇_i)``, sticking at rest; default 0). The estimators take its direction from
        the motor's (the chain turns with the motor away from reversals).
    gear_ratios : float or sequence of float, optional
        r_1..r_n, each > 0: a gear at spring i, r_i = speed of mass i−1 / speed of mass i
        (default 1). Every parameter and signal stays in its own mass's units: spring i
        twists by ``θ_{i−1}/r_i − θ_i`` and passes ``τ_i`` to mass i and ``τ_i / r_i`` back
        to mass i−1.

    Attributes
    ----------
    inertias, stiffness, damping, ground_damping, gear_ratios, ground_coulomb : tuple of float
        Length n
        Always one value per mass or spring, whatever was given (see :attr:`is_uniform`).

    Raises
    ------
    ConfigError
        An empty chain, a list of the wrong length or a value out of range, naming the
        field (``chain.stiffness[2]``).

    Examples
    --------
    >>> from flexsense import Chain
    >>> Chain((5e-4, 6e-4), stiffness=1.2, damping=0.004).stiffness
    (1.2, 1.2)
    """

    inertias: tuple[float, ...]
    stiffness: tuple[float, ...]
    damping: tuple[float, ...]
    ground_damping: tuple[float, ...]
    gear_ratios: tuple[float, ...]
    ground_coulomb: tuple[float, ...]

    def __init__(self, inertias: Sequence[float], stiffness: float | Sequence[float],
                 damping: float | Sequence[float],
                 ground_damping: float | Sequence[float] = 0.0,
                 gear_ratios: float | Sequence[float] = 1.0,
                 ground_coulomb: float | Sequence[float] = 0.0) -> None:
        if isinstance(inertias, np.ndarray) and inertias.ndim == 1:  # numbers, one per mass
            inertias = inertias.tolist()
        if not isinstance(inertias, (list, tuple)) or len(inertias) == 0:
            raise ConfigError(
                f"chain.inertias: expected a non-empty list of inertias, found {inertias!r}"
            )
        if len(inertias) > MAX_MASSES:
            raise ConfigError(f"chain.inertias: {len(inertias)} masses, expected at most "
                              f"{MAX_MASSES} (setting the model up grows as n^4: 100 masses "
                              f"take 0.4 s, 300 took 36 s); lump the chain")
        j = tuple(check_positive("chain", f"inertias[{i}]", v) for i, v in enumerate(inertias))
        n = len(j)
        object.__setattr__(self, "inertias", j)
        object.__setattr__(self, "stiffness", _per_spring("stiffness", stiffness, n, check_positive))
        object.__setattr__(self, "damping", _per_spring("damping", damping, n, check_nonnegative))
        object.__setattr__(self, "ground_damping", _per_spring(
            "ground_damping", ground_damping, n, check_nonnegative, "one per mass"))
        object.__setattr__(self, "gear_ratios", _per_spring("gear_ratios", gear_ratios, n,
                                                            check_positive))
        object.__setattr__(self, "ground_coulomb", _per_spring(
            "ground_coulomb", ground_coulomb, n, check_nonnegative, "one per mass"))
        _check_reflected(self)

    @property
    def n(self) -> int:
        """Number of lumped masses."""
        return len(self.inertias)

    @property
    def is_free(self) -> bool:
        """Whether no mass has friction to the frame (the paper's chain)."""
        return not any(self.ground_damping) and not any(self.ground_coulomb)

    @property
    def has_ground_coulomb(self) -> bool:
        """Whether a mass has Coulomb friction to the frame."""
        return any(self.ground_coulomb)

    @property
    def is_geared(self) -> bool:
        """Whether a spring has a gear (a ratio other than 1)."""
        return any(r != 1.0 for r in self.gear_ratios)

    @property
    def total_inertia(self) -> float:
        """Σ J_i [kg·m²]."""
        return math.fsum(self.inertias)

    @property
    def is_uniform(self) -> bool:
        """True when every spring has the same stiffness and every damper the same damping."""
        return len(set(self.stiffness)) == 1 and len(set(self.damping)) == 1


@dataclass(frozen=True)
class ObserverGains:
    """Cut-off frequencies of the paper's observers.

    Parameters
    ----------
    g_dist : float
        Disturbance-observer cut-off [rad/s] (eq. 15, eq. 20), > 0.
    g_ref : float
        Reflected-torque observer cut-off [rad/s] (eq. 30), > 0.
    """

    g_dist: float = 100.0
    g_ref: float = 100.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "g_dist", check_positive("observer", "g_dist", self.g_dist))
        object.__setattr__(self, "g_ref", check_positive("observer", "g_ref", self.g_ref))


@dataclass(frozen=True)
class Plant:
    """An actuator, optionally loaded by a chain, and the observer gains used on it.

    Parameters
    ----------
    actuator : Actuator
    chain : Chain or None
        None for the unloaded actuator (the paper's experiment 1).
    observer : ObserverGains, optional
        Defaults to the paper's g_dist = g_ref = 100 rad/s.
    """

    actuator: Actuator
    chain: Chain | None = None
    observer: ObserverGains = field(default_factory=ObserverGains)

    def __post_init__(self) -> None:
        if not isinstance(self.actuator, Actuator):
            raise ConfigError(f"plant.actuator: expected an Actuator, found {self.actuator!r}")
        if self.chain is not None and not isinstance(self.chain, Chain):
            raise ConfigError(f"plant.chain: expected a Chain or None, found {self.chain!r}")
        if not isinstance(self.observer, ObserverGains):
            raise ConfigError(
                f"plant.observer: expected ObserverGains, found {self.observer!r}"
            )

    @property
    def n_masses(self) -> int:
        """Number of chain masses n (0 for the unloaded actuator)."""
        return 0 if self.chain is None else self.chain.n

    @property
    def n_dof(self) -> int:
        """Degrees of freedom n + 1 (motor plus chain)."""
        return self.n_masses + 1

    @property
    def inertias(self) -> tuple[float, ...]:
        """(J_m, J_1, …, J_n) [kg·m²]."""
        return (self.actuator.inertia,) + (() if self.chain is None else self.chain.inertias)

    @property
    def total_inertia(self) -> float:
        """J_m + Σ J_i [kg·m²]: the inertia of the rigid-body mode."""
        return math.fsum(self.inertias)

    def gear_product(self, mass: int | None = None) -> float:
        """r_1 ⋯ r_j for mass j (default the last; 1 for the motor and without gears): a
        static torque on mass j reaches the motor divided by it.

        Parameters
        ----------
        mass : int, optional
            0..n.

        Returns
        -------
        float
        """
        j = self.n_masses if mass is None else mass
        return math.prod(self.chain.gear_ratios[:j]) if self.chain is not None else 1.0



def _check_reflected(chain: Chain) -> None:
    """Refuse gear ratios whose products put a mass or spring, reflected to the motor,
    beyond a double's range (the plant's matrices would hold inf or 0); a value that is
    already there by itself is the solver's to refuse, not the gears'."""
    decades = 0.0  # log10 of the ratios' product so far
    for i, r in enumerate(chain.gear_ratios):
        decades += math.log10(r)
        for kind, value in (("inertias", chain.inertias[i]), ("stiffness", chain.stiffness[i])):
            own = abs(math.log10(value))
            if own <= MAX_REFLECTED_DECADES < abs(math.log10(value) - 2 * decades):
                raise ConfigError(
                    f"chain.gear_ratios[{i}]: {r!r} puts {kind}[{i}] reflected to the motor "
                    f"(divided by the ratios' product squared, 1e{decades:.3g} squared) "
                    f"beyond 1e±{MAX_REFLECTED_DECADES:g}; expected ratios whose product keeps "
                    f"it in range")


def require_chain(plant: Plant, who: str, *, name: str = "plant",
                  error: type[FlexsenseError] = ConfigError) -> Chain:
    """``plant.chain``, or an error saying that ``who`` needs one.

    Parameters
    ----------
    plant : Plant
    who : str
        What needs the chain, for the message (``"chain identification"``).
    name : str, optional
        The plant's name in messages (its file or preset; default ``"plant"``).
    error : type, optional
        The FlexsenseError subclass to raise (default ConfigError; DesignError for the
        excitation designs). Both exit 3 on the command line.

    Returns
    -------
    Chain

    Raises
    ------
    FlexsenseError
        Of type ``error`` when the plant has no chain.
    """
    if plant.chain is None:
        raise error(f"{name}: {who} needs a [chain] in the plant (the inertias at least); "
                    f"`flexsense init LOG --plant {name} --out PLANT.toml` reads one off a "
                    f"broadband log")
    return plant.chain
