"""Day-long logs: peak memory and time of ``identify actuator`` and ``estimate --method
smoother|kalman`` at 1 M, 10 M and 50 M rows (issue 13: memory flat, time linear).

    python benchmarks/bench_long_logs.py [--rows 1000000 10000000 50000000] [--format parquet]

Each log is made by the simulator in segments of 1 M samples, written as it is made
(:func:`flexsense.io.write_table_chunks`): the unloaded Table I actuator in open loop under
a periodic multisine current (each segment starts from the state where the last ended, so
the log is one exact simulation), and the Table I chain under the PD loop with 0.05 N·m
sin(2t) on mass 3 (the loop's own filter restarts with each segment; the truth columns
record what the rig did). Every command runs as its own process; its peak resident memory
is its ``VmHWM`` (Linux). The fitted exponent is the slope of
log(time) against log(rows) over the sizes run (1 = linear; a fixed start-up of about a
second, the imports, pulls it below 1 over short logs), and between the two longest.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from flexsense import PositionLoop, preset, simulate
from flexsense.excitation import multisine
from flexsense.io import write_table_chunks
from flexsense.plant import Measurement

SEGMENT = 1_000_000
FS = 1000.0


def _actuator_segments(n: int) -> Iterator[dict[str, np.ndarray]]:
    plant = preset("table1-actuator")
    period = multisine(10.0, FS, 0.5, (2.0, 200.0))
    x0 = None
    for k, a in enumerate(range(0, n, SEGMENT)):
        m = min(SEGMENT, n - a)
        first = 0 if a == 0 else 1  # a later segment repeats the last sample's state
        idx = np.arange(a - first, a + m) % period.size
        run = simulate(plant, period[idx], FS, seed=k, x0=x0)
        x0 = np.concatenate([run.theta[-1], run.omega[-1]])
        yield {"time": (np.arange(a, a + m)) / FS, "current": run.current[first:],
               "position": run.position[first:]}


def _interaction_segments(n: int) -> Iterator[dict[str, np.ndarray]]:
    plant = preset("table1")
    x0 = None
    for k, a in enumerate(range(0, n, SEGMENT)):
        m = min(SEGMENT, n - a)
        first = 0 if a == 0 else 1
        t = np.arange(a - first, a + m) / FS
        tau = np.zeros((t.size, plant.n_masses))
        tau[:, -1] = 0.05 * np.sin(2.0 * t)
        run = simulate(plant, np.zeros(t.size), FS, loop=PositionLoop.for_plant(plant),
                       external=tau, measurement=Measurement(), seed=k, x0=x0)
        x0 = np.concatenate([run.theta[-1], run.omega[-1]])
        yield {"time": t[first:], "current": run.current[first:],
               "position": run.position[first:], "true_tau_ref": run.tau_ref[first:],
               "true_tau_ext_3": run.tau_ext[first:, -1]}


def make_logs(n: int, folder: Path, fmt: str) -> tuple[Path, Path]:
    """The actuator and the interaction log of ``n`` rows, written segment by segment."""
    act, chain = folder / f"act{n}.{fmt}", folder / f"chain{n}.{fmt}"
    write_table_chunks(act, ["time", "current", "position"], _actuator_segments(n))
    write_table_chunks(chain, ["time", "current", "position", "true_tau_ref", "true_tau_ext_3"],
                       _interaction_segments(n))
    return act, chain


#: Runs one command and writes its own peak resident memory (Linux ``VmHWM``, which exec
#: resets: the ``ru_maxrss`` of a child starts at its parent's size, this process's).
_LAUNCH = """
import sys
from flexsense.cli.main import main
code = main(sys.argv[2:])
status = open("/proc/self/status").read()
open(sys.argv[1], "w").write(status)
sys.exit(code)
"""


def measure(args: list[str], folder: Path) -> tuple[float, float, str]:
    """Wall time [s], peak resident memory [MB] and stdout of one flexsense command."""
    peak_file = folder / "status.txt"
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-c", _LAUNCH, str(peak_file), *args],
                          capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise SystemExit(f"flexsense {' '.join(args)} failed: {proc.stderr.strip()}")
    line = next(ln for ln in peak_file.read_text().splitlines() if ln.startswith("VmHWM:"))
    return wall, int(line.split()[1]) / 1024, proc.stdout


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rows", type=int, nargs="+", default=[1_000_000, 10_000_000, 50_000_000])
    parser.add_argument("--format", choices=("parquet", "csv", "csv.gz"), default="parquet",
                        help="format of the logs and of the estimates (default parquet)")
    args = parser.parse_args()
    results: dict[str, list[tuple[int, float, float]]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        for n in args.rows:
            t0 = time.perf_counter()
            act, chain = make_logs(n, folder, args.format)
            print(f"{n} rows: logs made in {time.perf_counter() - t0:.1f} s "
                  f"({act.stat().st_size / 1e6:.0f} + {chain.stat().st_size / 1e6:.0f} MB)")
            runs = {
                "identify actuator": ["identify", "actuator", "--plant", "table1-actuator",
                                      str(act), "--json"],
                "estimate smoother": ["estimate", "--plant", "table1", str(chain), "--method",
                                      "smoother", "--out", str(folder / f"est.{args.format}"),
                                      "--json"],
                "estimate kalman": ["estimate", "--plant", "table1", str(chain), "--method",
                                    "kalman", "--out", str(folder / f"est.{args.format}"),
                                    "--json"],
            }
            for name, cmd in runs.items():
                wall, peak, out = measure(cmd, folder)
                results.setdefault(name, []).append((n, wall, peak))
                print(f"  {name:18s} {wall:7.1f} s  peak {peak:7.0f} MB  "
                      f"{1e9 * wall / n:6.0f} ns/row  {_figure(name, out)}")
            for path in (act, chain):
                path.unlink()
    if len(args.rows) > 1:
        print("fitted exponent of time against rows (1 = linear), peak memory range:")
        for name, rows in results.items():
            x = np.log([r[0] for r in rows])
            y = np.log([r[1] for r in rows])
            slope = float(np.polyfit(x, y, 1)[0])
            top = float((y[-1] - y[-2]) / (x[-1] - x[-2]))
            peaks = [r[2] for r in rows]
            print(f"  {name:18s} exponent {slope:.3f} (between the two longest {top:.3f}), peak "
                  f"{min(peaks):.0f}..{max(peaks):.0f} MB (ratio {max(peaks) / min(peaks):.2f})")


def _figure(name: str, out: str) -> str:
    """The accuracy figure a run printed (inertia for the actuator, NRMSE for estimates)."""
    doc = json.loads(out)
    if name.startswith("identify"):
        j = doc["parameters"]["inertia"]
        true = preset("table1-actuator").actuator.inertia
        return f"J_m {j:.6g} ({100 * (j / true - 1):+.3f} % of the truth)"
    return f"NRMSE of tau_ext {doc['nrmse']['tau_ext']:.4f}"


if __name__ == "__main__":
    main()
