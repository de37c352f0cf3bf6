"""Physical parameters of an actuator driving a chain of lumped masses.

All values are SI (rad, kg·m², N·m/rad, N·m·s/rad, N·m, A). A linear axis works the same
way with m, kg, N/m, N·s/m and N; the code never assumes rotation.

Sign conventions (used by every module of flexsense)
----------------------------------------------------
Motor::

    J_m θ̈_m = k_t i_m − B_m θ̇_m − F_c sign(θ̇_m) − offset − τ_ref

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

from ..errors import ConfigError, FlexsenseError

__all__ = ["Actuator", "Chain", "ObserverGains", "Plant", "check_finite", "check_positive",
           "check_nonnegative", "require_chain"]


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
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"{owner}.{name}: expected a number, found {value!r}")
    value = float(value)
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
        Viscous friction B_m [N·m·s/rad], >= 0.
    coulomb_friction : float, optional
        Coulomb friction F_c [N·m], >= 0.
    offset : float, optional
        Constant load torque on the motor [N·m] (gravity, bias of the current sensor
        referred to torque); enters the motor equation with a minus sign.
    """

    inertia: float
    torque_constant: float
    viscous_friction: float = 0.0
    coulomb_friction: float = 0.0
    offset: float = 0.0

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


def _per_spring(name: str, value: object, n: int, rule: Callable[[str, str, object], float]
                ) -> tuple[float, ...]:
    if isinstance(value, (list, tuple)):
        if len(value) != n:
            raise ConfigError(
                f"chain.{name}: expected one value or a list of {n} (one per spring, as "
                f"many as inertias), found a list of {len(value)}"
            )
        return tuple(rule("chain", f"{name}[{i}]", v) for i, v in enumerate(value))
    return (rule("chain", name, value),) * n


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

    Attributes
    ----------
    inertias, stiffness, damping : tuple of float, length n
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

    def __init__(self, inertias: Sequence[float], stiffness: float | Sequence[float],
                 damping: float | Sequence[float]) -> None:
        if not isinstance(inertias, (list, tuple)) or len(inertias) == 0:
            raise ConfigError(
                f"chain.inertias: expected a non-empty list of inertias, found {inertias!r}"
            )
        j = tuple(check_positive("chain", f"inertias[{i}]", v) for i, v in enumerate(inertias))
        n = len(j)
        object.__setattr__(self, "inertias", j)
        object.__setattr__(self, "stiffness", _per_spring("stiffness", stiffness, n, check_positive))
        object.__setattr__(self, "damping", _per_spring("damping", damping, n, check_nonnegative))

    @property
    def n(self) -> int:
        """Number of lumped masses."""
        return len(self.inertias)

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
        raise error(f"{name}: {who} needs a [chain] in the plant (the inertias at least)")
    return plant.chain
