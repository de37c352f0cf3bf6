"""Throughput of the paper's full causal chain (velocity differentiator, disturbance and
reflected-torque observers, recursive chain observer, eq. 49) on a 3-mass rig, and its
ratio to one ``scipy.signal.sosfilt`` call of the same total filter order on the same
samples (both timed in this run).

    python benchmarks/bench_observers.py [--samples 5000000]
"""

from __future__ import annotations

import argparse

import numpy as np
import scipy.signal
from timing import best

from flexsense import preset
from flexsense.observers import PaperEstimator, paper_offline


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--samples", type=int, default=5_000_000)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    n, dt = args.samples, 1e-3
    plant = preset("table1")
    rng = np.random.default_rng(0)
    current = rng.normal(0, 0.2, n)
    position = np.cumsum(rng.normal(0, 1e-4, n))
    est = PaperEstimator(plant, dt)
    order = est.order

    def causal():
        est.reset()
        est.run(current, position)

    t_chain = best(causal, args.repeat)
    sos = scipy.signal.butter(order, 0.1, output="sos")
    t_sos = best(lambda: scipy.signal.sosfilt(sos, current), args.repeat)
    t_off = best(lambda: paper_offline(plant, current, position, dt), 1)
    print(f"causal paper chain, 3 masses, total filter order {order}: "
          f"{n / t_chain / 1e6:.2f} M samples/s")
    print(f"sosfilt of order {order} on the same samples: {n / t_sos / 1e6:.2f} M samples/s; "
          f"chain/sosfilt time ratio {t_chain / t_sos:.2f}")
    print(f"zero-phase paper chain (offline): {n / t_off / 1e6:.2f} M samples/s")


if __name__ == "__main__":
    main()
