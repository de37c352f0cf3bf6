"""flexsense: sensorless identification and external-torque estimation for flexible
multi-mass drives, from motor current and encoder position only.

Implements, and goes beyond, Khalil, Naskali and Sabanovic, "Force Control in
Multi-degree-of-freedom Flexible Systems — Sensorless Technique". Sign conventions are
written once in :mod:`flexsense.plant.parameters`.
"""

from .errors import (
    ConfigError,
    DataError,
    DesignError,
    FlexsenseError,
    IdentificationError,
    ObserverDesignError,
)
from .plant import (
    PRESETS,
    Actuator,
    Chain,
    Measurement,
    ObserverGains,
    Plant,
    PositionLoop,
    SimulationResult,
    SymbolicPlant,
    TorqueProfile,
    modes,
    preset,
    quasi_static_compliance,
    simulate,
)

from .excitation import ExcitationDesign, optimal_excitation, resonance_bands, rigid_excitation
from .ident import (
    Experiment,
    IdentificationResult,
    identify_actuator,
    identify_chain,
    identify_chain_model,
)
from .observers import PaperEstimate, PaperEstimator, paper_offline

from .version import __version__

__all__ = [
    "__version__",
    "FlexsenseError", "DataError", "ConfigError", "DesignError", "ObserverDesignError",
    "IdentificationError",
    "Actuator", "Chain", "ObserverGains", "Plant", "PRESETS", "preset",
    "Measurement", "PositionLoop", "TorqueProfile", "SimulationResult", "simulate",
    "SymbolicPlant", "modes", "quasi_static_compliance",
    "Experiment", "IdentificationResult", "identify_actuator", "identify_chain",
    "identify_chain_model", "PaperEstimate", "PaperEstimator", "paper_offline",
    "ExcitationDesign", "optimal_excitation", "resonance_bands", "rigid_excitation",
]
