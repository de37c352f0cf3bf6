"""The batch engine: run jobs on local worker processes or a Dask cluster, never lose work.

For each job the output folder receives ``NAME.json`` (the result, written last: its
presence means the job is complete) and, by step, ``NAME.estimate.csv`` and
``NAME.plant.toml``; every file is written atomically (temporary file + rename) by this
process, never by a worker, so a killed worker or a stopped run leaves no partial file.
``summary.json`` and ``summary.csv`` list every job with its status:

- ``ok``: run now; ``reused``: a result with the same input hash (log, plant, options,
  flexsense version; :func:`.jobs.job_hash`) was already there, its files unchanged since
  they were written (their SHA-256 in the result), so the job was not redone;
- ``failed``: with its error class and message (the other jobs go on);
- ``not-run``: the run was stopped (``should_stop``) before the job finished; the next
  run does it.

A failed job leaves any earlier result of the same name in place; that file's
``input_hash`` says which inputs it belongs to.

Backends: :class:`concurrent.futures.ProcessPoolExecutor` (``forkserver`` where the
platform has it, workers importing flexsense once) or a ``distributed.Client`` connected
to a scheduler address (the optional ``dask`` extra). Both run :func:`.jobs.run_job` and
return the same outcome, so the files are identical whichever backend ran them.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import dataclasses
import hashlib
import json
import math
import multiprocessing
import os
import signal
import threading
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from multiprocessing import forkserver
from pathlib import Path
from typing import Any

from ..errors import ConfigError, DataError, FlexsenseError
from ..io import atomic_write_text
from ..io.atomic import remove_stale_parts
from ..plant import PRESETS
from ..records import json_document
from .batch_report import SCHEMA_VERSION, BatchReport, JobRecord, summary_doc, write_summary
from .jobs import HashInterrupted, Job, JobOutcome, job_hash, run_job
from .out_folder import locked, refuse_outputs_on_inputs

__all__ = ["JobRecord", "BatchReport", "run_batch", "default_workers", "summary_doc",
           "write_summary"]
def default_workers() -> int:
    """The cores this process may use.

    Returns
    -------
    int
        At least 1.
    """
    try:
        return max(len(os.sched_getaffinity(0)), 1)
    except AttributeError:  # not on Linux
        return max(os.cpu_count() or 1, 1)


def _figures(result: Mapping[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for step, doc in result.items():
        for name, value in doc.get("parameters", {}).items():
            out[f"{step}.{name}"] = value
        for key in ("nrmse", "nrmse_varying", "band_coverage"):
            for name, value in doc.get(key, {}).items():
                out[f"{step}.{key}_{name}"] = value
    return out


def _write(out: Path, job: Job, digest: str, outcome: JobOutcome) -> None:
    """The job's files, the result JSON last (it marks the job complete)."""
    for suffix, text in outcome.texts.items():
        atomic_write_text(out / f"{job.name}.{suffix}", text)
    doc = {"schema_version": SCHEMA_VERSION, "kind": "batch-job", "name": job.name,
           "log": job.log, "plant": job.plant, "input_hash": digest,
           "options": job.options(),
           "outputs": [f"{job.name}.{suffix}" for suffix in outcome.texts],
           "output_sha256": {f"{job.name}.{suffix}": _sha256(text.encode())
                             for suffix, text in outcome.texts.items()},
           "result": dict(outcome.result)}
    text = json_document(doc)
    atomic_write_text(out / f"{job.name}.json", text)


