"""Identification accuracy on seeded, closed-loop, noisy simulated logs (encoder 16384
counts/rev, 1 mA current noise), error in % of the truth.

    python benchmarks/bench_ident.py [--seeds 3]

Actuator: 30 s multisine (1–50 rad/s, 0.3 A) on the unloaded Table I motor, k_t anchored
at its true value, and at a nominal 10 % too high. Chain: rigid-mode logs for ``paper``
and ``corrected`` — a plain multisine (0.3–1.5 rad/s, 1 A) and, marked *, flexsense's
Fourier rigid-mode design (30 s, 2 A peak: 40 % of the current limit), each on a ramped
80 rad/s constant-speed run so the motor never reverses (it stays above 55 rad/s) — and a
broadband log (1–300 rad/s, 0.3 A, same speed) for
``model`` (also run on the * log), started from k = 1.0, c = 0.006 (truth 1.2, 0.004).
"""

from __future__ import annotations

import argparse

import numpy as np

from flexsense import Actuator, Plant, PositionLoop, preset, simulate
from flexsense.excitation import multisine, rigid_excitation
from flexsense.ident import identify_actuator, identify_chain, identify_chain_model
from flexsense.io import Log
from flexsense.plant import starting_guess

FS = 1000.0


def run(plant, current, seed, bias=0.0, skip=0):
    res = simulate(plant, current, FS, loop=PositionLoop.for_plant(plant, velocity_bias=bias),
                   seed=seed)
    return Log(res.time[skip:], res.current[skip:], res.position[skip:])


def pct(est, true):
    return 100.0 * (est / true - 1.0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--seeds", type=int, default=3)
    args = ap.parse_args()
    seeds = range(1, args.seeds + 1)

    p = preset("table1-actuator")
    a = p.actuator
    rows = []
    for s in seeds:
        ex = run(p, multisine(30, FS, 0.3, (1.0, 50.0)), s)
        good = identify_actuator(p, ex).parameters
        bad = identify_actuator(Plant(Actuator(a.inertia, 1.1 * a.torque_constant)), ex).parameters
        rows.append([pct(good["inertia"], a.inertia), pct(good["viscous_friction"], a.viscous_friction),
                     pct(good["coulomb_friction"], a.coulomb_friction),
                     pct(bad["inertia"], a.inertia), pct(bad["viscous_friction"], a.viscous_friction),
                     pct(bad["coulomb_friction"], a.coulomb_friction)])
    r = np.array(rows)
    print("actuator, 30 s (bounds: J 1 %, B 5 %, F_c 10 %), worst |error| over seeds")
    print(f"  k_t anchored at truth   J {np.abs(r[:, 0]).max():6.3f} %   B {np.abs(r[:, 1]).max():6.3f} %"
          f"   F_c {np.abs(r[:, 2]).max():6.3f} %")
    print(f"  k_t anchored +10 %      J {r[:, 3].mean():+6.2f} %   B {r[:, 4].mean():+6.2f} %"
          f"   F_c {r[:, 5].mean():+6.2f} %   (mean: the scale ambiguity moves all three)")

    print("\nchain (bounds for corrected and model: k 0.5 %, c 5 %), mean ± spread over seeds")
    print(f"  {'rig':10s} {'method':10s} {'k error %':>16s} {'c error %':>16s}   worst |k|, |c| %")
    for name in ("table1", "two-mass", "five-mass"):
        p = preset(name)
        start = starting_guess(p)
        res = {"paper": [], "corrected": [], "corrected*": [], "model": [], "model*": []}
        designed = rigid_excitation(p, 30.0, FS, 2.0)[0]
        for s in seeds:
            rigid = run(p, multisine(33, FS, 1.0, (0.3, 1.5)), s, bias=80.0, skip=3000)
            fourier = run(p, designed, s, bias=80.0, skip=3000)
            for m in ("corrected", "model"):
                q = (identify_chain(p, fourier, method=m) if m == "corrected"
                     else identify_chain_model(start, fourier)).parameters
                res[m + "*"].append((pct(q["stiffness"][0], 1.2), pct(q["damping"][0], 0.004)))
            broad = run(p, multisine(18, FS, 0.3, (1.0, 300.0)), s, bias=80.0, skip=3000)
            for m in ("paper", "corrected"):
                q = identify_chain(p, rigid, method=m).parameters
                res[m].append((pct(q["stiffness"][0], 1.2), pct(q["damping"][0], 0.004)))
            q = identify_chain_model(start, broad).parameters
            res["model"].append((pct(q["stiffness"][0], 1.2), pct(q["damping"][0], 0.004)))
        for m, vals in res.items():
            v = np.array(vals)
            print(f"  {name:10s} {m:10s} {v[:, 0].mean():+8.3f} ± {v[:, 0].std():5.3f}"
                  f" {v[:, 1].mean():+8.2f} ± {v[:, 1].std():5.2f}"
                  f"   {np.abs(v[:, 0]).max():6.3f} {np.abs(v[:, 1]).max():7.2f}")
    print("  (* on the log of flexsense's Fourier rigid-mode design, 30 s, 2 A peak, instead of the plain "
          "0.3-1.5 rad/s multisine; model without * is on a broadband log)")


if __name__ == "__main__":
    main()
