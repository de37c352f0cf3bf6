"""Signal processing below the estimators: discrete filters with two faces, proper and
zero-phase differentiation, and the friction sign from the encoder.

This floor imports only numpy, scipy and :mod:`flexsense.errors`; the observers and the
identifications build on it.
"""

from .chunked import (
    DEFAULT_CHUNK,
    SPILL_ROWS,
    RowStore,
    chunk_ranges,
    every_row,
    mth_of,
    zero_phase_lowpass_chunks,
)
from .differentiators import (
    align_current,
    central_derivatives,
    held_from_sampled,
    lowpass_design,
    proper_derivative,
    zero_phase_highpass,
    zero_phase_lowpass,
)
from .filters import DiscreteFilter, check_gain, check_sample, discretize_tf
from .friction import friction_sign, friction_sign_chunks, friction_velocity_chunks

__all__ = [
    "DiscreteFilter", "discretize_tf", "check_gain", "check_sample",
    "proper_derivative", "zero_phase_lowpass", "zero_phase_highpass", "central_derivatives",
    "align_current", "held_from_sampled", "friction_sign", "lowpass_design",
    "DEFAULT_CHUNK", "SPILL_ROWS", "RowStore", "chunk_ranges", "zero_phase_lowpass_chunks",
    "friction_sign_chunks", "friction_velocity_chunks", "every_row", "mth_of",
]
