"""The plant real rigs have (issue 14), on simulated rigs with ground truth.

Prints, for a 3-mass chain with viscous and Coulomb friction to the frame on every mass and
direction-dependent motor friction, and for a chain with a 1:4 gear at spring 2:

1. ``identify chain --method model --per-spring`` started from k at half the truth: the
   largest relative error of k and of c, with the motor's data alone and with an encoder on
   the last mass; and, for the first rig, the same fit with the friction-to-frame terms
   switched off in the model (the old, free-chain structure);
2. the smoother's τ_ext NRMSE for an external torque at 1–5 rad/s on the last mass, with the
   full model and with the friction to the frame switched off;
3. the smoother's throughput on a 3-mass chain at 1 M samples: the motor encoder alone
   against the motor encoder plus two sensors (an encoder on mass 3 and a transducer on
   spring 2), timed back to back.

Run: ``python benchmarks/bench_real_rigs.py`` (≈ 3 minutes).
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np
from timing import interleaved

from flexsense import (
    Actuator,
    Chain,
    EstimateOptions,
    PositionLoop,
    estimate_log,
    identify_chain_model,
    log_from_simulation,
    multisine,
    preset,
    simulate,
)
from flexsense.errors import IdentificationError
from flexsense.observers import kalman_design, rts_smoother

BASE = preset("table1")
ACT = BASE.actuator
REAL = dataclasses.replace(BASE, actuator=Actuator.with_directions(
    ACT.inertia, ACT.torque_constant,
    viscous=(0.8 * ACT.viscous_friction, 1.25 * ACT.viscous_friction),
    coulomb=(0.8 * ACT.coulomb_friction, 1.3 * ACT.coulomb_friction)),
    chain=Chain(BASE.chain.inertias, 1.2, 0.004, ground_damping=(1.6e-4, 1.8e-4, 2e-4),
                ground_coulomb=(2e-3, 3e-3, 2.5e-3)))
GEARED = dataclasses.replace(BASE, chain=Chain(BASE.chain.inertias, 1.2, 0.004,
                                               gear_ratios=(1.0, 4.0, 1.0)))
RIGS = {"friction to the frame + asymmetric motor": (REAL, 20.0),
        "1:4 gear at spring 2": (GEARED, 80.0)}


def _free_chain(plant):
    """The old structure: no friction to the frame."""
    return dataclasses.replace(plant, chain=dataclasses.replace(
        plant.chain, ground_damping=(0.0,) * plant.chain.n, ground_coulomb=(0.0,) * plant.chain.n))


def _half(plant):
    return dataclasses.replace(plant, chain=dataclasses.replace(
        plant.chain, stiffness=tuple(0.5 * k for k in plant.chain.stiffness)))


def _fit_row(name, truth, start, log, per_spring=True):
    t0 = time.perf_counter()
    try:
        got = identify_chain_model(start, log, per_spring=per_spring)
    except IdentificationError as exc:
        print(f"| {name} | refused: {exc} | | |")
        return
    k = np.abs(np.asarray(got.parameters["stiffness"]) / np.asarray(truth.chain.stiffness) - 1)
    c = np.abs(np.asarray(got.parameters["damping"]) / np.asarray(truth.chain.damping) - 1)
    print(f"| {name} | {100 * k.max():.2f} % | {100 * c.max():.1f} % | "
          f"{time.perf_counter() - t0:.1f} s |")


def identification() -> None:
    print("\n## Per-spring output-error fit from k at half the truth (largest error)\n")
    print("| rig, sensors | k | c | time |\n|---|---|---|---|")
    for rig, (plant, speed) in RIGS.items():
        run = simulate(plant, multisine(15.0 if plant is GEARED else 12.0, 1000.0, 0.3,
                                        (1.0, 300.0)), 1000.0, seed=1,
                       loop=PositionLoop.for_plant(plant, velocity_bias=speed))
        log = log_from_simulation(run, sensors=("position_3",))[3000:]
        motor = dataclasses.replace(log, sensors={})
        _fit_row(f"{rig}, motor only", plant, _half(plant), motor)
        _fit_row(f"{rig}, + encoder on mass 3", plant, _half(plant), log)
        if plant is REAL:
            _fit_row(f"{rig}, motor only, model without friction to the frame", plant,
                     _half(_free_chain(plant)), motor)
            _fit_row(f"{rig}, motor only, model without friction to the frame, uniform",
                     plant, _half(_free_chain(plant)), motor, per_spring=False)


def estimation() -> None:
    print("\n## Smoother, external torque at 1-5 rad/s on mass 3 (tau_ext NRMSE)\n")
    print("| rig | full model | without friction to the frame |\n|---|---|---|")
    t = np.arange(30_000) / 1000.0
    ext = np.zeros((t.size, 3))
    ext[:, 2] = 0.03 * (np.sin(1.0 * t) + np.sin(3.0 * t + 1.0) + np.sin(5.0 * t + 2.0))
    for rig, (plant, _) in RIGS.items():
        run = simulate(plant, multisine(30.0, 1000.0, 0.05, (1.0, 30.0)), 1000.0, seed=2,
                       external=ext, loop=PositionLoop.for_plant(plant, velocity_bias=10.0))
        log = log_from_simulation(run)
        full = estimate_log(plant, log, EstimateOptions("smoother")).summary["nrmse"]["tau_ext"]
        old = "(no friction to the frame)"
        if not plant.chain.is_free:
            summary = estimate_log(_free_chain(plant), log, EstimateOptions("smoother")).summary
            old = f"{summary['nrmse']['tau_ext']:.3f}"
        print(f"| {rig} | {full:.4f} | {old} |")


def throughput() -> None:
    print("\n## Smoother throughput, 3-mass chain, 1 M samples\n")
    n = 1_000_000
    period = multisine(20.0, 1000.0, 0.2, (1.0, 100.0))  # tiled: a 1000 s multisine is O(N²)
    run = simulate(BASE, np.tile(period, n // period.size), 1000.0, seed=3,
                   loop=PositionLoop.for_plant(BASE, velocity_bias=5.0))
    log = log_from_simulation(run, sensors=("position_3", "shaft_torque_2"))
    sign = np.sign(np.gradient(log.position))
    one = kalman_design(BASE, 1e-3)
    three = kalman_design(BASE, 1e-3, encoders=(0, 3), transducers=(2,), transducer_noise=1e-3)
    both = np.column_stack([log.position, log.sensors["position_3"],
                            log.sensors["shaft_torque_2"]])
    t1, t3 = interleaved(lambda: rts_smoother(BASE, one, log.current, log.position, sign),
                         lambda: rts_smoother(BASE, three, log.current, both, sign), 3)
    print(f"motor encoder only: {n / t1 / 1e6:.2f} M samples/s; with an encoder on mass 3 and "
          f"a transducer on spring 2: {n / t3 / 1e6:.2f} M samples/s (ratio {t3 / t1:.2f})")


if __name__ == "__main__":
    identification()
    estimation()
    throughput()
