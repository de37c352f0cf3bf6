"""Hostile inputs, OS faults and dying processes (issue 17): every case through the command
line gets its exit code, one line on stderr naming what was wrong, no traceback
and no output file; the batch keeps its outputs off its inputs, holds a lock on its folder,
survives a killed worker and leaves no process behind a killed parent."""

from __future__ import annotations

import concurrent.futures as cf
import math
import os
import re
import signal
import subprocess
import sys
import threading
import time
from argparse import Namespace
from pathlib import Path

import numpy as np
import pytest

from flexsense import log_from_simulation, multisine, preset, simulate
from flexsense.cli.main import Terminated, _run
from flexsense.io import write_log
from flexsense.pipeline import batch as batch_module
from flexsense.pipeline import out_folder
from flexsense.pipeline.jobs import Job
from flexsense.records import json_document

TABLE1 = preset("table1")
ROOT = os.geteuid() == 0 if hasattr(os, "geteuid") else False


@pytest.fixture(scope="module")
def base(tmp_path_factory):
    """A good 3 s Table I log, its columns, and a scratch folder."""
    folder = tmp_path_factory.mktemp("reliability")
    run = simulate(TABLE1, multisine(3.0, 1000.0, 0.1, (1.0, 30.0)), 1000.0, seed=1)
    log = log_from_simulation(run)
    path = folder / "ok.csv"
    write_log(path, log)
    return folder, path, log


def _csv(path: Path, header: str, rows: np.ndarray | list[str]) -> Path:
    if isinstance(rows, np.ndarray):
        body = "\n".join(",".join(repr(float(v)) for v in row) for row in rows)
    else:
        body = "\n".join(rows)
    path.write_text(header + "\n" + body + "\n")
    return path


def _columns(log, **replace):
    """time, current, position of ``log`` with columns replaced."""
    cols = {"time": log.time, "current": log.current, "position": log.position}
    cols.update(replace)
    return np.column_stack([cols["time"], cols["current"], cols["position"]])


def _one_line(r, code, want):
    assert r.code == code, (r.code, r.err)
    lines = r.err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in r.err, r.err
    assert want in lines[0], lines[0]


def _nothing_new(folder: Path, before: set[str]) -> None:
    assert {p.name for p in folder.iterdir()} == before


# ------------------------------------------------------------------ hostile logs


LOG_CASES = {
    "positions of ±1e308": (
        lambda log: _columns(log, position=np.where(np.arange(log.n_samples) % 2, 1e308,
                                                    -1e308)),
        "expected a number of magnitude at most 1e+100"),
    "a current of 1e200": (lambda log: _columns(log, current=np.full(log.n_samples, 1e200)),
                           "magnitude at most"),
    "a time column spanning ±1e307": (
        lambda log: _columns(log, time=np.linspace(-1e307, 1e307, log.n_samples)),
        "magnitude at most"),
    "positions of 1e101": (lambda log: _columns(log, position=log.position + 1e101),
                           "magnitude at most"),
}


@pytest.mark.parametrize("case", sorted(LOG_CASES))
@pytest.mark.parametrize("command", ["validate", "estimate", "identify"])
def test_overflowing_values_are_refused(cli, base, tmp_path, case, command):
    """Measured before: an all-NaN estimate with exit 0, "ok, 0 Hz, duration inf"."""
    _, _, log = base
    make, want = LOG_CASES[case]
    path = _csv(tmp_path / "log.csv", "time,current,position", make(log))
    out = tmp_path / "out.csv"
    argv = {"validate": ("validate", path),
            "estimate": ("estimate", "--plant", "table1", path, "--method", "smoother",
                         "--out", out),
            "identify": ("identify", "actuator", "--plant", "table1-actuator", path,
                         "--out", tmp_path / "p.toml")}[command]
    _one_line(cli(*argv), 3, want)
    assert not out.exists() and not (tmp_path / "p.toml").exists()


@pytest.mark.parametrize("current", [0.0, 0.5])
def test_a_current_without_excitation_is_exit_4(cli, base, tmp_path, current):
    """All-zero or constant current: before, a LinAlgError traceback (exit 1); now the fit
    says what it lacks (the motor does not move, or the model explains nothing)."""
    want = ""
    _, _, log = base
    path = _csv(tmp_path / "flat.csv", "time,current,position",
                _columns(log, current=np.full(log.n_samples, current)))
    r = cli("identify", "actuator", "--plant", "table1-actuator", path, "--out",
            tmp_path / "p.toml")
    _one_line(r, 4, want)
    assert not (tmp_path / "p.toml").exists()


@pytest.mark.parametrize("cell", ["1_000", "0x10", "1e", "--1", "1,5"])
def test_cells_python_would_take_but_a_csv_does_not(cli, base, tmp_path, cell):
    _, _, log = base
    rows = [f"{float(t)!r},{float(i)!r},{float(p)!r}"
            for t, i, p in zip(log.time, log.current, log.position)]
    rows[5] = f"{float(log.time[5])!r},{cell},{float(log.position[5])!r}"
    path = _csv(tmp_path / "cell.csv", "time,current,position", rows)
    r = cli("validate", path)
    assert r.code == 3 and len(r.err.strip().splitlines()) == 1, r.err
    assert "row 7" in r.err, r.err


