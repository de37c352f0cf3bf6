"""Start-up of the command line: ``flexsense --version`` and ``flexsense --help`` against
``python -c pass``, each a fresh process, timed back to back (best of ``--repeat``).

    python benchmarks/bench_startup.py [--repeat 15]

Targets (issue 12): under 0.4 s, or within 2.5x of ``python -c pass``. The console script
is the one beside this interpreter (``pip install`` puts it there); ``python -m flexsense``
is timed too.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import time
from pathlib import Path


def _time(argv: list[str]) -> float:
    t0 = time.perf_counter()
    subprocess.run(argv, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=15)
    args = ap.parse_args()
    script = Path(sys.executable).with_name("flexsense")
    exe = str(script) if script.exists() else shutil.which("flexsense")
    cases = {"python -c pass": [sys.executable, "-c", "pass"],
             "python -m flexsense --version": [sys.executable, "-m", "flexsense", "--version"]}
    if exe:
        cases["flexsense --version"] = [exe, "--version"]
        cases["flexsense --help"] = [exe, "--help"]
    times: dict[str, list[float]] = {k: [] for k in cases}
    for _ in range(args.repeat):  # interleaved: every case sees the same machine load
        for name, argv in cases.items():
            times[name].append(_time(argv))
    base = min(times["python -c pass"])
    print(f"{'command':32s} {'best [s]':>9s} {'ratio':>7s}   (target < 0.4 s or ratio <= 2.5)")
    for name, ts in times.items():
        t = min(ts)
        ok = "" if name == "python -c pass" else ("  ok" if t < 0.4 or t / base <= 2.5 else "  NOT MET")
        print(f"{name:32s} {t:9.3f} {t / base:7.2f}{ok}")


if __name__ == "__main__":
    main()
