"""``flexsense batch``: results against the simulator's truth, failures recorded, atomic
outputs, resume after SIGTERM, jobs files (precedence, path safety), and the Dask backend."""

from __future__ import annotations

import gc
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from flexsense.excitation import multisine
from flexsense.io import log_from_simulation, read_log, write_log
from flexsense.pipeline import jobs_from_logs, run_batch
from flexsense.plant import interaction_run, preset

FS = 1000.0
N_GOOD = 17
BAD = {  # three logs that must fail, each with its error class
    "bad01": ("garbage \x00\x01 not a log\n", "DataError"),
    "bad02": ("time,current\n0,0\n0.001,0\n", "DataError"),
    "bad03": ("time,current,position\n" + "".join(f"{0.001 * (i if i != 50 else 10)},0,0\n"
                                                 for i in range(200)), "DataError"),
}


@pytest.fixture(scope="module")
def logs(tmp_path_factory) -> Path:
    """17 closed-loop Table I logs (10 s, encoder and current noise, 0.05 N m sine on mass
    3 at 1..5 rad/s) and 3 bad ones."""
    folder = tmp_path_factory.mktemp("batch_logs")
    plant = preset("table1")
    current = multisine(10.0, FS, 0.3, (1.0, 100.0))
    for k in range(N_GOOD):
        w = 1.0 + k % 5
        r = interaction_run(plant, w, n_samples=current.size, seed=k, current=current)
        write_log(folder / f"run{k:02d}.csv", log_from_simulation(r))
    for name, (text, _) in BAD.items():
        (folder / f"{name}.csv").write_text(text)
    return folder


def _command(logs: Path, out: Path, *extra: str) -> list[str]:
    return [sys.executable, "-m", "flexsense", "batch", *sorted(str(p) for p in logs.glob("*.csv")),
            "--plant", "table1", "--out", str(out), "--steps", "estimate",
            "--method", "smoother", "--quiet", *extra]


def _table(path: Path) -> dict[str, np.ndarray]:
    names = path.read_text().split("\n", 1)[0].split(",")
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return dict(zip(names, data.T))


def _results(out: Path) -> dict[str, dict]:
    return {p.stem: json.loads(p.read_text()) for p in out.glob("*.json")
            if p.name != "summary.json"}


@pytest.mark.slow
def test_sigterm_midway_then_resume(logs, tmp_path):
    out = tmp_path / "out"
    proc = subprocess.Popen(_command(logs, out, "--workers", "2"), stderr=subprocess.PIPE,
                            text=True)
    deadline = time.monotonic() + 240
    while len(_results(out)) < 3 and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.02)
    assert proc.poll() is None, "the batch finished before it could be stopped"
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 128 + signal.SIGTERM, err
    assert "stopped by SIGTERM" in err
    # nothing partial: no temporary files, every result complete and readable
    assert not [p for p in out.iterdir() if p.name.endswith(".part")]
    first = _results(out)
    assert 3 <= len(first) < N_GOOD
    for name in first:
        assert _table(out / f"{name}.estimate.csv")["tau_ext"].shape == (10000,)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["interrupted"] and summary["counts"]["not-run"] > 0
    stamps = {n: (out / f"{n}.json").stat().st_mtime_ns for n in first}

    rerun = subprocess.run(_command(logs, out, "--workers", "2"), capture_output=True,
                           text=True, timeout=300)
    assert rerun.returncode == 5, rerun.stderr
    summary = json.loads((out / "summary.json").read_text())
    status = {j["name"]: j for j in summary["jobs"]}
    assert summary["counts"] == {"ok": N_GOOD - len(first), "reused": len(first), "failed": 3,
                                 "not-run": 0}
    for name, (_, cls) in BAD.items():
        assert status[name]["status"] == "failed" and status[name]["error_class"] == cls
        assert f"{name}.csv" in status[name]["message"]
    # finished jobs were not redone, every good job has exactly one complete result
    assert {n: (out / f"{n}.json").stat().st_mtime_ns for n in first} == stamps
    results = _results(out)
    assert sorted(results) == [f"run{k:02d}" for k in range(N_GOOD)]
    assert not [p for p in out.iterdir() if p.name.endswith(".part")]
    for name, doc in results.items():
        # against the simulator's truth: external torque NRMSE below 0.05 (an identify-chain
        # step on these interaction runs is refused: the unmodelled external torque leaves
        # residuals with under one effective sample per parameter, fit 2-17 %)
        assert doc["result"]["estimate"]["nrmse"]["tau_ext"] < 0.05, name


