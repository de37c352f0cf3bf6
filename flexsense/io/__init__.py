"""File boundary: logs (CSV, gzip CSV, Parquet; MATLAB, HDF5 and TDMS read), TOML plant
files, atomic output. Column names and units are converted here only."""

from .atomic import atomic_write_bytes, atomic_write_file, atomic_write_text
from .columns import UNITS
from .log import (
    CURRENT_TIMINGS,
    Log,
    log_from_simulation,
    read_log,
    read_signal,
    write_log,
)
from .plantfile import load_plant, plant_from_mapping, plant_to_toml, read_plant, read_toml, write_plant
from .sampling import SamplingReport, sampling_report
from .spooled import LogSource, SpooledLog, open_log
from .tables import file_format, format_table, write_table, write_table_chunks
from .window import Window, windowed

__all__ = [
    "atomic_write_text", "atomic_write_bytes", "atomic_write_file", "CURRENT_TIMINGS", "Log", "format_table",
    "SamplingReport", "log_from_simulation", "read_log",
    "read_signal", "sampling_report", "write_log", "write_table", "load_plant", "plant_from_mapping",
    "plant_to_toml", "read_plant", "read_toml", "write_plant", "file_format",
    "LogSource", "SpooledLog", "open_log", "write_table_chunks", "Window", "windowed", "UNITS",
]
