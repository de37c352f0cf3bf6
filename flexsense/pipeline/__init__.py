"""Jobs on logs: the steps behind ``identify``/``estimate`` and the batch engine.

Sits between :mod:`flexsense.io` and :mod:`flexsense.cli` in the one-way import order
(``plant`` ← ``excitation``, ``observers``, ``ident`` ← ``control`` ← ``io`` ← ``pipeline``
← ``cli``).
"""

from .batch import BatchReport, JobRecord, default_workers, run_batch, summary_doc
from .changes import Alarm, cusum_threshold, detect_changes
from .estimation import Estimate, EstimateTable, estimate_log, estimate_table
from .jobs import (
    STEP_OPTIONS,
    STEPS,
    Job,
    JobOutcome,
    check_job_name,
    job_hash,
    jobs_from_logs,
    read_jobs,
    run_job,
)
from .monitor import MonitorResult, MonitorWindow, monitor_windows, run_monitor
from .options import EstimateOptions, IdentifyOptions
from .steps import check_truth_matches, identify_log

__all__ = [
    "BatchReport", "JobRecord", "default_workers", "run_batch", "summary_doc", "STEPS", "STEP_OPTIONS", "Job",
    "JobOutcome", "check_job_name", "job_hash", "jobs_from_logs", "read_jobs", "run_job",
    "Estimate", "EstimateOptions", "IdentifyOptions", "check_truth_matches", "estimate_log",
    "identify_log", "EstimateTable", "estimate_table", "Alarm", "cusum_threshold",
    "detect_changes", "MonitorResult", "MonitorWindow", "monitor_windows", "run_monitor",
]