def test_log_list_results_match_the_single_command(logs, tmp_path, cli):
    out = tmp_path / "out"
    log = logs / "run03.csv"
    r = cli("batch", log, "--plant", "table1", "--out", out, "--method", "kalman",
            "--workers", "1", "--json")
    assert r.code == 0, r.err
    doc = json.loads(r.out)
    assert doc["counts"]["ok"] == 1 and doc["jobs"][0]["name"] == "run03"
    single = tmp_path / "single.csv"
    assert cli("estimate", "--plant", "table1", log, "--method", "kalman", "--out", single).code == 0
    # the same computation, to rounding: the workers' BLAS runs on one thread (batch.py),
    # the command's on every core, and on some machines (AMD EPYC) the two round apart in
    # the last digits (measured there: 1.7e-11 of τ̂_ext's largest value, the intensity's
    # tuning by the likelihood amplifying the rounding; bytes equal on others)
    a, b = _table(out / "run03.estimate.csv"), _table(single)
    assert list(a) == list(b)
    for name in a:
        scale = max(float(np.max(np.abs(b[name]))), 1e-300)
        assert float(np.max(np.abs(a[name] - b[name]))) <= 1e-9 * scale, name
    truth = read_log(log, truth=True).truth["true_tau_ext_3"]
    est = _table(single)["tau_ext"]
    win = slice(2000, 8000)
    nrmse = np.sqrt(np.mean((est[win] - truth[win]) ** 2) / np.mean(truth[win] ** 2))
    assert nrmse == pytest.approx(doc["jobs"][0]["figures"]["estimate.nrmse_tau_ext"], rel=0.5)
    assert nrmse < 0.1


def _jobs_file(folder: Path, text: str) -> Path:
    path = folder / "jobs.toml"
    path.write_text(text)
    return path


def test_jobs_file_precedence_and_reuse(logs, tmp_path, cli):
    jobs = _jobs_file(tmp_path, f"""
plant = "table1"
steps = ["estimate"]
[estimate]
method = "smoother"
[job.a]
log = "{logs / 'run02.csv'}"
[job.b]
log = "{logs / 'run01.csv'}"
[job.b.estimate]
method = "kalman"
torque_model = "harmonic:2.0"
""")
    out = tmp_path / "out"
    r = cli("batch", "--jobs", jobs, "--out", out, "--workers", "2", "--method", "paper")
    assert r.code == 0, r.err
    res = _results(out)
    # job table > file top level > command line
    assert res["a"]["options"]["estimate"]["method"] == "smoother"
    assert res["b"]["options"]["estimate"]["method"] == "kalman"
    assert res["b"]["result"]["estimate"]["variant"] == "causal"
    # run01 has its torque at 2 rad/s: the harmonic model at the right frequency is accurate
    assert res["b"]["result"]["estimate"]["nrmse"]["tau_ext"] < 0.03
    # unchanged inputs: reused; a changed option: only that job is redone
    again = cli("batch", "--jobs", jobs, "--out", out, "--workers", "2", "--method", "paper",
                "--json")
    assert json.loads(again.out)["counts"] == {"ok": 0, "reused": 2, "failed": 0, "not-run": 0}
    jobs.write_text(jobs.read_text().replace('harmonic:2.0', 'harmonic:3.0'))
    third = json.loads(cli("batch", "--jobs", jobs, "--out", out, "--method", "paper",
                           "--json").out)
    assert {j["name"]: j["status"] for j in third["jobs"]} == {"a": "reused", "b": "ok"}
    # an output edited since it was written no longer matches its checksum: redone
    estimate = out / "a.estimate.csv"
    estimate.write_text(estimate.read_text().replace(",", ";", 1))
    fourth = json.loads(cli("batch", "--jobs", jobs, "--out", out, "--method", "paper",
                            "--json").out)
    assert {j["name"]: j["status"] for j in fourth["jobs"]} == {"a": "ok", "b": "reused"}
    assert "," in estimate.read_text().split("\n", 1)[0]


@pytest.mark.parametrize("name", ["../../x", "a/b", ".hidden", "summary", "x" * 200])
def test_job_names_never_leave_the_output_folder(tmp_path, cli, name, logs):
    jobs = _jobs_file(tmp_path, f'plant = "table1"\n[job."{name}"]\nlog = "{logs / "run01.csv"}"\n')
    out = tmp_path / "deep" / "out"
    r = cli("batch", "--jobs", jobs, "--out", out)
    assert r.code == 3
    lines = r.err.strip().splitlines()
    assert len(lines) == 1 and "jobs.toml" in lines[0] and "not a plain file name" in lines[0]
    assert not (tmp_path / "deep").exists() and not (tmp_path / "x.json").exists()


