"""The rig: parameters, the symbolic (CasADi) and numerical models, the simulator."""

from .linear import (
    Modes,
    QuasiStaticCompliance,
    discretize_state_space,
    mass_damping_stiffness,
    modes,
    output_matrix,
    parameter_names,
    parameter_vector,
    quasi_static_compliance,
    shaft_torque_row,
    state_matrices,
    to_control,
    to_scipy,
)
from .lumping import Lumping, lump_chain
from .parameters import (
    Actuator,
    Chain,
    Directional,
    ObserverGains,
    Plant,
    check_nonnegative,
    check_positive,
    require_chain,
)
from .presets import PRESETS, preset
from .scenarios import interaction_run, starting_guess
from .simulate import (
    DEFAULT_CURRENT_NOISE,
    DEFAULT_ENCODER_RESOLUTION,
    ENCODER_COUNTS_PER_REV,
    Measurement,
    PositionLoop,
    SimulationResult,
    TorqueProfile,
    simulate,
)
from .symbolic import SymbolicPlant

__all__ = [
    "Actuator", "Directional", "Chain", "ObserverGains", "Plant", "check_positive",
    "check_nonnegative", "require_chain",
    "PRESETS", "preset", "interaction_run", "starting_guess",
    "DEFAULT_CURRENT_NOISE", "DEFAULT_ENCODER_RESOLUTION", "ENCODER_COUNTS_PER_REV",
    "Modes", "QuasiStaticCompliance", "discretize_state_space", "mass_damping_stiffness", "shaft_torque_row", "modes",
    "output_matrix", "parameter_names", "parameter_vector", "quasi_static_compliance",
    "state_matrices", "to_scipy", "to_control", "Measurement", "PositionLoop", "SimulationResult", "TorqueProfile",
    "simulate", "SymbolicPlant", "Lumping", "lump_chain",
]
