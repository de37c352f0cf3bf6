"""The estimators on long chains (issue 19): 5, 15, 22 and 30 uniform masses — the same
shaft (1.65e-3 kg·m², 5/1.2 rad/(N·m) in all) cut finer — and the 22-mass Aalto bench
unlumped (nominal inertias, stiffnesses, dampings and gears of
``../shared/data/aalto/TestBenchData.m``, skipped without it). Each rig in its position
loop at 1 rad/s, a multisine over 1–30 rad/s, a sine torque on the last mass; the
estimate with its defaults (``estimate_log``: tuning, quantum from the log). Printed:
τ_ext's NRMSE, how the Riccati equation was solved, and the throughput of the smoother and
the causal filter alone (their design made, over 200 k samples, best of 2).

    python benchmarks/bench_long_chains.py      # ≈ 2 min
"""

from __future__ import annotations

import dataclasses
import sys
import time
from pathlib import Path

import numpy as np

from flexsense import (
    EstimateOptions,
    PositionLoop,
    SteadyStateKalman,
    estimate_log,
    log_from_simulation,
    multisine,
    preset,
    rts_smoother,
    simulate,
)
from flexsense.dsp import friction_sign
from flexsense.observers import TorqueModel, kalman_design
from flexsense.plant import Actuator, Chain, ObserverGains, Plant

AALTO = Path(__file__).resolve().parent.parent.parent / "shared" / "data" / "aalto"


def uniform(masses: int) -> Plant:
    return dataclasses.replace(preset("table1"), chain=Chain(
        inertias=(1.64985e-3 / masses,) * masses, stiffness=1.2 * masses / 5,
        damping=0.004 * masses / 5))


def aalto() -> Plant | None:
    if not (AALTO / "TestBenchData.m").exists():
        return None
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "examples"))
    from aalto_bench import read_bench_data  # the example's parser of the MATLAB file

    b = read_bench_data(AALTO / "TestBenchData.m")
    inertia, ratios = b["inertias"], [1.0 / g for g in b["GearRatios"][:len(b["StiffnessK"])]]
    return Plant(Actuator(inertia[0], 1.0), Chain(inertia[1:], b["StiffnessK"], b["DampingC"],
                                                  gear_ratios=ratios),
                 ObserverGains(100.0, 100.0))


def log_of(plant: Plant, amplitude: float, n: int):
    ext = np.zeros((n, plant.n_masses))
    ext[:, -1] = amplitude * np.sin(2e-3 * np.arange(n))
    run = simulate(plant, multisine(n / 1000.0, 1000.0, amplitude, (1.0, 30.0)), 1000.0, seed=3,
                   external=ext, loop=PositionLoop.for_plant(plant, velocity_bias=1.0))
    return log_from_simulation(run)


def throughput(plant: Plant, amplitude: float, kind: str, causal: bool) -> float:
    log = log_of(plant, amplitude, 200_000)
    design = kalman_design(plant, 1e-3, model=TorqueModel(kind=kind),
                           encoder_resolution=2 * np.pi / 16384)
    sign = friction_sign(log.position, 1e-3, plant.observer.g_ref, causal=causal)
    best = np.inf
    for _ in range(2):
        t = time.perf_counter()
        if causal:
            SteadyStateKalman(plant, design).run(log.current, log.position, sign)
        else:
            rts_smoother(plant, design, log.current, log.position, sign)
        best = min(best, time.perf_counter() - t)
    return log.n_samples / best


def main() -> None:
    rigs = [(f"uniform, {m} masses", uniform(m), 0.05) for m in (5, 15, 22, 30)]
    bench = aalto()
    if bench is not None:
        rigs.append(("Aalto bench, 22 masses unlumped", bench, 1.0))
    else:
        print(f"(the Aalto bench skipped: {AALTO} not found)")
    print("| rig | smoother NRMSE | Kalman NRMSE | Riccati | smoother [M samples/s] | "
          "Kalman [M samples/s] |")
    print("|---|---|---|---|---|---|")
    for name, plant, amplitude in rigs:
        log = log_of(plant, amplitude, 20_000)
        smooth = estimate_log(plant, log, EstimateOptions("smoother"))
        causal = estimate_log(plant, log, EstimateOptions("kalman"))
        fast = throughput(plant, amplitude, "integrated-random-walk", False)
        filt = throughput(plant, amplitude, "double-integrated-random-walk", True)
        print(f"| {name} | {smooth.summary['nrmse']['tau_ext']:.5f} | "
              f"{causal.summary['nrmse']['tau_ext']:.4f} | {smooth.design.riccati}, "
              f"{causal.design.riccati} | {fast / 1e6:.2f} | {filt / 1e6:.2f} |", flush=True)


if __name__ == "__main__":
    main()
