"""Coverage of the 95 % intervals (issue 15, Deliver 5): on seeded simulated logs with
coloured current noise, how often the interval ``estimate ± 1.96 σ`` holds the truth, with
the sandwich of block scores (now) and with the white-residual covariance (before),
measured in the same run on the same logs.

- actuator (Table I's motor, 10 s broadband around 20 rad/s; J, B_m, F_c, no offset);
- chain, ``--method model`` (the 2-mass rig, 6 s broadband around 20 rad/s; k, c).

The current noise is AR(1) (pole 0.95, 20 mA RMS) beside the simulator's white 1 mA.
Goal: 90–98 % for every parameter. Run: ``python benchmarks/bench_coverage.py [RUNS]``
(default 200 runs; ≈ 4 minutes).
"""

from __future__ import annotations

import dataclasses
import sys

import numpy as np
import scipy.signal

import flexsense.ident.lsq as lsq
import flexsense.ident.output_error as output_error
from flexsense import (
    PositionLoop,
    identify_actuator,
    identify_chain_model,
    log_from_simulation,
    multisine,
    preset,
    simulate,
)

ACTUATOR = preset("table1-actuator")
CHAIN = preset("two-mass")
NOISE_RMS, POLE = 0.02, 0.95
_MIN_BLOCKS = lsq.MIN_BLOCKS


def _coloured(log, seed: int):
    rng = np.random.default_rng(10_000 + seed)
    e = scipy.signal.lfilter([1.0], [1.0, -POLE], rng.standard_normal(log.n_samples))
    return dataclasses.replace(log, current=log.current + NOISE_RMS * e / e.std())


def _covered(result, truth: dict[str, float]) -> dict[str, bool]:
    out = {}
    for name, value in truth.items():
        (lo, hi), = result.interval95(name)[:1]
        out[name] = bool(lo <= value <= hi)
    return out


def _white(flag: bool) -> None:
    """Force the white-residual covariance (the code before the sandwich) or not."""
    blocks = 10**9 if flag else _MIN_BLOCKS
    lsq.MIN_BLOCKS = blocks
    output_error.MIN_BLOCKS = blocks


def actuator_log(seed: int):
    run = simulate(ACTUATOR, multisine(10.0, 1000.0, 0.3, (2.0, 200.0)), 1000.0,
                   seed=seed, loop=PositionLoop.for_plant(ACTUATOR, velocity_bias=20.0))
    return _coloured(log_from_simulation(run)[1000:], seed)


def chain_log(seed: int):
    run = simulate(CHAIN, multisine(6.0, 1000.0, 0.3, (1.0, 300.0)), 1000.0,
                   seed=seed, loop=PositionLoop.for_plant(CHAIN, velocity_bias=20.0))
    return _coloured(log_from_simulation(run)[1000:], seed)


def main(runs: int) -> None:
    act = ACTUATOR.actuator
    truth_a = {"inertia": act.inertia, "viscous_friction": act.viscous_friction,
               "coulomb_friction": act.coulomb_friction}
    truth_c = {"stiffness": CHAIN.chain.stiffness[0], "damping": CHAIN.chain.damping[0]}
    counts = {kind: {name: 0 for name in (*truth_a, *truth_c)} for kind in ("blocks", "white")}
    for seed in range(runs):
        a_log, c_log = actuator_log(seed), chain_log(seed)
        for kind in ("blocks", "white"):
            _white(kind == "white")
            got = _covered(identify_actuator(ACTUATOR, a_log, offset=False), truth_a)
            got.update(_covered(identify_chain_model(CHAIN, c_log), truth_c))
            for name, ok in got.items():
                counts[kind][name] += ok
    _white(False)
    print(f"95 % interval coverage over {runs} seeded logs with AR(1) current noise "
          f"(pole {POLE}, {1e3 * NOISE_RMS:g} mA RMS); goal 90-98 %\n")
    print("| parameter | sandwich (now) | white (before) |\n|---|---|---|")
    for name in counts["blocks"]:
        print(f"| {name} | {100 * counts['blocks'][name] / runs:.1f} % | "
              f"{100 * counts['white'][name] / runs:.1f} % |")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 200)
