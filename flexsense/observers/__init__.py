"""Observers: the paper's disturbance, reflected-torque and chain observers, and more.

Every causal observer has a streaming ``step()`` and a batch ``run()`` built on the same
discrete transfer functions ``(b, a)`` (:class:`flexsense.dsp.DiscreteFilter`);
``paper_offline`` is the zero-phase variant for logs.
"""

from .accuracy import comparison_window, estimate_errors
from .beam import BeamEstimate, CantileverObserver, cantilever_deflection, clamped_tip_deflection
from .chain import ChainEstimate, ChainObserver
from .compensation import CompensatedDoubleIntegrator
from .disturbance import DisturbanceObserver
from .kalman import (
    KalmanDesign,
    KalmanEstimate,
    SteadyStateKalman,
    kalman_design,
    kalman_filter,
)
from .paper import PaperEstimate, PaperEstimator, paper_offline
from .reflected import ActuatorVariations, ReflectedTorqueObserver
from .rigid import RigidMotion
from .smoother import filter_chunks, rts_smoother, smoother_chunks
from .torque_model import TorqueModel, TorqueSpec

__all__ = [
    "comparison_window", "estimate_errors",
    "KalmanDesign", "KalmanEstimate", "SteadyStateKalman", "TorqueModel", "TorqueSpec",
    "kalman_design",
    "kalman_filter", "rts_smoother", "smoother_chunks", "filter_chunks",
    "BeamEstimate", "CantileverObserver", "cantilever_deflection", "clamped_tip_deflection",
    "ChainEstimate", "ChainObserver", "CompensatedDoubleIntegrator", "DisturbanceObserver",
    "PaperEstimate", "PaperEstimator", "paper_offline",
    "ActuatorVariations", "ReflectedTorqueObserver", "RigidMotion",
]