@pytest.mark.parametrize("kind", ["fifo", "dev-zero", "dev-null", "folder"])
@pytest.mark.parametrize("command", ["validate", "estimate"])
def test_only_regular_files_are_read(cli, tmp_path, kind, command):
    """A FIFO hung `validate` until kill -9; /dev/zero was hashed forever by a batch."""
    if kind == "fifo":
        if not hasattr(os, "mkfifo"):
            pytest.skip("no FIFOs on this system")
        path = tmp_path / "pipe.csv"
        os.mkfifo(path)
        want = "found a FIFO"
    elif kind == "folder":
        path = tmp_path / "logs"
        path.mkdir()
        want = "found a directory"
    else:
        path = Path("/dev/zero" if kind == "dev-zero" else "/dev/null")
        if not path.exists():
            pytest.skip(f"{path} does not exist here")
        want = "found a device"
    argv = ("validate", path) if command == "validate" else (
        "estimate", "--plant", "table1", path, "--method", "smoother", "--out",
        tmp_path / "e.csv")
    t0 = time.perf_counter()
    _one_line(cli(*argv), 3, want)
    assert time.perf_counter() - t0 < 5.0
    assert not (tmp_path / "e.csv").exists()


# ------------------------------------------------------------------ hostile plants


def _plant_cases(tmp_path: Path) -> dict[str, tuple[Path, int, str]]:
    deep = tmp_path / "deep.toml"
    deep.write_text("a = " + "[" * 100_000 + "]" * 100_000 + "\n")
    digits = tmp_path / "digits.toml"
    digits.write_text("[actuator]\ninertia = " + "9" * 400 + "\ntorque_constant = 0.1\n")
    stiff = tmp_path / "stiff.toml"
    stiff.write_text("[actuator]\ninertia = 2e-5\ntorque_constant = 0.1\n[chain]\n"
                     "inertias = [1e-5, 1e-5]\nstiffness = 1e300\ndamping = 0.001\n")
    folder = tmp_path / "plant.toml"
    folder.mkdir()
    cases = {"nested 100,000 deep": (deep, 3, "nested too deeply"),
             "a 400-digit integer": (digits, 3, "an integer of 400 digits"),
             "stiffness 1e300": (stiff, 4, "the simulation diverged at sample 1"),
             "a folder": (folder, 3, "found a directory")}
    if hasattr(os, "mkfifo"):
        fifo = tmp_path / "fifo.toml"
        os.mkfifo(fifo)
        cases["a FIFO"] = (fifo, 3, "found a FIFO")
    return cases


def test_hostile_plant_files(cli, tmp_path):
    """Before: RecursionError, OverflowError tracebacks; a NaN log from row 2 with exit 0;
    a FIFO plant file hung the command."""
    plants = tmp_path / "plants"
    plants.mkdir()
    for name, (path, code, want) in _plant_cases(plants).items():
        out = tmp_path / "log.csv"
        r = cli("simulate", "--plant", path, "--signal", "multisine", "--duration", "0.5",
                "--fs", "1000", "--out", out)
        _one_line(r, code, want)
        assert not out.exists(), name


def test_a_toml_file_too_large_is_refused(cli, tmp_path, monkeypatch):
    import flexsense.io.plantfile as plantfile

    monkeypatch.setattr(plantfile, "MAX_TOML_BYTES", 100)
    path = tmp_path / "big.toml"
    path.write_text("[actuator]\ninertia = 2e-5\ntorque_constant = 0.1\n" + "# pad\n" * 40)
    _one_line(cli("validate", path), 3, "expected a TOML file of at most 100")


# ------------------------------------------------------------------ options


@pytest.mark.parametrize("argv, code, want", [
    (("simulate", "--seed", "-1"), 2, "expected an integer in [0, 2^63)"),
    (("simulate", "--seed", "1.5"), 2, "expected an integer >= 0"),
    (("simulate", "--seed", str(2**64)), 2, "expected an integer in [0, 2^63)"),
    (("estimate", "--current-noise", "1e300"), 3, "the process noise overflows"),
    (("estimate", "--current-noise", "-1"), 2, "--current-noise"),
    (("estimate", "--current-noise", "loud"), 2, "--current-noise"),
    (("estimate", "--torque-intensity", "0"), 2, "--torque-intensity"),
    (("estimate", "--torque-intensity", "inf"), 2, "--torque-intensity"),
    (("estimate", "--torque-model", "bogus"), 2, "harmonic:FREQ_RAD_S or auto"),
    (("estimate", "--torque-model", "auto", "--torque-intensity", "5"), 2,
     "with torque_model 'auto' give 'auto' or 'default'"),
    (("estimate", "--delay", "5"), 2, "expected seconds within +-1 s"),
    (("estimate", "--delay", "soon"), 2, "expected seconds or 'auto'"),
    (("identify-chain", "--delay", "auto"), 2, "delay: 'auto' is the actuator's"),
    (("simulate", "--speed", "3"), 2, "--speed needs --loop position"),
    (("simulate", "--fs", "1e10"), 3, "samples need about 1.2e+03 GB, this machine has"),
    (("simulate", "--duration", "1e7"), 3, "samples need about"),
    (("identify-chain", "--method", "corrected", "--per-spring"), 2,
     "--per-spring needs --method model"),
])
def test_bad_option_values(cli, base, tmp_path, argv, code, want):
    _, log, _ = base
    out = tmp_path / "out.csv"
    command, *rest = argv
    if command == "simulate":  # the case's own --duration or --fs, else these
        given = {w for w in rest if w.startswith("--")}
        defaults = [w for opt, value in (("--duration", "0.5"), ("--fs", "1000"))
                    if opt not in given for w in (opt, value)]
        full = ("simulate", "--plant", "table1", "--signal", "multisine", *defaults, *rest,
                "--out", out)
    elif command == "estimate":
        full = ("estimate", "--plant", "table1", log, "--method", "smoother", *rest,
                "--out", out)
    else:
        full = ("identify", "chain", "--plant", "table1", log, *rest, "--out", out)
    _one_line(cli(*full), code, want)
    assert not out.exists()


