"""The simulated set-ups that tests, examples, benchmarks and the demo share.

:func:`interaction_run` is the paper's Fig. 4 experiment: the rig under a PD position loop
(:meth:`PositionLoop.for_plant`) holding still, with a sinusoidal external torque on the
last chain mass, logged with flexsense's default sensors. :func:`starting_guess` is what a
user knows before identifying the chain: the inertias, and a stiffness and damping some
way off (the output-error fit's robustness is tested from there).
"""

from __future__ import annotations

import numpy as np

from .parameters import Actuator, Chain, Plant, require_chain
from .simulate import Measurement, PositionLoop, SimulationResult, TorqueProfile, simulate

__all__ = ["interaction_run", "starting_guess", "FIG4_AMPLITUDE", "FIG4_FS",
           "GUESS_STIFFNESS", "GUESS_DAMPING"]

#: Amplitude of the Fig. 4 external torque [N·m].
FIG4_AMPLITUDE = 0.05
#: Sampling rate of the simulated rigs [Hz].
FIG4_FS = 1000.0
#: Starting stiffness [N·m/rad] and damping [N·m·s/rad] of :func:`starting_guess`
#: (17 % and 50 % off the built-in rigs' 1.2 and 0.004).
GUESS_STIFFNESS = 1.0
GUESS_DAMPING = 0.006


# its options are keyword-only, as scipy's
def interaction_run(plant: Plant, frequency: float, *, n_samples: int = 20000,  # noqa: PLR0913
                    seed: int | None = 1, mass: int | None = None,
                    amplitude: float = FIG4_AMPLITUDE, current: np.ndarray | None = None,
                    measurement: Measurement | None = None, fs: float = FIG4_FS
                    ) -> SimulationResult:
    """The Fig. 4 scenario: ``amplitude·sin(frequency·t)`` on the last mass of ``plant``
    under the PD position loop.

    Parameters
    ----------
    plant : Plant
        A plant with a chain.
    frequency : float
        Of the external torque [rad/s].
    n_samples : int, optional
        Length of the run (default 20000, 20 s at 1 kHz).
    seed : int or None, optional
        Seed of the current-sensor noise (default 1).
    mass : int, optional
        The mass the torque acts on (default the last).
    amplitude : float, optional
        [N·m] (default 0.05, as in the paper).
    current : ndarray, shape (n_samples,), optional
        Feed-forward current [A] (default none: the loop holds the rig still).
    measurement : Measurement, optional
        Sensors (default: 16384 counts/rev encoder, 1 mA current noise).
    fs : float, optional
        Sampling rate [Hz] (default 1000).

    Returns
    -------
    SimulationResult
        With the true external torque in ``tau_ext``.

    Raises
    ------
    ConfigError
        If the plant has no chain.

    Examples
    --------
    >>> from flexsense import preset
    >>> from flexsense.plant.scenarios import interaction_run
    >>> run = interaction_run(preset("table1"), 2.0, n_samples=2000)
    >>> run.tau_ext.shape
    (2000, 3)
    """
    chain = require_chain(plant, "the interaction run")
    u = np.zeros(n_samples) if current is None else current
    return simulate(plant, u, fs, loop=PositionLoop.for_plant(plant), seed=seed,
                    external=[TorqueProfile(chain.n if mass is None else mass, "sine",
                                            amplitude, frequency)],
                    measurement=Measurement() if measurement is None else measurement)


def starting_guess(plant: Plant, actuator: Actuator | None = None) -> Plant:
    """``plant`` as a user knows it before identifying the chain: the same inertias and
    observer gains, a uniform stiffness of 1.0 and damping of 0.006.

    Parameters
    ----------
    plant : Plant
        The true (or nominal) plant; it must have a chain.
    actuator : Actuator, optional
        The actuator to use (default ``plant.actuator``), e.g. the identified one.

    Returns
    -------
    Plant

    Raises
    ------
    ConfigError
        If the plant has no chain.
    """
    chain = require_chain(plant, "a starting guess")
    return Plant(plant.actuator if actuator is None else actuator,
                 Chain(chain.inertias, GUESS_STIFFNESS, GUESS_DAMPING), plant.observer)
