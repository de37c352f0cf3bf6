"""Command-line speed: ``identify actuator`` on a 1,000,000-row log against
``numpy.loadtxt`` parsing the same file, and ``flexsense batch`` over 20 logs with 1 and 2
local workers and on a 2-worker Dask ``LocalCluster`` (ratios measured in this run).

    python benchmarks/bench_cli.py [--rows 1000000] [--logs 20] [--duration 30] [--skip-batch]
        [--skip-identify]

The commands run as a user runs them: a fresh ``python -m flexsense`` process each time,
so the times include the interpreter start and the imports (printed separately).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from flexsense.excitation import multisine
from flexsense.io import log_from_simulation, write_log
from flexsense.plant import PositionLoop, preset, simulate

FS = 1000.0


def _run(argv: list[str], allowed: tuple[int, ...] = (0,)) -> float:
    """Wall time of ``python -m flexsense ARGV``; an exit code outside ``allowed`` is an
    error (a batch with failed jobs exits 5 and is still timed)."""
    t0 = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "flexsense", *argv],
                          stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    if done.returncode not in allowed:
        raise SystemExit(f"flexsense {' '.join(argv[:2])}: exit {done.returncode}")
    return time.perf_counter() - t0


def _failed_jobs(out: Path) -> int:
    return sum(rec["status"] == "failed" for rec in json.loads(
        (out / "summary.json").read_text())["jobs"])


def bench_identify(folder: Path, rows: int, repeat: int) -> None:
    plant = preset("table1-actuator")
    current = multisine(rows / FS, FS, 0.5, (2.0, 200.0), n_periods=max(rows // 20000, 1))
    r = simulate(plant, current, FS, loop=PositionLoop.for_plant(plant), seed=0)
    full = folder / "actuator_truth.csv"  # as the simulator writes it, with true_* columns
    write_log(full, log_from_simulation(r))
    bare = folder / "actuator.csv"  # what a rig logs: time, current, position
    log = log_from_simulation(r)
    write_log(bare, type(log)(log.time, log.current, log.position))
    for path in (full, bare):
        n_cols = len(path.read_text().split("\n", 1)[0].split(","))
        t_load, t_cmd, t_start = [], [], []
        for _ in range(repeat):  # interleaved, so all see the same machine load
            t0 = time.perf_counter()
            np.loadtxt(path, delimiter=",", skiprows=1)
            t_load.append(time.perf_counter() - t0)
            t_cmd.append(_run(["identify", "actuator", "--plant", "table1-actuator", str(path)]))
            # the command's own start-up: interpreter and the imports it needs
            t_start.append(_run(["identify", "actuator", "--help"]))
        a, b, s = min(t_load), min(t_cmd), min(t_start)
        print(f"identify actuator, {r.time.size} rows x {n_cols} columns")
        print(f"  numpy.loadtxt (parse only)          {a:.3f} s")
        print(f"  flexsense identify actuator (whole) {b:.3f} s   ratio {b / a:.2f} (bound 2)")
        print(f"    of which interpreter + imports    {s:.3f} s   (without them: ratio "
              f"{(b - s) / a:.2f})")


def bench_batch(folder: Path, n_logs: int, duration: float, repeat: int) -> None:
    plant = preset("table1")
    logs = folder / "logs"
    logs.mkdir()
    current = multisine(duration, FS, 0.3, (1.0, 300.0))
    for k in range(n_logs):
        # broadband identification runs, one seed each: the chain's fit must succeed (an
        # interaction run's unmodelled external torque is rightly refused by identify chain)
        r = simulate(plant, current, FS, seed=k,
                     loop=PositionLoop.for_plant(plant, velocity_bias=20.0))
        write_log(logs / f"run{k:02d}.csv", log_from_simulation(r))
    files = sorted(str(p) for p in logs.glob("*.csv"))
    common = [*files, "--plant", "table1", "--steps", "identify-chain,estimate",
              "--chain-method", "model", "--method", "smoother", "--quiet"]
    try:
        from distributed import LocalCluster
    except ImportError:
        LocalCluster = None
    times: dict[str, list[float]] = {"1": [], "2": [], "dask": [], "reuse": []}
    cluster = None
    if LocalCluster is not None:
        cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                               dashboard_address=None)
    try:
        for rep in range(repeat):
            for w in ("1", "2"):
                times[w].append(_run(["batch", *common, "--workers", w,
                                      "--out", str(folder / f"out{w}_{rep}")], (0, 5)))
            # the fixed cost: start, hashing, reuse check, summary (every job reused)
            times["reuse"].append(_run(["batch", *common, "--workers", "2",
                                        "--out", str(folder / f"out2_{rep}")], (0, 5)))
            if cluster is not None:
                times["dask"].append(_run(["batch", *common, "--scheduler",
                                           cluster.scheduler_address,
                                           "--out", str(folder / f"outd_{rep}")], (0, 5)))
    finally:
        if cluster is not None:
            cluster.close()
    t1, t2 = min(times["1"]), min(times["2"])
    print(f"batch, {n_logs} logs ({duration:g} s each at 1 kHz; identify-chain --method model, "
          "then smoother)")
    failed = _failed_jobs(folder / "out1_0")
    if failed:
        print(f"  {failed} of {n_logs} jobs failed (timed all the same; a re-run redoes them, "
              "so the reuse time includes them; see out1_0/summary.csv)")
    print(f"  re-run, every job reused (start-up, hashing, summary)  {min(times['reuse']):.2f} s")
    print(f"  --workers 1   {t1:.2f} s")
    print(f"  --workers 2   {t2:.2f} s   speed-up {t1 / t2:.2f} (bound 1.7)")
    if times["dask"]:
        td = min(times["dask"])
        print(f"  Dask, 2-worker LocalCluster  {td:.2f} s   ratio to --workers 2 {td / t2:.2f} "
              "(bound 1.3)")
    else:
        print("  Dask: not installed (pip install 'flexsense[dask]')")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--rows", type=int, default=1_000_000)
    ap.add_argument("--logs", type=int, default=20)
    ap.add_argument("--duration", type=float, default=30.0, help="length of each log [s]")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--skip-batch", action="store_true")
    ap.add_argument("--skip-identify", action="store_true")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        if not args.skip_identify:
            bench_identify(Path(tmp), args.rows, args.repeat)
        if not args.skip_batch:
            bench_batch(Path(tmp), args.logs, args.duration, args.repeat)


if __name__ == "__main__":
    main()
