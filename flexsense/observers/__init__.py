"""Observers: the paper's disturbance, reflected-torque and chain observers, and more.

Every causal observer has a streaming ``step()`` and a batch ``run()`` built on the same
second-order sections (:mod:`flexsense.observers.filters`); ``paper_offline`` is the
zero-phase variant for logs.
"""

from .accuracy import comparison_window, estimate_errors
from .beam import BeamEstimate, CantileverObserver, cantilever_deflection, clamped_tip_deflection
from .chain import ChainEstimate, ChainObserver
from .compensation import CompensatedDoubleIntegrator
from .differentiators import (
    align_current,
    central_derivatives,
    proper_derivative,
    zero_phase_highpass,
    zero_phase_lowpass,
)
from .disturbance import DisturbanceObserver
from .filters import DiscreteFilter, discretize
from .kalman import (
    KalmanDesign,
    KalmanEstimate,
    SteadyStateKalman,
    TorqueModel,
    friction_sign,
    kalman_design,
    kalman_filter,
    rts_smoother,
)
from .paper import PaperEstimate, PaperEstimator, paper_offline
from .reflected import ActuatorVariations, ReflectedTorqueObserver
from .rigid import RigidMotion

__all__ = [
    "comparison_window", "estimate_errors",
    "KalmanDesign", "KalmanEstimate", "SteadyStateKalman", "TorqueModel", "friction_sign",
    "kalman_design",
    "kalman_filter", "rts_smoother",
    "BeamEstimate", "CantileverObserver", "cantilever_deflection", "clamped_tip_deflection",
    "ChainEstimate", "ChainObserver", "CompensatedDoubleIntegrator", "align_current",
    "central_derivatives", "proper_derivative", "zero_phase_lowpass", "zero_phase_highpass",
    "DisturbanceObserver",
    "DiscreteFilter", "discretize", "PaperEstimate", "PaperEstimator", "paper_offline",
    "ActuatorVariations", "ReflectedTorqueObserver", "RigidMotion",
]