# ------------------------------------------------------------------ destinations


@pytest.mark.parametrize("where, want", [
    ("folder", "is a folder, expected a file name"),
    ("below-a-file", "is a file, not a folder"),
    ("missing-folder", "does not exist"),
    ("the-input", "is one of the command's inputs"),
])
@pytest.mark.parametrize("command", ["estimate", "simulate", "identify", "excite", "frf"])
def test_bad_destinations_are_refused_before_any_work(cli, base, tmp_path, where, want,
                                                      command):
    """Before: an IsADirectoryError traceback after the work (`--out` a folder), and
    `--plot nodir/p.png` exit 3 after the CSV was written."""
    _, good, _ = base
    log = tmp_path / "in.csv"
    log.write_bytes(good.read_bytes())
    (tmp_path / "dir").mkdir()
    if where == "the-input":
        if command in ("simulate", "excite"):
            pytest.skip("reads no log")
        out = log
    else:
        out = {"folder": tmp_path / "dir", "below-a-file": log / "x.csv",
               "missing-folder": tmp_path / "nodir" / "x.csv"}[where]
    before = {p.name for p in tmp_path.iterdir()}
    argv = {"estimate": ("estimate", "--plant", "table1", log, "--method", "smoother"),
            "simulate": ("simulate", "--plant", "table1", "--signal", "multisine",
                         "--duration", "0.5", "--fs", "1000"),
            "identify": ("identify", "actuator", "--plant", "table1-actuator", log),
            "excite": ("excite", "--plant", "table1", "--kind", "rigid", "--duration", "1",
                       "--fs", "1000", "--amplitude", "1"),
            "frf": ("frf", "--plant", "table1", log)}[command]
    t0 = time.perf_counter()
    _one_line(cli(*argv, "--out", out), 3, want)
    assert time.perf_counter() - t0 < 20.0
    _nothing_new(tmp_path, before)
    assert log.read_bytes() == good.read_bytes()


def test_a_plot_that_cannot_be_written_stops_before_the_estimate(cli, base, tmp_path):
    _, log, _ = base
    r = cli("estimate", "--plant", "table1", log, "--method", "smoother", "--out",
            tmp_path / "e.csv", "--plot", tmp_path / "nodir" / "p.png")
    _one_line(r, 3, "the folder")
    assert not (tmp_path / "e.csv").exists()


@pytest.mark.skipif(ROOT, reason="root writes into read-only folders")
def test_a_read_only_folder_is_refused(cli, base, tmp_path):
    _, log, _ = base
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        _one_line(cli("estimate", "--plant", "table1", log, "--method", "smoother", "--out",
                      ro / "e.csv"), 3, "cannot be written")
    finally:
        ro.chmod(0o755)


def test_outputs_follow_the_umask(cli, base, tmp_path):
    """Before: every output 0600 whatever the umask."""
    _, log, _ = base
    old = os.umask(0o027)
    try:
        assert cli("estimate", "--plant", "table1", log, "--method", "smoother",
                   "--torque-intensity", "default", "--out", tmp_path / "e.csv").code == 0
    finally:
        os.umask(old)
    assert (tmp_path / "e.csv").stat().st_mode & 0o777 == 0o640


def test_a_full_file_system_is_one_line(cli, base, tmp_path, monkeypatch):
    """ENOSPC while the estimate is written (simulated: the write raises it): one line
    naming the destination, exit 3, no partial file."""
    _, log, _ = base
    import flexsense.io.atomic as atomic

    real = atomic.os.fsync

    def full(fd):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(atomic.os, "fsync", full)
    r = cli("estimate", "--plant", "table1", log, "--method", "smoother",
            "--torque-intensity", "default", "--out", tmp_path / "e.csv")
    monkeypatch.setattr(atomic.os, "fsync", real)
    _one_line(r, 3, "e.csv: cannot be written (No space left on device)")
    assert list(tmp_path.iterdir()) == []


def test_non_finite_figures_become_null_in_json():
    """A NaN in one job's result crashed the whole batch (json.dumps(allow_nan=False))."""
    assert json_document({"a": math.nan, "b": [1.0, math.inf]}) == \
        '{\n  "a": null,\n  "b": [\n    1.0,\n    null\n  ]\n}\n'


def test_a_diverged_estimate_is_exit_4_and_writes_nothing(cli, base, tmp_path, monkeypatch):
    """Non-finite values are checked before anything is written: the store's first NaN
    (injected here into the smoother's output) is named, with its row and time."""
    _, log, _ = base
    import flexsense.pipeline.estimation as estimation

    real = estimation.smoother_chunks

    def poisoned(plant, design, n, rows, put, **kw):
        def bad(a, states):
            states = states.copy()
            if a <= 1500 < a + states.shape[0]:
                states[1500 - a:, 0] = np.nan
            put(a, states)
        return real(plant, design, n, rows, bad, **kw)

    monkeypatch.setattr(estimation, "smoother_chunks", poisoned)
    r = cli("estimate", "--plant", "table1", log, "--method", "smoother", "--json",
            "--out", tmp_path / "e.csv")
    _one_line(r, 4, "the estimate diverged: tau_ref is not finite from row 1502 (t = 1.5 s)")
    assert r.out == "" and not (tmp_path / "e.csv").exists()


