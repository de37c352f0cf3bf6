"""Identification: the paper's two off-line experiments as constrained least squares."""

from .actuator import identify_actuator
from .chain import identify_chain
from .frf import FrequencyResponse, frequency_response
from .frf_fit import FrequencyFit, fit_frequency_response
from .lsq import Compressed, LeastSquaresSolution, compress, solve_bounded
from .model import DEFAULT_FREE, FREE_PARAMETERS, identify_chain_model, parse_free
from .regressors import MotorSignals, default_bandwidth, motor_signals
from .results import FitSeries, IdentificationResult, SolverInfo

__all__ = [
    "identify_actuator", "identify_chain", "identify_chain_model", "Compressed", "LeastSquaresSolution", "compress",
    "solve_bounded", "parse_free", "FREE_PARAMETERS", "DEFAULT_FREE", "MotorSignals",
    "default_bandwidth", "motor_signals", "FrequencyResponse", "frequency_response",
    "FrequencyFit", "fit_frequency_response",
    "FitSeries", "IdentificationResult", "SolverInfo",
]
