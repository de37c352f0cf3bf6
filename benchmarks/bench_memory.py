"""Peak memory per sample of ``simulate``, ``identify actuator`` and ``estimate --method
smoother`` at 1 M and 5 M rows (issue 17, Deliver 2: memory proportional to the log).

Each command runs in its own process (``python -m flexsense``); its peak resident set is
the child's ``ru_maxrss``, printed over the rows and less the import-only baseline
(``flexsense validate`` of a short log) measured in the same run.

Run: ``python benchmarks/bench_memory.py`` (≈ 5 minutes; writes some 1.5 GB of logs to a
temporary folder, removed at the end).
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
import time
from pathlib import Path


def _peak(*argv: str) -> tuple[float, float]:
    """Peak resident set [bytes] and seconds of ``flexsense ARGV`` in a child process."""
    code = ("import resource, sys; from flexsense.cli.main import main; rc = main(sys.argv[1:]); "
            "print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, file=sys.stderr); "
            "sys.exit(rc)")
    t0 = time.perf_counter()
    done = subprocess.run([sys.executable, "-c", code, *argv], capture_output=True, text=True)
    seconds = time.perf_counter() - t0
    if done.returncode != 0:
        raise RuntimeError(done.stderr)
    rss = int(done.stderr.strip().splitlines()[-1])  # kB on Linux, bytes on macOS
    return float(rss if sys.platform == "darwin" else rss * 1024), seconds


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        short = folder / "short.csv"
        _peak("simulate", "--plant", "table1", "--signal", "multisine", "--duration", "1",
              "--fs", "1000", "--out", str(short))
        baseline, _ = _peak("validate", str(short))
        print(f"baseline (interpreter, numpy, CasADi, cvxpy imported): {baseline / 1e6:.0f} MB")
        print("\n| command | rows | peak [MB] | bytes per row over the baseline | seconds |")
        print("|---|---|---|---|---|")
        for rows in (1_000_000, 5_000_000):
            log, motor = folder / f"log{rows}.csv", folder / f"motor{rows}.csv"
            _peak("simulate", "--plant", "table1-actuator", "--signal", "multisine",
                  "--duration", str(rows // 1000), "--fs", "1000", "--out", str(motor))
            runs = [
                ("simulate", ("simulate", "--plant", "table1", "--signal", "multisine",
                              "--duration", str(rows // 1000), "--fs", "1000",
                              "--ext-torque", "3:sine:0.05:2", "--out", str(log))),
                ("identify actuator", ("identify", "actuator", "--plant", "table1-actuator",
                                       str(motor), "--method", "lsq")),
                ("estimate --method smoother", ("estimate", "--plant", "table1", str(log),
                                                "--method", "smoother", "--out",
                                                str(folder / "est.csv"))),
            ]
            for name, argv in runs:
                peak, seconds = _peak(*argv)
                print(f"| {name} | {rows:,} | {peak / 1e6:.0f} | "
                      f"{(peak - baseline) / rows:.0f} | {seconds:.1f} |")
            log.unlink()
            motor.unlink()


if __name__ == "__main__":
    main()