@pytest.mark.parametrize("body, field", [
    ('plant = "table1"\n[job.a]\nlog = "x.csv"\nsteps = ["estimate", "identify-chain"]\n', "steps"),
    ('plant = "table1"\n[job.a]\nlog = "x.csv"\n[job.a.estimate]\nmethod = 3\n', "estimate.method"),
    ('plant = "table1"\n[job.a]\nlog = "x.csv"\n[job.a.estimate]\nmetod = "kalman"\n', "metod"),
    ('plant = "table1"\nworkers = 4\n[job.a]\nlog = "x.csv"\n', "workers"),
    ('plant = "table1"\n[job.a]\nplant = "table1"\n', "log"),
    ('plant = "table1"\n', "no jobs"),
    ('plant = "table1"\n[job.a]\nlog = "x.csv"\n[job.a.estimate]\nmethod = "magic"\n', "method"),
    ('plant = "table1"\n[job.a]\nlog = "x.csv"\n[job.a.identify-actuator]\nfriction = "sideways"\n',
     "friction"),
])
def test_bad_jobs_files_are_one_line_exit_3(tmp_path, cli, body, field):
    jobs = _jobs_file(tmp_path, body)
    r = cli("batch", "--jobs", jobs, "--out", tmp_path / "out")
    assert r.code == 3, r.err
    assert len(r.err.strip().splitlines()) == 1 and "jobs.toml" in r.err and field in r.err
    assert not (tmp_path / "out").exists()


def test_nothing_in_a_jobs_file_is_evaluated(tmp_path, cli):
    marker = tmp_path / "pwned"
    jobs = _jobs_file(tmp_path, f'plant = "table1"\n[job.a]\n'
                      f'log = "__import__(\'os\').system(\'touch {marker}\')"\n')
    r = cli("batch", "--jobs", jobs, "--out", tmp_path / "out", "--json")
    assert r.code == 5
    job = json.loads(r.out)["jobs"][0]
    assert job["status"] == "failed" and job["error_class"] == "DataError"
    assert not marker.exists()


@pytest.mark.slow
def test_dask_backend_gives_identical_files(logs, tmp_path, cli):
    distributed = pytest.importorskip("distributed", reason="the 'dask' extra is not installed")
    selected = [logs / f"run0{k}.csv" for k in (1, 2, 3)] + [logs / "bad02.csv"]
    local = tmp_path / "local"
    r1 = cli("batch", *selected, "--plant", "table1", "--out", local, "--steps",
             "estimate", "--method", "smoother", "--workers", "2")
    assert r1.code == 5, r1.err
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        remote = tmp_path / "dask"
        r2 = cli("batch", *selected, "--plant", "table1", "--out", remote, "--steps",
                 "estimate", "--method", "smoother", "--scheduler", cluster.scheduler_address)
    assert r2.code == 5, r2.err
    names = sorted(p.name for p in local.iterdir() if not p.name.startswith("summary"))
    assert names == sorted(p.name for p in remote.iterdir() if not p.name.startswith("summary"))
    assert len(names) == 6  # 3 x (json, estimate.csv)
    for name in names:
        assert (local / name).read_bytes() == (remote / name).read_bytes(), name
    s1, s2 = (json.loads((d / "summary.json").read_text()) for d in (local, remote))
    assert s1["counts"] == s2["counts"] == {"ok": 3, "reused": 0, "failed": 1, "not-run": 0}


