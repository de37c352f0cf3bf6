"""A stopped batch exits within a second (issue 33, Deliver 5): ``flexsense batch`` over
12 simulated logs on 2 local workers, with both cores loaded by two busy processes,
SIGTERM sent once the first results are written; repeated, it prints how long each run
took to exit after the signal and how many hung (still running 30 s later: killed).

Run: ``python benchmarks/bench_stop.py [REPEATS]`` (default 20; ≈ 2 minutes).
"""

from __future__ import annotations

import multiprocessing
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from flexsense import PositionLoop, log_from_simulation, multisine, preset, simulate
from flexsense.io import write_log


def _busy(stop_at: float) -> None:
    while time.monotonic() < stop_at:
        pass


def _logs(folder: Path) -> list[str]:
    plant = preset("table1")
    run = simulate(plant, multisine(20.0, 1000.0, 0.05, (1.0, 30.0)), 1000.0, seed=3,
                   loop=PositionLoop.for_plant(plant, velocity_bias=5.0))
    log = log_from_simulation(run)
    paths = []
    for i in range(12):
        path = folder / f"run{i:02d}.csv"
        write_log(path, log)
        paths.append(str(path))
    return paths


def one(paths: list[str], out: Path) -> float:
    """Seconds from SIGTERM to exit (inf: a hang, killed after 30 s)."""
    proc = subprocess.Popen([sys.executable, "-m", "flexsense", "batch", *paths, "--plant",
                             "table1", "--out", str(out), "--steps", "estimate", "--quiet",
                             "--workers", "2"], stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 120
    while (proc.poll() is None and time.monotonic() < deadline
           and not any(p.name != "summary.json" for p in out.glob("*.json"))):
        time.sleep(0.01)
    t0 = time.monotonic()
    proc.send_signal(signal.SIGTERM)
    try:
        proc.wait(timeout=30)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
        return float("inf")
    return time.monotonic() - t0


def main(repeats: int) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        paths = _logs(Path(tmp))
        load = [multiprocessing.Process(target=_busy, args=(time.monotonic() + 3600,))
                for _ in range(2)]
        for p in load:
            p.start()
        try:
            took = [one(paths, Path(tmp) / f"out{k}") for k in range(repeats)]
        finally:
            for p in load:
                p.terminate()
    done = sorted(t for t in took if t != float("inf"))
    print(f"{repeats} runs stopped by SIGTERM under load: {sum(t <= 1.0 for t in took)} exited "
          f"within 1 s, {repeats - len(done)} hung; exit after "
          + (f"{done[0]:.2f}–{done[-1]:.2f} s (median {done[len(done) // 2]:.2f} s)"
             if done else "-"))


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 20)