# ------------------------------------------------------------------ the batch


def test_no_batch_output_lands_on_an_input(cli, base, tmp_path):
    """Logs a.csv and a.estimate.csv batched into their own folder: job a overwrote the
    input a.estimate.csv, exit 0."""
    _, good, _ = base
    for name in ("a.csv", "a.estimate.csv"):
        (tmp_path / name).write_bytes(good.read_bytes())
    r = cli("batch", tmp_path / "a.csv", tmp_path / "a.estimate.csv", "--plant", "table1",
            "--out", tmp_path)
    _one_line(r, 3, "a.estimate.csv in --out is one of the command's inputs")
    assert (tmp_path / "a.estimate.csv").read_bytes() == good.read_bytes()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.csv", "a.estimate.csv"]


def test_a_second_run_on_one_folder_refuses(cli, base, tmp_path):
    _, good, _ = base
    out = tmp_path / "out"
    out.mkdir()
    held = threading.Event()
    release = threading.Event()

    def hold():
        with out_folder.locked(out):
            held.set()
            release.wait(30)

    t = threading.Thread(target=hold)
    t.start()
    try:
        assert held.wait(10)
        r = cli("batch", good, "--plant", "table1", "--out", out)
        _one_line(r, 3, "another flexsense batch")
        assert f"(pid {os.getpid()})" in r.err
    finally:
        release.set()
        t.join()
    assert not (out / out_folder.LOCK_NAME).exists()


def test_stale_part_files_are_cleaned_and_special_files_fail_their_job(cli, base, tmp_path):
    _, good, _ = base
    out = tmp_path / "out"
    out.mkdir()
    (out / ".good.estimate.csv.flexsense-abc123.part").write_text("half a file")
    logs = [good]
    if hasattr(os, "mkfifo"):
        fifo = tmp_path / "pipe.csv"
        os.mkfifo(fifo)
        logs.append(fifo)
    t0 = time.perf_counter()
    r = cli("batch", *logs, "--plant", "table1", "--out", out, "--workers", "1",
            "--torque-intensity", "default")
    assert time.perf_counter() - t0 < 60
    assert r.code == (5 if len(logs) > 1 else 0), r.err
    assert not list(out.glob(".*.part"))
    if len(logs) > 1:
        assert "pipe.csv: expected a file, found a FIFO" in (out / "summary.csv").read_text()


def _logs(folder: Path, good: Path, n: int) -> list[Path]:
    paths = []
    for k in range(n):
        p = folder / f"run{k}.csv"
        p.write_bytes(good.read_bytes())
        paths.append(p)
    return paths


def _descendants(pid: int) -> set[int]:
    """Every process below ``pid`` (Linux /proc)."""
    found: set[int] = set()
    todo = [pid]
    while todo:
        p = todo.pop()
        for task in Path(f"/proc/{p}/task").glob("*"):
            try:
                kids = (task / "children").read_text().split()
            except OSError:
                continue
            for k in map(int, kids):
                if k not in found:
                    found.add(k)
                    todo.append(k)
    return found


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().split(")")[-1].split()[0]
    except OSError:
        return False
    return state != "Z"


