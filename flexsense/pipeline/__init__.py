"""Jobs on logs: the steps behind ``identify``/``estimate`` and the batch engine.

Sits between :mod:`flexsense.io` and :mod:`flexsense.cli` in the one-way import order
(``plant`` ← ``excitation``, ``observers``, ``ident`` ← ``control`` ← ``io`` ← ``pipeline``
← ``cli``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from ..lazy import lazy_names

if TYPE_CHECKING:
    from .batch import BatchReport as BatchReport
    from .batch import JobRecord as JobRecord
    from .batch import default_workers as default_workers
    from .batch import run_batch as run_batch
    from .batch import summary_doc as summary_doc
    from .changes import Alarm as Alarm
    from .changes import cusum_threshold as cusum_threshold
    from .changes import detect_changes as detect_changes
    from .estimation import Estimate as Estimate
    from .estimation import EstimateTable as EstimateTable
    from .estimation import estimate_log as estimate_log
    from .estimation import estimate_table as estimate_table
    from .inputs import check_truth_matches as check_truth_matches
    from .jobs import STEP_OPTIONS as STEP_OPTIONS
    from .jobs import STEPS as STEPS
    from .jobs import Job as Job
    from .jobs import JobOutcome as JobOutcome
    from .jobs import check_job_name as check_job_name
    from .jobs import job_hash as job_hash
    from .jobs import jobs_from_logs as jobs_from_logs
    from .jobs import read_jobs as read_jobs
    from .jobs import run_job as run_job
    from .monitor import MonitorResult as MonitorResult
    from .monitor import MonitorWindow as MonitorWindow
    from .monitor import monitor_windows as monitor_windows
    from .monitor import run_monitor as run_monitor
    from .options import EstimateOptions as EstimateOptions
    from .options import IdentifyOptions as IdentifyOptions
    from .steps import identify_log as identify_log

__all__ = [
    "BatchReport", "JobRecord", "default_workers", "run_batch", "summary_doc", "STEPS",
    "STEP_OPTIONS", "Job", "JobOutcome", "check_job_name", "job_hash", "jobs_from_logs",
    "read_jobs", "run_job", "Estimate", "EstimateOptions", "IdentifyOptions",
    "check_truth_matches", "estimate_log", "identify_log", "EstimateTable",
    "estimate_table", "Alarm", "cusum_threshold", "detect_changes", "MonitorResult",
    "MonitorWindow", "monitor_windows", "run_monitor",
]
__getattr__, __dir__ = lazy_names(__name__, __file__, __all__)