def _reusable(out: Path, job: Job, digest: str) -> Mapping[str, Any] | None:
    """The earlier result of ``job`` when it is complete and its inputs are unchanged."""
    try:
        doc = json.loads((out / f"{job.name}.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not (isinstance(doc, dict) and doc.get("input_hash") == digest
            and isinstance(doc.get("result"), dict) and isinstance(doc.get("outputs"), list)):
        return None
    if not all(isinstance(f, str) and (out / f).is_file() for f in doc["outputs"]):
        return None
    sums = doc.get("output_sha256")
    if not isinstance(sums, dict) or set(sums) != set(doc["outputs"]):
        return None  # no checksums: a result this engine did not write whole
    for name, want in sums.items():  # a file changed since (edited, truncated): redone
        try:
            if _sha256((out / name).read_bytes()) != want:
                return None
        except OSError:
            return None
    result = doc["result"]
    return result if isinstance(result, Mapping) else None


def _sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def _worker_start(parent: int) -> None:
    """A worker leaves Ctrl-C to the parent, which stops the run and ends it, and ends
    itself when the parent is gone (killed with -9, it cannot end its workers: a worker
    left behind held 450 MB for 13 minutes)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)

    def watch() -> None:
        while True:
            time.sleep(PARENT_POLL)
            try:
                os.kill(parent, 0)
            except ProcessLookupError:
                os._exit(1)
            except PermissionError:  # alive, another user's: not ours to judge
                pass

    threading.Thread(target=watch, name="flexsense-parent-watch", daemon=True).start()


#: Seconds between a worker's looks at its parent.
PARENT_POLL = 0.5


# BLAS/OpenMP thread pools of the worker processes: one thread each, since the workers
# already occupy the cores (threads of their own would contend with the other workers
# for them). A value the user has set is kept.
_THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
                     "VECLIB_MAXIMUM_THREADS")


@contextlib.contextmanager
def _single_threaded_children() -> Iterator[None]:
    """Processes started inside inherit one-thread BLAS settings; ours are restored after."""
    added = [k for k in _THREAD_VARIABLES if k not in os.environ]
    for k in added:
        os.environ[k] = "1"
    try:
        yield
    finally:
        for k in added:
            os.environ.pop(k, None)


def _submitted(pool: cf.ProcessPoolExecutor, job: Job) -> Any:
    """The job's future; a pool that a dead worker broke while the jobs were being handed
    to it gives a future failed as the queued ones fail (so the job runs again once)."""
    try:
        return pool.submit(run_job, job)
    except cf.process.BrokenProcessPool as exc:
        failed: cf.Future[Any] = cf.Future()
        failed.set_exception(exc)
        return failed


class _LocalBackend:
    """Worker processes on this machine."""

    def __init__(self, workers: int) -> None:
        methods = multiprocessing.get_all_start_methods()
        self._ctx = multiprocessing.get_context("forkserver" if "forkserver" in methods
                                                else "spawn")
        self._workers = workers
        self._pool: cf.ProcessPoolExecutor | None = None
        self._before: set[Any] = set()
        self.name = f"local ({workers} worker{'s' if workers != 1 else ''})"

    def submit_all(self, jobs: list[Job]) -> list[Any]:
        with _single_threaded_children():
            if self._ctx.get_start_method() == "forkserver":
                self._ctx.set_forkserver_preload(["flexsense.pipeline.jobs"])
                forkserver.ensure_running()  # now, so it inherits the environment above
            if self._pool is not None:  # a pool a dead worker broke: a new one
                self._pool.shutdown(wait=False, cancel_futures=True)
            self._before = set(multiprocessing.active_children())
            pool = cf.ProcessPoolExecutor(max_workers=self._workers, mp_context=self._ctx,
                                          initializer=_worker_start, initargs=(os.getpid(),))
            self._pool = pool
            return [_submitted(pool, job) for job in jobs]

    def close(self, stop: bool) -> None:
        if self._pool is None:
            return
        if not stop:
            self._pool.shutdown(wait=True)
            return
        self._pool.shutdown(wait=False, cancel_futures=True)
        workers = [p for p in multiprocessing.active_children() if p not in self._before]
        for p in workers:
            p.terminate()
        for p in workers:
            p.join(5.0)


class _DaskBackend:
    """A Dask distributed cluster (``distributed.Client`` at ``address``)."""

    def __init__(self, address: str, timeout: float) -> None:
        scheme, sep, rest = address.partition("://")
        if (sep and scheme not in DASK_SCHEMES) or not (rest if sep else address).strip():
            raise ConfigError(f"--scheduler {address!r}: expected HOST:PORT or "
                              f"{'|'.join(DASK_SCHEMES)}://HOST:PORT")
        try:
            from distributed import Client  # optional extra: only --scheduler needs it
            from distributed.comm.addressing import parse_host_port
        except ImportError:
            raise ConfigError("--scheduler needs Dask: pip install 'flexsense[dask]'") from None
        if scheme in ("", "tcp", "tls"):  # checked before a Client exists: a half-made one
            try:                          # prints a traceback when it is collected
                parse_host_port(rest if sep else address, default_port=8786)
            except ValueError as exc:
                raise ConfigError(f"--scheduler {address!r}: expected HOST:PORT "
                                  f"([IPV6]:PORT) ({exc})") from None
        try:
            self._client = Client(address, set_as_default=False, timeout=timeout)
        except (OSError, TimeoutError, ValueError) as exc:
            raise ConfigError(f"--scheduler {address}: cannot connect within {timeout:g} s "
                              f"({exc})") from None
        self._futures: list[Any] = []
        self._asked: float = -math.inf
        self._since: float | None = None
        self.name = f"dask ({address})"

    def submit_all(self, jobs: list[Job]) -> list[Any]:
        # Dask's workers run one thread of BLAS each by default (nanny pre-spawn environ);
        # they may run in another folder: the paths they get are absolute
        self._futures = [self._client.submit(run_job, _absolute(job), pure=False)
                         for job in jobs]
        return self._futures

    def workerless(self) -> float:
        """Seconds the cluster has had no worker (0 while it has one), asked of the
        scheduler at most every 2 s."""
        now = time.monotonic()
        if now - self._asked >= 2.0:
            self._asked = now
            try:
                alive = bool(self._client.scheduler_info().get("workers"))
            except (OSError, TimeoutError):
                alive = False
            self._since = None if alive else (self._since or now)
        return 0.0 if self._since is None else now - self._since

    def cancel(self) -> None:
        """Cancel what was submitted and has not finished."""
        if self._futures:
            self._client.cancel(self._futures)

    def close(self) -> None:
        self._client.close()


#: Seconds to wait for a Dask scheduler, the address schemes Dask takes, and the seconds
#: without a worker after which the jobs still waiting fail.
CONNECT_TIMEOUT = 10.0
NO_WORKERS = 30.0
DASK_SCHEMES = ("tcp", "tls", "inproc", "ucx", "ws", "wss")


def _absolute(job: Job) -> Job:
    """The job with its files as absolute paths (presets stay names)."""
    return dataclasses.replace(
        job, log=os.path.abspath(job.log),
        plant=job.plant if job.plant in PRESETS else os.path.abspath(job.plant),
        join=None if job.join is None else dataclasses.replace(
            job.join, path=os.path.abspath(job.join.path)))


def _crash_outcome(job: Job, exc: BaseException) -> JobOutcome:
    if isinstance(exc, cf.process.BrokenProcessPool):
        return JobOutcome(job.name, False, error_class="WorkerDied",
                          message="a worker process died running it, twice (killed, crashed "
                          "or out of memory); run the batch again to retry")
    return JobOutcome(job.name, False, error_class=f"internal {type(exc).__name__}",
                      message=f"{exc} (the backend failed to run the job)")


# its options are keyword-only, as scipy's
def run_batch(jobs: list[Job], out: str | os.PathLike[str], *, workers: int | None = None,  # noqa: PLR0913
              scheduler: str | None = None,
              on_record: Callable[[JobRecord], None] | None = None,
              should_stop: Callable[[], bool] | None = None,
              poll: float = 0.05, timeout: float = CONNECT_TIMEOUT,
              inputs: Sequence[str] = ()) -> BatchReport:
    """Run ``jobs``, writing each one's outputs and the summary into ``out``.

    Parameters
    ----------
    jobs : list of Job
        Names must be unique.
    out : path
        Output folder (created when missing).
    workers : int, optional
        Local worker processes (default :func:`default_workers`); ignored with ``scheduler``.
    scheduler : str, optional
        Address of a Dask scheduler (``tcp://host:8786``): run the jobs there.
    on_record : callable, optional
        Called with each job's :class:`JobRecord` as it is settled (progress).
    should_stop : callable, optional
        Polled every ``poll`` seconds; when it returns True the run stops: pending jobs
        are cancelled, running ones ended, nothing partial is left, the summary is written.
    poll : float, optional
        Seconds between polls of the workers and of ``should_stop`` (default 0.05).
    timeout : float, optional
        Seconds to wait for the Dask scheduler (default :data:`CONNECT_TIMEOUT`).
    inputs : sequence of str, optional
        Files the run reads besides the jobs' own (the jobs file): no output may replace
        them.

    Returns
    -------
    BatchReport

    Raises
    ------
    ConfigError
        ``out`` is not a folder, duplicate job names, an output that would land on an
        input, another run holding ``out``, no Dask, or an unreachable scheduler.
    """
    folder = Path(out)
    if folder.exists() and not folder.is_dir():
        raise ConfigError(f"--out: {folder} exists and is not a folder")
    names = [j.name for j in jobs]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ConfigError(f"job names must be unique; repeated: {', '.join(dup)}")
    if workers is not None and workers < 1:
        raise ConfigError(f"--workers: expected at least 1, found {workers}")
    refuse_outputs_on_inputs(jobs, folder, inputs)
    # connect first: a wrong address or a missing Dask changes nothing on disk
    remote = _DaskBackend(scheduler, timeout) if scheduler else None
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with locked(folder):
            stale = tuple(str(p) for p in remove_stale_parts(folder))
            records, interrupted, backend_name = _run(jobs, folder, remote, workers, on_record,
                                                      should_stop or (lambda: False), poll)
            for job in jobs:
                if job.name not in records:
                    records[job.name] = JobRecord(job.name, job.log, job.plant, job.steps,
                                                  "not-run")
            report = BatchReport(tuple(records[n] for n in names), interrupted, backend_name,
                                 stale)
            write_summary(folder, report)
    finally:
        if remote is not None:
            remote.close()
    return report


def _hashed(jobs: list[Job], folder: Path, stop: Callable[[], bool],
            settle: Callable[..., None]) -> list[tuple[Job, str]] | None:
    """The jobs to run with their hashes; a job whose files cannot be read is settled as
    failed and one whose outputs are there as reused. None: a signal came while hashing."""
    todo: list[tuple[Job, str]] = []
    for job in jobs:
        try:
            digest = job_hash(job, should_stop=stop)
        except HashInterrupted:
            return None
        except OSError as exc:
            missing = job.log if not Path(job.log).is_file() else job.plant
            settle(job, "failed", error_class="DataError",
                   message=f"{missing}: cannot read ({exc.strerror or exc})")
            continue
        except FlexsenseError as exc:  # not a regular file (a FIFO would never end)
            settle(job, "failed", error_class=type(exc).__name__, message=str(exc))
            continue
        earlier = _reusable(folder, job, digest)
        if earlier is not None:
            settle(job, "reused", figures=_figures(earlier))
        else:
            todo.append((job, digest))
    return todo


def _collected(fut: Any, job: Job, digest: str, folder: Path, retry: bool
               ) -> JobOutcome | None:
    """A finished job's outcome, its outputs written where it succeeded (a failed write
    fails the job); None where its local pool broke under it and ``retry`` allows one
    more run (a dead worker breaks every job queued on its pool, not only its own)."""
    try:
        outcome: JobOutcome = fut.result()
    except cf.process.BrokenProcessPool as exc:
        if retry:
            return None
        outcome = _crash_outcome(job, exc)
    except Exception as exc:  # the backend, not the job, failed
        outcome = _crash_outcome(job, exc)
    if outcome.ok:
        try:
            _write(folder, job, digest, outcome)
        except (FlexsenseError, OSError) as exc:
            outcome = JobOutcome(job.name, False, error_class=DataError.__name__,
                                 message=f"writing the outputs failed: {exc}",
                                 seconds=outcome.seconds)
    return outcome


def _settle(settle: Callable[..., None], job: Job, outcome: JobOutcome) -> None:
    """A job that ran: ok with its figures, or failed with why."""
    if outcome.ok:
        settle(job, "ok", seconds=outcome.seconds, figures=_figures(outcome.result))
    else:
        settle(job, "failed", seconds=outcome.seconds, error_class=outcome.error_class,
               message=outcome.message)


def _run(jobs: list[Job], folder: Path, remote: _DaskBackend | None, workers: int | None,
         on_record: Callable[[JobRecord], None] | None, stop: Callable[[], bool],
         poll: float) -> tuple[dict[str, JobRecord], bool, str]:
    """Hash, reuse, submit and collect: the records by name, whether stopped, the backend."""
    records: dict[str, JobRecord] = {}

    def settle(job: Job, status: str, **kw: Any) -> None:
        rec = JobRecord(job.name, job.log, job.plant, job.steps, status, **kw)
        records[job.name] = rec
        if on_record is not None:
            on_record(rec)

    todo = _hashed(jobs, folder, stop, settle)
    if todo is None:  # a signal while hashing: the rest are not run
        return records, True, "none"
    interrupted = False
    backend_name = "none"
    if todo and not stop():
        backend = remote or _LocalBackend(min(workers or default_workers(), len(todo)))
        backend_name = backend.name
        futures = backend.submit_all([job for job, _ in todo])
        pending = dict(zip(futures, todo))
        # a dead worker breaks the local pool and every job queued on it: those are run
        # again once on a new pool, so that it costs only the job it was running
        again: list[tuple[Job, str]] = []
        tried: set[str] = set()
        try:
            while pending or again:
                if again and not pending:
                    pending = dict(zip(backend.submit_all([j for j, _ in again]), again))
                    again = []
                done = [f for f in pending if f.done()]
                for fut in done:
                    job, digest = pending.pop(fut)
                    retry = isinstance(backend, _LocalBackend) and job.name not in tried
                    outcome = _collected(fut, job, digest, folder, retry)
                    if outcome is None:  # its pool broke under it: run it again, once
                        tried.add(job.name)
                        again.append((job, digest))
                        continue
                    _settle(settle, job, outcome)
                if (pending or again) and stop():
                    interrupted = True
                    break
                if remote is not None and pending and remote.workerless() > NO_WORKERS:
                    for job, _ in pending.values():  # they would wait for ever
                        settle(job, "failed", error_class="NoWorkers",
                               message=f"the Dask cluster has had no worker for "
                                       f"{NO_WORKERS:g} s; start workers and run again")
                    break
                if not done:
                    time.sleep(poll)
        finally:
            if isinstance(backend, _LocalBackend):
                backend.close(stop=bool(pending))
            elif pending:  # a Dask cluster: the caller closes the client
                backend.cancel()
    else:
        interrupted = bool(todo)
    return records, interrupted, backend_name