@pytest.mark.skipif(not Path("/proc/self/task").exists(), reason="needs Linux /proc")
def test_workers_die_with_a_killed_parent(base, tmp_path):
    """kill -9 of the batch's process: its workers (and the forkserver) are gone within
    5 s (before: 8 of 11 trials left them alive, one for 13 minutes holding 450 MB)."""
    _, good, _ = base
    logs = _logs(tmp_path, good, 8)
    proc = subprocess.Popen([sys.executable, "-m", "flexsense", "batch", *map(str, logs),
                             "--plant", "table1", "--out", str(tmp_path / "out"),
                             "--workers", "2", "--method", "kalman"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 60
    kids: set[int] = set()
    while time.time() < deadline and len(kids) < 3:  # the forkserver and two workers
        time.sleep(0.2)
        kids = _descendants(proc.pid)
    assert len(kids) >= 3, kids
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    gone = time.time() + 5.0
    while time.time() < gone and [k for k in kids if _alive(k)]:
        time.sleep(0.1)
    assert not [k for k in kids if _alive(k)]


def test_a_pool_broken_while_jobs_are_handed_to_it_gives_failed_futures():
    """A worker killed while the batch was still handing jobs to the pool made the next
    submit raise, and the batch ended in a traceback (seen once in CI); now the job's
    future fails as the queued ones do, so it runs again on a new pool."""
    pool = cf.ProcessPoolExecutor(1)
    try:
        pool._broken = "a child process terminated abruptly"  # as a dead worker leaves it
        fut = batch_module._submitted(pool, Job("a", "a.csv", "table1"))
        assert isinstance(fut.exception(timeout=1), cf.process.BrokenProcessPool)
    finally:
        pool._broken = False
        pool.shutdown()


@pytest.mark.skipif(not Path("/proc/self/task").exists(), reason="needs Linux /proc")
def test_a_killed_worker_costs_no_job(base, tmp_path):
    """kill -9 of one local worker: before, every queued job failed (WorkerDied); now the
    pool is rebuilt and the jobs it held run again once."""
    _, good, _ = base
    logs = _logs(tmp_path, good, 6)
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "flexsense", "batch", *map(str, logs),
                             "--plant", "table1", "--out", str(out), "--workers", "2",
                             "--method", "kalman"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 60
    workers: list[int] = []
    while time.time() < deadline and not workers:
        time.sleep(0.1)
        server = [k for k in _descendants(proc.pid) if _descendants(k)]
        workers = sorted(_descendants(server[0])) if server else []
    assert workers
    os.kill(workers[0], signal.SIGKILL)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err
    summary = (out / "summary.csv").read_text()
    assert summary.count(",ok,") == 6, summary


def test_dask_scheduler_addresses_are_checked_up_front(cli, base, tmp_path):
    """A bad scheme cost 60 s and a Client.__del__ traceback; a refused connection 32 s."""
    pytest.importorskip("distributed", reason="the 'dask' extra is not installed")
    _, good, _ = base
    t0 = time.perf_counter()
    r = cli("batch", good, "--plant", "table1", "--out", tmp_path / "o",
            "--scheduler", "ftp://host:1")
    _one_line(r, 3, "expected HOST:PORT or tcp|tls")
    assert time.perf_counter() - t0 < 5
    t0 = time.perf_counter()
    r = cli("batch", good, "--plant", "table1", "--out", tmp_path / "o",
            "--scheduler", "tcp://127.0.0.1:1", "--connect-timeout", "1")
    _one_line(r, 3, "cannot connect within 1 s")
    assert time.perf_counter() - t0 < 10
    assert not (tmp_path / "o").exists()


def test_dask_workers_in_another_folder_get_absolute_paths(cli, base, tmp_path, monkeypatch):
    """The README promises identical output either way; relative log paths were sent to
    the workers unchanged, and a worker started in another folder failed every job."""
    distributed = pytest.importorskip("distributed", reason="the 'dask' extra is not installed")
    _, good, _ = base
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    here = tmp_path / "here"
    here.mkdir()
    (here / "run.csv").write_bytes(good.read_bytes())
    monkeypatch.chdir(elsewhere)  # the workers start here
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        monkeypatch.chdir(here)
        r = cli("batch", "run.csv", "--plant", "table1", "--out", "out", "--method",
                "smoother", "--torque-intensity", "default", "--scheduler",
                cluster.scheduler_address)
    assert r.code == 0, r.err
    assert (here / "out" / "run.estimate.csv").exists()


def test_a_dask_cluster_without_workers_fails_its_jobs(cli, base, tmp_path, monkeypatch):
    """Every worker gone: the jobs waited for ever (SIGTERM aside); now they fail after
    NO_WORKERS seconds (30; 3 here) with a line saying why."""
    distributed = pytest.importorskip("distributed", reason="the 'dask' extra is not installed")
    _, good, _ = base
    monkeypatch.setattr(batch_module, "NO_WORKERS", 3.0)
    with distributed.LocalCluster(n_workers=0, processes=False,
                                  dashboard_address=None) as cluster:
        t0 = time.perf_counter()
        r = cli("batch", good, "--plant", "table1", "--out", tmp_path / "o", "--scheduler",
                cluster.scheduler_address)
        assert time.perf_counter() - t0 < 20
    assert r.code == 5, r.err
    assert "NoWorkers" in (tmp_path / "o" / "summary.csv").read_text()


def test_a_chain_too_long_is_refused_at_once(cli, tmp_path):
    """A 3,000-mass chain hung the commands (setting the model up grows as n^4)."""
    path = tmp_path / "long.toml"
    path.write_text("[actuator]\ninertia = 2e-5\ntorque_constant = 0.1\n[chain]\n"
                    f"inertias = [{', '.join(['1e-5'] * 3000)}]\nstiffness = 1.0\n"
                    "damping = 0.001\n")
    t0 = time.perf_counter()
    _one_line(cli("validate", path), 3, "3000 masses, expected at most 100")
    assert time.perf_counter() - t0 < 5


def test_cr_only_line_ends_are_read(cli, base, tmp_path):
    """Old Mac line ends: read as rows (they were said to end mid-row)."""
    _, _, log = base
    rows = [f"{float(t)!r},{float(i)!r},{float(p)!r}"
            for t, i, p in zip(log.time, log.current, log.position)]
    path = tmp_path / "cr.csv"
    path.write_bytes(("time,current,position\r" + "\r".join(rows) + "\r").encode())
    r = cli("validate", path)
    assert r.code == 0 and f"samples     {log.n_samples}" in r.out, r.err


def test_implausible_units_warn(cli, tmp_path):
    """A position in degrees or a time in ms gave J 0.0175x or 1e6x the nominal value and a
    plant file without a word; an estimate with a plant 10x off exited 0 silently. A time
    in ms (1 Hz) is now refused at reading (test_a_time_column_in_ms_is_refused_naming_the_
    unit); a rate of 20 Hz, outside 50 Hz to 1 MHz, still reads, and warns."""
    plant = preset("table1-actuator")
    run = simulate(plant, multisine(10.0, 1000.0, 0.5, (2.0, 200.0)), 1000.0, seed=0)
    log = log_from_simulation(run)
    for name, cols, want in (
            ("deg", (log.time, log.current, np.degrees(log.position)),
             "nominal_distance: inertia 3.6"),
            ("slow", (50 * log.time, log.current, log.position),
             "sampling_rate: the log is sampled at 20 Hz")):
        path = _csv(tmp_path / f"{name}.csv", "time,current,position", np.column_stack(cols))
        r = cli("identify", "actuator", "--plant", "table1-actuator", path, "--method", "lsq")
        assert r.code == 0 and f"warning: {want}" in r.err, r.err
    right = tmp_path / "right.csv"
    write_log(right, log)
    r = cli("identify", "actuator", "--plant", "table1-actuator", right, "--method", "lsq")
    assert "nominal_distance" not in r.err and "sampling_rate" not in r.err


def test_an_estimate_with_a_plant_that_does_not_fit_warns(cli, tmp_path):
    """plant_agreement: measured 4.8 % with the right plant on this log, a warning (above
    8 %) with J 10x."""
    import json

    run = simulate(TABLE1, multisine(20.0, 1000.0, 0.1, (1.0, 30.0)), 1000.0, seed=3,
                   loop=__import__("flexsense").PositionLoop.for_plant(TABLE1,
                                                                      velocity_bias=5.0))
    path = tmp_path / "log.csv"
    write_log(path, log_from_simulation(run))
    r = cli("estimate", "--plant", "table1", path, "--method", "smoother", "--json", "--out",
            tmp_path / "e.csv")
    assert r.code == 0 and json.loads(r.out)["plant_agreement"] < 0.06  # measured 0.048
    assert "plant_agreement" not in r.err
    heavy = tmp_path / "heavy.toml"
    heavy.write_text("[actuator]\ninertia = 2.09e-4\ntorque_constant = 0.1\n"
                     "viscous_friction = 5e-5\ncoulomb_friction = 0.002\n[chain]\n"
                     "inertias = [1.3e-5, 1.3e-5, 1.3e-5]\nstiffness = 1.2\ndamping = 0.004\n")
    r = cli("estimate", "--plant", heavy, path, "--method", "smoother", "--out",
            tmp_path / "e2.csv")
    assert r.code == 0 and "warning: plant_agreement: the plant's frequency response is" in r.err


def test_sigterm_ends_a_command_within_a_second_and_leaves_nothing(tmp_path):
    """SIGTERM during the output-error chain fit: exit 143 within a second, nothing
    written (the fit's plant file is not there, nor any temporary file). The log is
    1 M samples (Parquet, fast to write and read) so that the fit — 9 s here since issue
    19 — is still running when the signal comes."""
    run = simulate(TABLE1, multisine(1000.0, 1000.0, 0.1, (1.0, 300.0)), 1000.0, seed=3,
                   loop=__import__("flexsense").PositionLoop.for_plant(TABLE1,
                                                                      velocity_bias=5.0))
    log = tmp_path / "log.parquet"
    write_log(log, log_from_simulation(run))
    out = tmp_path / "out"
    out.mkdir()
    proc = subprocess.Popen([sys.executable, "-m", "flexsense", "identify", "chain", "--plant",
                             "table1", str(log), "--method", "model", "--out",
                             str(out / "p.toml")],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    _wait_for_handler(proc)
    _wait_until_read(proc, log)  # imported and read: fitting
    assert proc.poll() is None, "the fit ended before the signal: lengthen the log"
    t0 = time.perf_counter()
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=30)
    assert time.perf_counter() - t0 < 1.5
    assert proc.returncode == 143 and "terminated" in err, err
    assert list(out.iterdir()) == []


def _wait_for_handler(proc: subprocess.Popen, timeout: float = 30.0) -> None:
    """Until the process catches SIGTERM (its handler is installed: the kernel's SigCgt
    mask in /proc), the readiness signal of a signal test; skipped where there is no
    /proc."""
    status = Path(f"/proc/{proc.pid}/status")
    if not status.exists():
        pytest.skip("no /proc to see when the process catches SIGTERM")
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < timeout:
        masks = dict(line.split(":", 1) for line in status.read_text().splitlines()
                     if ":" in line)
        if int(masks["SigCgt"].strip(), 16) >> (signal.SIGTERM - 1) & 1:
            return
        time.sleep(0.005)
    raise AssertionError("the process never installed its SIGTERM handler")


def _wait_until_read(proc: subprocess.Popen, path: Path, timeout: float = 60.0) -> None:
    """Until the process has opened ``path`` and closed it again (its fds in /proc): the
    readiness signal of a signal sent during the work that follows the reading."""
    fds, target, seen = Path(f"/proc/{proc.pid}/fd"), str(path.resolve()), False
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < timeout and proc.poll() is None:
        try:
            now = any(os.readlink(fd) == target for fd in fds.iterdir())
        except (FileNotFoundError, ProcessLookupError):  # an fd closed while listed
            continue
        if seen and not now:
            return
        seen = seen or now
        time.sleep(0.001)
    raise AssertionError(f"the process never read {path} and closed it (seen open: {seen})")


def test_sigterm_while_the_command_loads_is_one_line(tmp_path):
    """SIGTERM as soon as ``main`` catches it, while the parser still imports CasADi and
    cvxpy (seconds): exit 143 and one line, not a process killed without a word."""
    proc = subprocess.Popen([sys.executable, "-m", "flexsense", "estimate", "--plant",
                             "table1", str(tmp_path / "none.csv"), "--out",
                             str(tmp_path / "e.csv")],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    _wait_for_handler(proc)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 143, err
    assert err.strip().splitlines()[-1].endswith("terminated by SIGTERM")
    assert len(err.strip().splitlines()) == 1 and not (tmp_path / "e.csv").exists()


@pytest.fixture
def tiny_filesystem(tmp_path):
    """A 200 KB tmpfs (root only; skipped where it cannot be mounted)."""
    if not ROOT or not Path("/proc/mounts").exists():
        pytest.skip("mounting a 200 KB tmpfs needs root on Linux")
    where = tmp_path / "tiny"
    where.mkdir()
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=200k", "tmpfs", str(where)],
                          capture_output=True, text=True)
    if done.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here ({done.stderr.strip()})")
    try:
        yield where
    finally:
        subprocess.run(["umount", str(where)], capture_output=True)


def test_a_really_full_file_system(cli, base, tiny_filesystem):
    """ENOSPC for real: a 200 KB tmpfs takes neither a 3 s estimate (≈ 450 KB) nor a
    batch's outputs; one line, exit 3 (the batch: 5, each job failed on its write, or 3
    when the summary itself cannot be written), no partial file left."""
    _, good, _ = base
    r = cli("estimate", "--plant", "table1", good, "--method", "smoother",
            "--torque-intensity", "default", "--out", tiny_filesystem / "e.csv")
    _one_line(r, 3, "e.csv: cannot be written (")
    assert "No space left on device" in r.err
    assert list(tiny_filesystem.iterdir()) == []
    r = cli("batch", good, "--plant", "table1", "--out", tiny_filesystem / "out",
            "--torque-intensity", "default", "--workers", "1")
    assert r.code in (3, 5) and "Traceback" not in r.err, r.err
    assert not list((tiny_filesystem / "out").glob(".*.part"))


def test_a_killed_dask_worker_costs_no_job(cli, tmp_path):
    """kill -9 of a Dask worker mid-run: its nanny starts another and the scheduler runs
    the lost job again; every job ends ok (a SIGTERM while waiting on Dask is the local
    stop's poll, tested in test_batch)."""
    distributed = pytest.importorskip("distributed", reason="the 'dask' extra is not installed")
    run = simulate(TABLE1, multisine(20.0, 1000.0, 0.1, (1.0, 30.0)), 1000.0, seed=1)
    logs = []
    for k in range(6):
        p = tmp_path / f"run{k}.csv"
        write_log(p, log_from_simulation(run))
        logs.append(p)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        pids = list(client.run(os.getpid).values())

        def kill_one():
            time.sleep(1.5)
            os.kill(pids[0], signal.SIGKILL)

        killer = threading.Thread(target=kill_one)
        killer.start()
        r = cli("batch", *logs, "--plant", "table1", "--out", tmp_path / "o", "--method",
                "kalman", "--scheduler", cluster.scheduler_address)
        killer.join()
    assert r.code == 0, r.err
    assert (tmp_path / "o" / "summary.csv").read_text().count(",ok,") == 6


def test_a_signal_wrapped_by_a_c_extension_still_ends_the_command(capsys):
    """A signal that arrives while CasADi converts its result to numpy comes out as
    CasADi's SystemError with the signal's exception as its cause: still exit 143 and one
    line, not an internal error with a traceback (seen once in the SIGTERM test above)."""
    def wrapped(_args):
        try:
            raise Terminated(signal.SIGTERM)
        except Terminated as stop:
            raise SystemError("DM.__array__ returned a result with an exception set") from stop

    assert _run(Namespace(command="identify", run=wrapped)) == 143
    err = capsys.readouterr().err
    assert err == "flexsense identify: terminated by SIGTERM\n"


# ------------------------------------------------------------------ said once, or refused


@pytest.mark.parametrize("extra, want", [
    (("--out", "again.csv"), "argument --out: given twice"),
    (("--json", "--json"), "argument --json: given twice"),
    (("--columns", "time=time,time=t"), "'time' is given twice ('time' and 't')"),
    (("--join", "other.csv:nan"), "the offset after ':' must be a finite number of seconds"),
])
def test_a_repeated_option_or_key_is_refused_not_kept_last(cli, base, tmp_path, extra, want):
    """argparse keeps an option's last value and a dict its last key: both refused (exit
    2, one line), as is a join offset that is not a finite number (it was taken as part of
    the file's name: "no such file")."""
    _, log, _ = base
    out = tmp_path / "out.csv"
    _one_line(cli("estimate", "--plant", "table1", log, "--out", out, *extra), 2, want)
    assert not out.exists() and not (tmp_path / "again.csv").exists()


@pytest.mark.parametrize("command, steps", [
    ("batch", "estimate,estimate"), ("batch", "estimate,identify-actuator"),
    ("monitor", "identify-actuator,identify-actuator"),
])
def test_a_step_repeated_or_out_of_order_is_refused_as_in_a_jobs_file(cli, base, tmp_path,
                                                                       command, steps):
    """``--steps estimate,estimate`` ran the batch as one estimate, exit 0; a jobs file
    refused it. The command line now takes the jobs file's rule: exit 2, one line, no
    folder."""
    _, log, _ = base
    out = tmp_path / "out"
    plant = "table1-actuator" if command == "monitor" else "table1"
    _one_line(cli(command, "--plant", plant, log, "--steps", steps, "--out", out), 2,
              "argument --steps: expected each step once, in the order identify-actuator -> "
              f"identify-chain -> estimate; found {steps.replace(',', ', ')}")
    assert not out.exists()


@pytest.mark.parametrize("extra, name", [
    (("--torque-model", "random-walk"), "torque_model"),
    (("--current-noise", "0"), "current_noise"),
    (("--ext-mass", "2"), "ext_mass"),
    (("--transducer-noise", "0.001"), "transducer_noise"),
])
def test_an_option_the_paper_s_chain_ignores_is_refused(cli, base, tmp_path, extra, name):
    _, log, _ = base
    out = tmp_path / "out.csv"
    _one_line(cli("estimate", "--plant", "table1", log, "--method", "paper", *extra,
                  "--out", out), 2, f"{name}: applies to methods kalman and smoother")
    assert not out.exists()


def test_a_gear_ratio_that_puts_the_chain_beyond_a_double_is_refused(cli, tmp_path):
    """gear_ratios [1, 1e-200, 1] made `validate` end in a traceback (its modes NaN)."""
    plant = tmp_path / "g.toml"
    plant.write_text("[actuator]\ninertia = 2e-5\ntorque_constant = 0.04\n[chain]\n"
                     "inertias = [1e-4, 1e-4, 1e-4]\nstiffness = 1.2\ndamping = 0.004\n"
                     "gear_ratios = [1, 1e-200, 1]\n")
    _one_line(cli("validate", plant), 3, "chain.gear_ratios[1]: 1e-200 puts inertias[1]")


def test_a_plant_whose_modes_a_double_cannot_resolve_is_refused_by_validate(cli, tmp_path):
    """Stiffness [1e-12, 1.2, 1e12] on Table I passed `validate` printing a clamped
    resonance of NaN: its squared frequencies span 4.8e-8 to 3.6e15 (rad/s)^2, 23 decades,
    where a double's eigenvalues hold 13. Table I's own plant, 1.4 decades, is printed."""
    plant = tmp_path / "s.toml"
    plant.write_text("[actuator]\ninertia = 2.09e-5\ntorque_constant = 0.0406\n[chain]\n"
                     "inertias = [5.1529e-4, 5.1529e-4, 6.1927e-4]\n"
                     "stiffness = [1e-12, 1.2, 1e12]\ndamping = 0.004\n")
    r = cli("validate", plant)
    _one_line(r, 3, f"{plant}: chain: the free modes' squared frequencies span 4.78e-08 to "
                    "3.56e+15 (rad/s)^2")
    assert r.out == ""
    ok = cli("validate", "table1")
    assert ok.code == 0 and "resonances  free 45.62, 82.12, 244.6 rad/s" in ok.out
    assert re.search(r"\bnan\b", ok.out) is None


def test_a_sparse_file_of_nul_bytes_is_refused_within_a_second(cli, tmp_path):
    """A 2 GiB sparse file given as a log took its whole self as one header line, and its
    refusal printed gigabytes; now the header row is read up to 1 MiB."""
    sparse = tmp_path / "sparse.csv"
    with open(sparse, "wb") as f:
        f.truncate(2 << 30)
    t0 = time.perf_counter()
    _one_line(cli("validate", sparse), 3, "row 1: no line end within 1048576 characters")
    assert time.perf_counter() - t0 < 1.0
    nul = tmp_path / "nul.csv"
    nul.write_bytes(b"time,\x00current,position\n0,0,0\n")
    _one_line(cli("validate", nul), 3, "row 1: NUL bytes")


def test_a_chain_s_log_given_to_the_actuator_s_fit_is_warned_not_an_internal_error(cli, tmp_path):
    """Table I's chain under a 0.5 A multisine, identified as the actuator alone: the
    regression's start (J 1e-12 kg m²) made the output-error fit's motor run away, and the
    command ended in "internal error: LinAlgError". The fit now starts from the plant's
    values there, and its J (the motor and part of the chain) is named as far from the
    plant file's and as a poor fit."""
    log, plant = tmp_path / "chain.csv", tmp_path / "p.toml"
    assert cli("simulate", "--plant", "table1", "--signal", "multisine", "--duration", "5",
               "--fs", "1000", "--out", log).code == 0
    r = cli("identify", "actuator", "--plant", "table1-actuator", log, "--out", plant)
    assert r.code == 0 and "internal error" not in r.err, r.err
    said = {line.split(":")[1].strip() for line in r.err.splitlines()
            if line.startswith("warning:")}
    assert {"fit_variation", "nominal_distance", "frf_agreement"} <= said


def test_a_time_column_in_ms_is_refused_naming_the_unit(cli, tmp_path):
    """A log's time in ms read as seconds (1 Hz): `identify actuator` said "segment:
    expected at least 50 samples (50 s), found 0.5 s" and `estimate` named the observer's
    cutoff. Every command now refuses it at reading, naming --units time=ms; with it the
    log reads at 1 kHz."""
    log, ms = tmp_path / "s.csv", tmp_path / "ms.csv"
    assert cli("simulate", "--plant", "table1-actuator", "--signal", "multisine", "--duration",
               "2", "--fs", "1000", "--out", log).code == 0
    head, *rows = log.read_text().splitlines()
    cells = [row.split(",") for row in rows]
    ms.write_text(head + "\n" + "\n".join(
        ",".join([repr(float(c[0]) * 1000), *c[1:]]) for c in cells) + "\n")
    for argv in (("identify", "actuator", "--plant", "table1-actuator", ms, "--out",
                  tmp_path / "p.toml"), ("estimate", "--plant", "table1-actuator", ms, "--out",
                                         tmp_path / "e.csv"), ("validate", ms)):
        _one_line(cli(*argv), 3, f"{ms}: time: sampled every 1 s (1 Hz), expected a drive's "
                                 "log at 10 Hz or faster; is the time column in ms or us? "
                                 "(--units time=ms)")
    assert sorted(f.name for f in tmp_path.iterdir()) == ["ms.csv", "s.csv"]  # nothing written
    ok = cli("validate", "--units", "time=ms", ms)
    assert ok.code == 0 and "1000 Hz" in ok.out, ok.out
    # a batch job fails with the same reason (exit 5: the batch ran, its job did not)
    folder = tmp_path / "b"
    r = cli("batch", "--plant", "table1-actuator", "--steps", "identify-actuator", "--out",
            folder, ms)
    assert r.code == 5 and "(--units time=ms)" in (folder / "summary.csv").read_text()

