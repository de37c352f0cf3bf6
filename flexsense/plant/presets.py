"""Built-in plants, selectable by name wherever a plant file is accepted.

``table1``
    The rig of the paper's Table I: J_mo = 209 g·cm², k_to = 40.6 mN·m/A,
    J_1 = J_2 = 5152.9 g·cm², J_3 = 6192.7 g·cm², g_dist = g_ref = 100 rad/s.
    **Assumptions** (the paper gives none of these): a uniform chain with
    k = 1.2 N·m/rad and c = 0.004 N·m·s/rad, which puts the free chain's first
    resonance at about 20 rad/s, above the paper's 1–5 rad/s external torques and
    comfortably below the 100 rad/s observer cut-offs; motor friction
    B_m = 5e-5 N·m·s/rad and F_c = 2 mN·m, typical of a motor of this size.
``table1-actuator``
    The same motor unloaded (experiment 1 of the paper).
``two-mass``
    The Table I motor with one mass of 1.65e-3 kg·m² (the Table I total) on a
    1.2 N·m/rad spring: the closed-form two-mass case.
``five-mass``
    The Table I motor with five equal masses of 3.3e-4 kg·m² (same total inertia),
    uniform k = 1.2 N·m/rad, c = 0.004 N·m·s/rad.
"""

from __future__ import annotations

from collections.abc import Mapping
from types import MappingProxyType

from ..errors import ConfigError
from .parameters import Actuator, Chain, ObserverGains, Plant

__all__ = ["PRESETS", "preset"]

_TABLE1_MOTOR = Actuator(
    inertia=2.09e-5,
    torque_constant=0.0406,
    viscous_friction=5e-5,
    coulomb_friction=2e-3,
)
_GAINS = ObserverGains(g_dist=100.0, g_ref=100.0)

PRESETS: Mapping[str, Plant] = MappingProxyType(
    {
        "table1": Plant(
            _TABLE1_MOTOR,
            Chain(inertias=(5.1529e-4, 5.1529e-4, 6.1927e-4), stiffness=1.2, damping=0.004),
            _GAINS,
        ),
        "table1-actuator": Plant(_TABLE1_MOTOR, None, _GAINS),
        "two-mass": Plant(
            _TABLE1_MOTOR, Chain(inertias=(1.64985e-3,), stiffness=1.2, damping=0.004), _GAINS
        ),
        "five-mass": Plant(
            _TABLE1_MOTOR, Chain(inertias=(3.2997e-4,) * 5, stiffness=1.2, damping=0.004), _GAINS
        ),
    }
)


def preset(name: str) -> Plant:
    """Return the built-in plant called ``name``.

    Parameters
    ----------
    name : str
        ``table1``, ``table1-actuator``, ``two-mass`` or ``five-mass``.

    Returns
    -------
    Plant

    Raises
    ------
    ConfigError
        If there is no such preset; the message lists the ones there are.
    """
    try:
        return PRESETS[name]
    except KeyError:
        known = ", ".join(sorted(PRESETS))
        raise ConfigError(f"unknown plant preset {name!r}; expected one of: {known}") from None
