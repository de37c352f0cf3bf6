"""Identification: the paper's two off-line experiments as constrained least squares."""

from __future__ import annotations

from typing import TYPE_CHECKING

from ..lazy import lazy_names

if TYPE_CHECKING:
    from .actuator import identify_actuator as identify_actuator
    from .chain import identify_chain as identify_chain
    from .frf import FrequencyResponse as FrequencyResponse
    from .frf import frequency_response as frequency_response
    from .frf_fit import FrequencyFit as FrequencyFit
    from .frf_fit import fit_frequency_response as fit_frequency_response
    from .lsq import Compressed as Compressed
    from .lsq import LeastSquaresSolution as LeastSquaresSolution
    from .lsq import compress as compress
    from .lsq import solve_bounded as solve_bounded
    from .model import DEFAULT_FREE as DEFAULT_FREE
    from .model import FREE_PARAMETERS as FREE_PARAMETERS
    from .model import identify_chain_model as identify_chain_model
    from .model import parse_free as parse_free
    from .regressors import MotorSignals as MotorSignals
    from .regressors import default_bandwidth as default_bandwidth
    from .regressors import motor_signals as motor_signals
    from .results import FitSeries as FitSeries
    from .results import IdentificationResult as IdentificationResult
    from .results import SolverInfo as SolverInfo

__all__ = [
    "identify_actuator", "identify_chain", "identify_chain_model", "Compressed",
    "LeastSquaresSolution", "compress", "solve_bounded", "parse_free", "FREE_PARAMETERS",
    "DEFAULT_FREE", "MotorSignals", "default_bandwidth", "motor_signals",
    "FrequencyResponse", "frequency_response", "FrequencyFit", "fit_frequency_response",
    "FitSeries", "IdentificationResult", "SolverInfo",
]
__getattr__, __dir__ = lazy_names(__name__, __file__, __all__)
