"""File boundary: CSV logs, TOML plant files, JSON results. Units are converted here only."""

from .atomic import atomic_write_bytes, atomic_write_text
from .log import (
    CURRENT_TIMINGS,
    Log,
    SamplingReport,
    format_table,
    log_from_simulation,
    read_log,
    read_signal,
    sampling_report,
    write_log,
    write_table,
)
from .plantfile import load_plant, plant_from_mapping, plant_to_toml, read_plant, read_toml, write_plant

__all__ = [
    "atomic_write_text", "atomic_write_bytes", "CURRENT_TIMINGS", "Log", "format_table",
    "SamplingReport", "log_from_simulation", "read_log",
    "read_signal", "sampling_report", "write_log", "write_table", "load_plant", "plant_from_mapping",
    "plant_to_toml", "read_plant", "read_toml", "write_plant",
]
