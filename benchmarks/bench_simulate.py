"""Simulator throughput: 10 minutes of a 5-mass rig at 1 kHz, closed loop, and the ratio
to python-control's ``forced_response`` on the same (open-loop, linear) system.

    python benchmarks/bench_simulate.py [--minutes 10]

Both timings are taken in the same run; only the ratio is a claim.
"""

from __future__ import annotations

import argparse

import numpy as np
from timing import best

from flexsense import Measurement, PositionLoop, TorqueProfile, preset, simulate
from flexsense.excitation import multisine
from flexsense.plant import state_matrices


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--minutes", type=float, default=10.0)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    import control

    fs = 1000.0
    plant = preset("five-mass")
    n = int(args.minutes * 60 * fs)
    current = multisine(args.minutes * 60, fs, 0.3, (1.0, 20.0))
    loop = PositionLoop.for_plant(plant)
    ext = [TorqueProfile(5, "sine", 0.02, 2.0)]

    t_closed = best(lambda: simulate(plant, current, fs, loop=loop, external=ext, seed=1),
                       args.repeat)
    print(f"closed loop, 5 masses, {n} samples ({args.minutes:g} min at 1 kHz): "
          f"{t_closed:.2f} s, {n / t_closed:,.0f} samples/s")

    # same linear open-loop system through both simulators
    lin = preset("five-mass")
    a, b = state_matrices(lin)
    dsys = control.c2d(control.ss(a, b, np.eye(a.shape[0]), 0), 1 / fs, "zoh")
    m = min(n, 120_000)
    u = np.vstack([current[:m], np.zeros((5, m))])
    t = np.arange(m) / fs
    frictionless = type(lin)(type(lin.actuator)(lin.actuator.inertia, lin.actuator.torque_constant,
                                                lin.actuator.viscous_friction), lin.chain)
    t_ours = best(lambda: simulate(frictionless, current[:m], fs,
                                      measurement=Measurement.exact()), args.repeat)
    t_ctrl = best(lambda: control.forced_response(dsys, T=t, U=u), args.repeat)
    print(f"open loop, {m} samples: flexsense {m / t_ours:,.0f} samples/s, "
          f"control.forced_response {m / t_ctrl:,.0f} samples/s, ratio {t_ctrl / t_ours:.1f}x")


if __name__ == "__main__":
    main()
