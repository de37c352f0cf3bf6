"""flexsense: sensorless identification and external-torque estimation for flexible
multi-mass drives, from motor current and encoder position only.

Implements, and goes beyond, Khalil, Naskali and Sabanovic, "Force Control in
Multi-degree-of-freedom Flexible Systems — Sensorless Technique". Sign conventions are
written once in :mod:`flexsense.plant.parameters`.

The names below are the public API. They are imported on first use (PEP 562, as scipy
does), so ``import flexsense`` and the command line's ``--help`` do not pay for CasADi and
cvxpy until a name that needs them is touched.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from .lazy import lazy_names
from .version import __version__

if TYPE_CHECKING:
    from .control import Contact as Contact
    from .control import SensorlessTorqueLoop as SensorlessTorqueLoop
    from .control import TorqueController as TorqueController
    from .control import simulate_torque_control as simulate_torque_control
    from .dsp import friction_sign as friction_sign
    from .errors import ConfigError as ConfigError
    from .errors import DataError as DataError
    from .errors import DesignError as DesignError
    from .errors import FlexsenseError as FlexsenseError
    from .errors import IdentificationError as IdentificationError
    from .errors import NumericalError as NumericalError
    from .errors import ObserverDesignError as ObserverDesignError
    from .excitation import ExcitationDesign as ExcitationDesign
    from .excitation import broadband_excitation as broadband_excitation
    from .excitation import multisine as multisine
    from .excitation import optimal_excitation as optimal_excitation
    from .excitation import resonance_bands as resonance_bands
    from .excitation import rigid_excitation as rigid_excitation
    from .ident import IdentificationResult as IdentificationResult
    from .ident import fit_frequency_response as fit_frequency_response
    from .ident import frequency_response as frequency_response
    from .ident import identify_actuator as identify_actuator
    from .ident import identify_chain as identify_chain
    from .ident import identify_chain_model as identify_chain_model
    from .io import Log as Log
    from .io import load_plant as load_plant
    from .io import log_from_simulation as log_from_simulation
    from .io import open_log as open_log
    from .io import read_log as read_log
    from .io import read_plant as read_plant
    from .io import write_log as write_log
    from .io import write_plant as write_plant
    from .observers import ChainObserver as ChainObserver
    from .observers import DisturbanceObserver as DisturbanceObserver
    from .observers import KalmanDesign as KalmanDesign
    from .observers import KalmanEstimate as KalmanEstimate
    from .observers import PaperEstimate as PaperEstimate
    from .observers import PaperEstimator as PaperEstimator
    from .observers import ReflectedTorqueObserver as ReflectedTorqueObserver
    from .observers import SteadyStateKalman as SteadyStateKalman
    from .observers import TorqueModel as TorqueModel
    from .observers import TorqueSpec as TorqueSpec
    from .observers import kalman_design as kalman_design
    from .observers import kalman_filter as kalman_filter
    from .observers import paper_offline as paper_offline
    from .observers import rts_smoother as rts_smoother
    from .pipeline import Estimate as Estimate
    from .pipeline import EstimateOptions as EstimateOptions
    from .pipeline import IdentifyOptions as IdentifyOptions
    from .pipeline import estimate_log as estimate_log
    from .pipeline import identify_log as identify_log
    from .plant import PRESETS as PRESETS
    from .plant import Actuator as Actuator
    from .plant import Chain as Chain
    from .plant import Measurement as Measurement
    from .plant import ObserverGains as ObserverGains
    from .plant import Plant as Plant
    from .plant import PositionLoop as PositionLoop
    from .plant import SimulationResult as SimulationResult
    from .plant import SymbolicPlant as SymbolicPlant
    from .plant import TorqueProfile as TorqueProfile
    from .plant import modes as modes
    from .plant import preset as preset
    from .plant import quasi_static_compliance as quasi_static_compliance
    from .plant import simulate as simulate

__all__ = [
    "__version__", "FlexsenseError", "DataError", "ConfigError", "DesignError",
    "ObserverDesignError", "IdentificationError", "NumericalError", "Actuator", "Chain",
    "ObserverGains", "Plant", "PRESETS", "preset", "Measurement", "PositionLoop",
    "TorqueProfile", "SimulationResult", "simulate", "SymbolicPlant", "modes",
    "quasi_static_compliance", "Log", "read_log", "open_log", "write_log",
    "log_from_simulation", "load_plant", "read_plant", "write_plant", "ExcitationDesign",
    "multisine", "optimal_excitation", "resonance_bands", "rigid_excitation",
    "broadband_excitation", "IdentificationResult", "identify_actuator", "identify_chain",
    "identify_chain_model", "frequency_response", "fit_frequency_response",
    "DisturbanceObserver", "ReflectedTorqueObserver", "ChainObserver", "PaperEstimate",
    "PaperEstimator", "paper_offline", "TorqueModel", "KalmanDesign", "KalmanEstimate",
    "kalman_design", "SteadyStateKalman", "kalman_filter", "rts_smoother", "TorqueSpec",
    "friction_sign", "Contact", "TorqueController", "SensorlessTorqueLoop",
    "simulate_torque_control", "IdentifyOptions", "EstimateOptions", "Estimate",
    "identify_log", "estimate_log",
]
# __version__ is bound above; every other name on first use
__getattr__, __dir__ = lazy_names(__name__, __file__, __all__[1:])