@pytest.mark.slow
def test_unreachable_scheduler_is_a_config_error(logs, tmp_path, cli):
    dask = pytest.importorskip("dask", reason="the 'dask' extra is not installed")
    pytest.importorskip("distributed", reason="the 'dask' extra is not installed")
    with dask.config.set({"distributed.comm.timeouts.connect": "2s"}):
        r = cli("batch", logs / "run01.csv", "--plant", "table1", "--out", tmp_path / "o",
                "--scheduler", "tcp://127.0.0.1:9", "--connect-timeout", "1")
    assert r.code == 3 and "cannot connect within 1 s" in r.err
    assert len(r.err.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()  # nothing on disk changes


def test_a_malformed_scheduler_address_is_one_line_at_once(logs, tmp_path, cli, capsys):
    """``tcp://[::1`` (an unclosed bracket) was the right line, then a ``Client.__del__``
    traceback 20 s later: the address is checked before a Client exists."""
    pytest.importorskip("distributed", reason="the 'dask' extra is not installed")
    t0 = time.perf_counter()
    r = cli("batch", logs / "run01.csv", "--plant", "table1", "--out", tmp_path / "o",
            "--scheduler", "tcp://[::1")
    assert r.code == 3 and "expected HOST:PORT ([IPV6]:PORT)" in r.err
    assert len(r.err.strip().splitlines()) == 1 and time.perf_counter() - t0 < 5.0
    gc.collect()
    assert "Traceback" not in capsys.readouterr().err and not (tmp_path / "o").exists()


def test_usage_errors(logs, tmp_path, cli):
    assert cli("batch", "--out", tmp_path / "o").code == 2  # no jobs: options missing
    assert cli("batch", logs / "run01.csv", "--out", tmp_path / "o").code == 2  # no plant
    r = cli("batch", str(logs / "nomatch*.csv"), "--plant", "table1", "--out", tmp_path / "o")
    assert r.code == 3 and "no file matches" in r.err
    assert cli("batch", logs / "run01.csv", "--plant", "table1", "--out", tmp_path / "o",
               "--steps", "fly").code == 2
    (tmp_path / "file").write_text("x")
    r = cli("batch", logs / "run01.csv", "--plant", "table1", "--out", tmp_path / "file")
    assert r.code == 3 and "not a folder" in r.err
    assert not os.path.exists(tmp_path / "o")


def _stderr_on_a_terminal(argv: list[str]) -> bytes:
    """Run ``argv`` with stderr on a pseudo-terminal 100 columns wide; its stderr bytes."""
    import fcntl
    import pty
    import struct
    import termios

    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 100, 0, 0))
    proc = subprocess.Popen(argv, stderr=slave, stdout=subprocess.DEVNULL)
    os.close(slave)
    chunks = []
    while True:
        try:
            data = os.read(master, 4096)
        except OSError:  # the child closed the terminal
            break
        if not data:
            break
        chunks.append(data)
    proc.wait(timeout=120)
    os.close(master)
    return b"".join(chunks)


@pytest.mark.slow
def test_progress_bar_only_on_a_terminal_and_not_with_quiet(tmp_path, cli):
    pytest.importorskip("tqdm", reason="the 'progress' extra is not installed")
    short = [tmp_path / "run01.csv", tmp_path / "run02.csv"]  # 1 s each: the bar is tested
    for k, path in enumerate(short):
        write_log(path, log_from_simulation(interaction_run(preset("table1"), 2.0,
                                                            n_samples=1000, seed=k)))
    jobs = ["batch", *map(str, short), "--plant", "table1", "--workers", "1"]
    base = [sys.executable, "-m", "flexsense", *jobs]
    on_tty = _stderr_on_a_terminal(base + ["--out", str(tmp_path / "a")])
    assert b"0/2" in on_tty and b"job/s" in on_tty
    piped = cli(*jobs, "--out", tmp_path / "c")  # in-process: stderr is pytest's capture
    assert piped.code == 0 and "job/s" not in piped.err
    assert piped.err.strip().startswith("batch (local (1 worker)): 2 ok")
    with pytest.MonkeyPatch.context() as m:  # a terminal, as the bar sees it, but --quiet
        m.setattr(sys.stderr, "isatty", lambda: True)
        quiet = cli(*jobs, "--out", tmp_path / "b", "--quiet")
    assert quiet.code == 0 and quiet.err == ""


def test_a_stop_while_hashing_a_long_log_ends_between_blocks(tmp_path, monkeypatch):
    """Hashing looks at should_stop after every block: a stop during the first job's hash
    leaves every job not run, and nothing but the summary is written."""
    import flexsense.pipeline.jobs as jobs_module

    monkeypatch.setattr(jobs_module, "HASH_BLOCK", 64)
    log = tmp_path / "big.csv"
    write_log(log, log_from_simulation(interaction_run(preset("table1"), 2.0, n_samples=500)))
    jobs = jobs_from_logs([str(log), str(log.with_name("big2.csv"))], {"plant": "table1"})
    asked = []

    def stop() -> bool:
        asked.append(1)
        return len(asked) > 3  # a few blocks in

    report = run_batch(jobs, tmp_path / "out", workers=1, should_stop=stop)
    assert report.interrupted and [r.status for r in report.records] == ["not-run"] * 2
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["summary.csv", "summary.json"]
    assert len(asked) == 4  # stopped at the 4th block, not at the end of the file
