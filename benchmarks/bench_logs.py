"""CSV log reading speed: ``flexsense.io.read_log`` against ``numpy.loadtxt`` on the same
1,000,000-row file (both measured in this run; the ratio is the claim).

    python benchmarks/bench_logs.py [--rows 1000000]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from flexsense.io import read_log


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--rows", type=int, default=1_000_000)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    n = args.rows
    data = np.column_stack([np.arange(n) / 1000.0, rng.normal(0, 0.3, n),
                            np.cumsum(rng.normal(0, 1e-3, n)), rng.normal(size=n)])
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "big.csv"
        np.savetxt(path, data, delimiter=",", header="time,current,position,true_tau_ext_1",
                   comments="", fmt="%.17g")
        t_np, t_fx, t_truth = [], [], []
        for _ in range(args.repeat):  # interleaved, so all see the same machine load
            t0 = time.perf_counter()
            np.loadtxt(path, delimiter=",", skiprows=1)
            t_np.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            log = read_log(path)
            t_fx.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            full = read_log(path, truth=True)
            t_truth.append(time.perf_counter() - t0)
        assert log.n_samples == n and "true_tau_ext_1" in full.truth
    a, b, c = min(t_np), min(t_fx), min(t_truth)
    print(f"{n} rows x 4 columns: numpy.loadtxt {a:.3f} s")
    print(f"  read_log (parse + validate, estimator columns)  {b:.3f} s, ratio to loadtxt {b / a:.3f}")
    print(f"  read_log(truth=True) (all four columns)          {c:.3f} s, ratio to loadtxt {c / a:.3f}")


if __name__ == "__main__":
    main()
