"""Start-up of the command line: ``flexsense --version`` and ``flexsense --help`` against
``python -c pass``, and two small jobs (``identify actuator`` and ``estimate`` on 10 k-row
logs) against importing the libraries they need (numpy, scipy.signal, pyarrow, and cvxpy
for the identification). Each a fresh process, timed back to back (best of ``--repeat``).

    python benchmarks/bench_startup.py [--repeat 15]

Targets: ``--version``/``--help`` under 0.4 s, or within 2.5x of ``python -c pass``;
``identify actuator`` on 10 k rows within 0.6 s, ``estimate`` within 2x of its numerical
work. A job's import time is printed beside it (``-X importtime``: flexsense's own modules,
and all). The console script is the one beside this interpreter (``pip install`` puts it
there); ``python -m flexsense`` is timed too.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def _time(argv: list[str]) -> float:
    t0 = time.perf_counter()
    subprocess.run(argv, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - t0


def _import_seconds(argv: list[str]) -> tuple[float, float]:
    """(flexsense's own, all) import time of the command ``argv`` [s], from ``-X importtime``."""
    err = subprocess.run([sys.executable, "-X", "importtime", *argv[1:]], check=True, text=True,
                         stdout=subprocess.DEVNULL, stderr=subprocess.PIPE).stderr
    rows = [line.split("|") for line in err.splitlines()
            if line.startswith("import time:") and "self [us]" not in line]
    own = sum(int(r[0].split(":")[1]) for r in rows if r[2].strip().startswith("flexsense"))
    return own * 1e-6, sum(int(r[0].split(":")[1]) for r in rows) * 1e-6


def _jobs(folder: Path) -> dict[str, list[str]]:
    """The two small jobs on 10 k-row logs simulated into ``folder``, and their floors."""
    flex = [sys.executable, "-m", "flexsense"]
    for plant, name in (("table1-actuator", "act.csv"), ("table1", "chain.csv")):
        subprocess.run([*flex, "simulate", "--plant", plant, "--signal", "multisine", "--duration",
                        "10", "--fs", "1000", "--out", str(folder / name)], check=True,
                       capture_output=True)
    return {
        "import numpy, scipy.signal, pyarrow": [sys.executable, "-c",
                                                "import numpy, scipy.signal, pyarrow.csv"],
        "  ... and cvxpy": [sys.executable, "-c", "import numpy, scipy.signal, pyarrow.csv, cvxpy"],
        "identify actuator, 10 k rows": [*flex, "identify", "actuator", "--plant", "table1-actuator",
                                         str(folder / "act.csv"), "--quiet", "--out",
                                         str(folder / "p.toml")],
        "estimate (smoother), 10 k rows": [*flex, "estimate", "--plant", "table1",
                                           str(folder / "chain.csv"), "--out", str(folder / "e.csv")],
    }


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
    folder = Path(tempfile.mkdtemp(prefix="bench_startup_"))
    jobs = _jobs(folder)
    cases.update(jobs)
    times: dict[str, list[float]] = {k: [] for k in cases}
    for _ in range(args.repeat):  # interleaved: every case sees the same machine load
        for name, argv in cases.items():
            times[name].append(_time(argv))
    base = min(times["python -c pass"])
    print(f"{'command':34s} {'best [s]':>9s} {'ratio':>7s}   (target < 0.4 s or ratio <= 2.5)")
    for name, ts in times.items():
        if name in jobs:
            continue
        t = min(ts)
        ok = "" if name == "python -c pass" else ("  ok" if t < 0.4 or t / base <= 2.5 else "  NOT MET")
        print(f"{name:34s} {t:9.3f} {t / base:7.2f}{ok}")
    print(f"\n{'small job, or its libraries':34s} {'best [s]':>9s} {'imports [s]':>12s} {'own':>6s}")
    for name, argv in jobs.items():
        own, total = _import_seconds(argv)
        print(f"{name:34s} {min(times[name]):9.3f} {total:12.3f} {own:6.3f}")


if __name__ == "__main__":
    main()
