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

import importlib
from typing import TYPE_CHECKING, Any

from .version import __version__

if TYPE_CHECKING:
    from .errors import (
        FlexsenseError,
        DataError,
        ConfigError,
        DesignError,
        ObserverDesignError,
        IdentificationError,
    )
    from .plant import (
        Actuator,
        Chain,
        ObserverGains,
        Plant,
        PRESETS,
        preset,
        Measurement,
        PositionLoop,
        TorqueProfile,
        SimulationResult,
        simulate,
        SymbolicPlant,
        modes,
        quasi_static_compliance,
    )
    from .io import (
        Log,
        read_log,
        write_log,
        log_from_simulation,
        load_plant,
        read_plant,
        write_plant,
    )
    from .excitation import (
        ExcitationDesign,
        multisine,
        optimal_excitation,
        resonance_bands,
        rigid_excitation,
        broadband_excitation,
    )
    from .ident import (
        IdentificationResult,
        identify_actuator,
        identify_chain,
        identify_chain_model,
    )
    from .observers import (
        DisturbanceObserver,
        ReflectedTorqueObserver,
        ChainObserver,
        PaperEstimate,
        PaperEstimator,
        paper_offline,
        TorqueModel,
        KalmanDesign,
        KalmanEstimate,
        kalman_design,
        SteadyStateKalman,
        kalman_filter,
        rts_smoother,
    )
    from .control import (
        Contact,
        TorqueController,
        SensorlessTorqueLoop,
        simulate_torque_control,
    )
    from .pipeline import (
        IdentifyOptions,
        EstimateOptions,
        Estimate,
        identify_log,
        estimate_log,
    )

# the public names, by the subpackage that defines them
_PUBLIC: dict[str, tuple[str, ...]] = {
    "errors": (
        "FlexsenseError", "DataError", "ConfigError", "DesignError", "ObserverDesignError",
        "IdentificationError",
    ),
    "plant": (
        "Actuator", "Chain", "ObserverGains", "Plant", "PRESETS", "preset", "Measurement",
        "PositionLoop", "TorqueProfile", "SimulationResult", "simulate", "SymbolicPlant", "modes",
        "quasi_static_compliance",
    ),
    "io": (
        "Log", "read_log", "write_log", "log_from_simulation", "load_plant", "read_plant",
        "write_plant",
    ),
    "excitation": (
        "ExcitationDesign", "multisine", "optimal_excitation", "resonance_bands",
        "rigid_excitation", "broadband_excitation",
    ),
    "ident": (
        "IdentificationResult", "identify_actuator", "identify_chain", "identify_chain_model",
    ),
    "observers": (
        "DisturbanceObserver", "ReflectedTorqueObserver", "ChainObserver", "PaperEstimate",
        "PaperEstimator", "paper_offline", "TorqueModel", "KalmanDesign", "KalmanEstimate",
        "kalman_design", "SteadyStateKalman", "kalman_filter", "rts_smoother",
    ),
    "control": (
        "Contact", "TorqueController", "SensorlessTorqueLoop", "simulate_torque_control",
    ),
    "pipeline": (
        "IdentifyOptions", "EstimateOptions", "Estimate", "identify_log", "estimate_log",
    ),
}
_SUBMODULE_OF = {name: module for module, names in _PUBLIC.items() for name in names}

__all__ = ["__version__", *_SUBMODULE_OF]


def __getattr__(name: str) -> Any:
    """Import the public name ``name`` from its subpackage on first use."""
    try:
        module = _SUBMODULE_OF[name]
    except KeyError:
        raise AttributeError(f"module 'flexsense' has no attribute {name!r}") from None
    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
