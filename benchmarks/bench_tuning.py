"""The torque model's intensity by likelihood (issue 16, Deliver 2): NRMSE with the
per-kind defaults (``torque_intensity="default"``) and with ``"auto"`` (the default: the
likelihood's optimum where it gains at least ``MIN_GAIN`` per sample) on simulated rigs (Table I, 5-mass,
Table I with a 4096-count encoder and 5 mA current noise; 0.05 N·m at 1 and 5 rad/s on the
last mass), the EMPS force pulses when ``../shared`` has them, and the cost of tuning on a
1 M-sample log as a ratio to the untuned estimate, measured in the same run.

Run: ``python benchmarks/bench_tuning.py`` (≈ 2 minutes).
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
import scipy.io

from flexsense import (
    Actuator,
    EstimateOptions,
    Measurement,
    Plant,
    PositionLoop,
    TorqueSpec,
    estimate_log,
    log_from_simulation,
    multisine,
    preset,
    simulate,
)
from flexsense.io import Log
from flexsense.plant import TorqueProfile

EMPS = Path(__file__).resolve().parents[2] / "shared" / "data" / "emps"
RIGS = [("table1", preset("table1"), Measurement()),
        ("five-mass", preset("five-mass"), Measurement()),
        ("table1, 4096 counts, 5 mA", preset("table1"),
         Measurement(encoder_resolution=2 * math.pi / 4096, current_noise=5e-3))]


def simulated() -> None:
    print("| rig | torque [rad/s] | smoother: default / auto | causal: default / auto |"
          " gain per sample (smoother, causal) |")
    print("|---|---|---|---|")
    for name, plant, meas in RIGS:
        for w in (1.0, 5.0):
            run = simulate(plant, multisine(20.0, 1000.0, 0.05, (1.0, 30.0)), 1000.0, seed=3,
                           measurement=meas,
                           external=[TorqueProfile(plant.n_masses, "sine", 0.05, w)],
                           loop=PositionLoop.for_plant(plant, velocity_bias=5.0))
            log = log_from_simulation(run, encoder_resolution=meas.encoder_resolution)
            cells, gains = [], []
            for method in ("smoother", "kalman"):
                got = [estimate_log(plant, log, EstimateOptions(
                    method, torque_intensity=q, current_noise=meas.current_noise)).summary
                    for q in ("default", "auto")]
                cells.append(f"{got[0]['nrmse']['tau_ext']:.4f} / "
                             f"{got[1]['nrmse']['tau_ext']:.4f}")
                found = got[1]["tuning"]  # the causal filter's may follow the smoother's
                gains.append(f"{found.get('likelihood', found)['gain_over_default']:.4f}"
                             + (" (hindsight)" if found["source"] == "hindsight" else ""))
            print(f"| {name} | {w:g} | {' | '.join(cells)} | {', '.join(gains)} |")


def emps() -> None:
    if not (EMPS / "DATA_EMPS_PULSES.mat").exists():
        print(f"\nEMPS: not found at {EMPS}")
        return
    d = scipy.io.loadmat(EMPS / "DATA_EMPS_PULSES.mat")
    t, qm, vir = (d[k].ravel() for k in ("t", "qm", "vir"))
    gtau = float(d["gtau"].ravel()[0])
    pulses = d["pulses_N"].ravel()
    # the axis as identify actuator finds it from DATA_EMPS.mat (tests/test_ident.py)
    plant = Plant(Actuator(95.0265, gtau, viscous_friction=203.957, coulomb_friction=20.3515,
                           offset=-3.16994))
    log = Log(time=t, current=vir - pulses, position=qm, current_timing="sampled",
              truth={"true_tau_ext_0": gtau * pulses})
    truth = gtau * pulses
    print("\n| EMPS pulses (175.75 N) | mean on the pulses [N] | RMS error [% of the pulse] |")
    print("|---|---|---|")
    for label, options in (
            ("smoother, per-kind default", EstimateOptions("smoother", torque_intensity="default")),
            ("smoother, no options (auto)", EstimateOptions("smoother")),
            ("smoother, hand-chosen (random walk 1e6, 4.6 nm, no current noise)",
             EstimateOptions("smoother", torque_intensity=1e6, current_noise=0.0,
                             encoder_resolution=4.578e-9,
                             torque_model=TorqueSpec("random-walk"))),
            ("smoother, auto model and intensity",
             EstimateOptions("smoother", torque_intensity="auto", torque_model="auto")),
            ("causal, per-kind default", EstimateOptions("kalman", torque_intensity="default")),
            ("causal, no options (auto)", EstimateOptions("kalman")),
            ("causal, auto model and intensity",
             EstimateOptions("kalman", torque_intensity="auto", torque_model="auto"))):
        got = estimate_log(plant, log, options)
        est = got.columns["tau_ext"]
        on = truth > 0
        rms = float(np.sqrt(np.mean((est[100:-100] - truth[100:-100]) ** 2))) / 175.75
        kind = f" ({got.summary['torque_model']['kind']})" if "torque_model" in got.summary \
            else ""
        print(f"| {label}{kind} | {float(np.mean(est[on])):.2f} | {100 * rms:.2f} |")


def cost() -> None:
    plant = preset("table1")
    # a 20 s multisine repeated (a 1000 s one needs memory quadratic in its length: issue 19)
    current = np.tile(multisine(20.0, 1000.0, 0.05, (1.0, 30.0)), 50)
    run = simulate(plant, current, 1000.0, seed=4,
                   external=[TorqueProfile(3, "sine", 0.05, 2.0)],
                   loop=PositionLoop.for_plant(plant, velocity_bias=5.0))
    log = log_from_simulation(run)
    print(f"\ncost on {log.n_samples} samples (5 rounds, interleaved):")
    for method in ("smoother", "kalman"):
        times: dict[str, list[float]] = {"default": [], "auto": []}
        for _ in range(5):
            for q in ("default", "auto"):
                t0 = time.perf_counter()
                estimate_log(plant, log, EstimateOptions(method, torque_intensity=q))
                times[q].append(time.perf_counter() - t0)
        med = {q: float(np.median(v)) for q, v in times.items()}
        print(f"  {method}: untuned {med['default']:.2f} s, auto {med['auto']:.2f} s (medians), "
              f"ratio {med['auto'] / med['default']:.2f}; best of 5 "
              f"{min(times['auto']) / min(times['default']):.2f} (issue 34's goal: 1.5)")


def main() -> None:
    simulated()
    emps()
    cost()


if __name__ == "__main__":
    main()
