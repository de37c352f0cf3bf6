"""The causal filter tuned to the smoother's hindsight against the likelihood alone.

``estimate --method kalman`` with its defaults: the torque model's intensity by the
innovations' likelihood, then each generic kind's intensity whose estimate is nearest the
smoother's (``flexsense.observers.hindsight``), adopted where it comes
``MIN_HINDSIGHT_RATIO`` times nearer than the likelihood's design. Printed per case: the
causal NRMSE of τ̂_ext against the simulator's truth with the likelihood alone (the
hindsight's search not run) and with the default, the hindsight distance's ratio and whether it was
adopted, and the default estimate's ``plant_agreement`` (a loop that holds the torque
leaves no bin to check the true plant by, and says so); the EMPS force pulses (RMS error
in % of the 175.75 N pulse) when ``../shared`` has them; and the cost of a default causal
estimate of a 1 M-sample log against the likelihood alone, in the same run.

Cases: Table I, the 5-mass rig and Table I with a 4096-count encoder and 5 mA current
noise, each in a position loop at 5 rad/s with a 0.05 A multisine, 20 s, carrying on its
last mass 0.05 N·m sin(t), sin(5t), a step at 8 s, or pulses of 0.05 N·m (2 s on, 2 s
off).

    python benchmarks/bench_hindsight.py      # ≈ 2 min
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import scipy.io

from flexsense import (
    Actuator,
    EstimateOptions,
    Measurement,
    Plant,
    PositionLoop,
    estimate_log,
    log_from_simulation,
    multisine,
    preset,
    simulate,
)
from flexsense.io import Log
from flexsense.pipeline import Estimate, estimation

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_tuning import EMPS, RIGS  # noqa: E402  (the same rigs and data as the tuning's)

FS, SECONDS = 1000.0, 20.0


def _torques(n: int) -> dict[str, np.ndarray]:
    t = np.arange(n) / FS
    return {"sin(t)": 0.05 * np.sin(t), "sin(5t)": 0.05 * np.sin(5 * t),
            "step at 8 s": 0.05 * (t >= 8.0), "pulses": 0.05 * ((t % 4.0) < 2.0)}


def _log(plant: Plant, meas: Measurement, torque: np.ndarray, seconds: float = SECONDS) -> Log:
    external = np.column_stack([np.zeros((torque.size, plant.n_masses - 1)), torque])
    run = simulate(plant, multisine(seconds, FS, 0.05, (1.0, 30.0)), FS, seed=3,
                   measurement=meas, external=external,
                   loop=PositionLoop.for_plant(plant, velocity_bias=5.0))
    return log_from_simulation(run, encoder_resolution=meas.encoder_resolution)


def _estimate(plant: Plant, log: Log, hindsight: bool) -> Estimate:
    """The default causal estimate; without ``hindsight``, as the likelihood alone gives
    it (the hindsight's search not run)."""
    saved = estimation.tuned_to_hindsight
    if not hindsight:
        estimation.tuned_to_hindsight = lambda *args, **kwargs: None
    try:
        return estimate_log(plant, log, EstimateOptions("kalman"))
    finally:
        estimation.tuned_to_hindsight = saved


def _ratio(summary: dict[str, Any]) -> tuple[float, bool]:
    tuning = summary.get("tuning", {})
    if tuning.get("source") == "hindsight":
        return tuning["likelihood_rms"] / tuning["hindsight_rms"], True
    found = tuning.get("hindsight")
    return (found["likelihood_rms"] / found["rms"], False) if found else (math.nan, False)


def _agreement(summary: dict[str, Any]) -> str:
    """The plant's check as the estimate reports it: its error, or skipped and why (the
    bins a loop answered, or too few coherent ones)."""
    if summary.get("plant_agreement") is not None:
        return f"{summary['plant_agreement']:.3f}"
    bins = summary.get("plant_agreement_bins", {})
    return f"skipped ({bins.get('loop', 0)} bins the loop's)" if bins.get("loop") else \
        "skipped (too few coherent bins)"


def _simulated() -> None:
    print("| rig | torque | NRMSE, likelihood | NRMSE, default | distance ratio | adopted | "
          "plant_agreement |")
    print("|---|---|---|---|---|---|---|")
    for name, plant, meas in RIGS:
        for what, torque in _torques(int(SECONDS * FS)).items():
            log = _log(plant, meas, torque)
            before = _estimate(plant, log, False).summary
            after = dict(_estimate(plant, log, True).summary)
            ratio, adopted = _ratio(after)
            print(f"| {name} | {what} | {before['nrmse']['tau_ext']:.4f} | "
                  f"{after['nrmse']['tau_ext']:.4f} | {ratio:.2f} | {'yes' if adopted else 'no'} | "
                  f"{_agreement(after)} |")


def _emps() -> None:
    if not (EMPS / "DATA_EMPS_PULSES.mat").exists():
        print(f"EMPS: not found at {EMPS}")
        return
    d = scipy.io.loadmat(EMPS / "DATA_EMPS_PULSES.mat")
    t, qm, vir = (d[k].ravel() for k in ("t", "qm", "vir"))
    gtau = float(d["gtau"].ravel()[0])
    pulses = d["pulses_N"].ravel()
    truth = gtau * pulses
    plant = Plant(Actuator(95.0265, gtau, 203.957, 20.3515, offset=-3.16994))
    log = Log(t, vir - pulses, qm, current_timing="sampled", truth={"tau_ext_0": truth})
    for hindsight in (False, True):
        tau = _estimate(plant, log, hindsight).columns["tau_ext"]
        rms = np.sqrt(np.mean((tau[100:-100] - truth[100:-100]) ** 2)) / 175.75
        print(f"EMPS pulses, causal, {'default' if hindsight else 'likelihood alone'}: RMS "
              f"error {100 * rms:.2f} % of the pulse, mean on the pulses "
              f"{100 * (np.mean(tau[truth > 0]) / 175.75 - 1):+.2f} %")


def _cost() -> None:
    plant = preset("table1")
    log = _log(plant, Measurement(), _torques(1_000_000)["pulses"], seconds=1000.0)
    times = {}
    for hindsight in (False, True, False, True):  # interleaved, best of two
        t0 = time.perf_counter()
        _estimate(plant, log, hindsight)
        times.setdefault(hindsight, []).append(time.perf_counter() - t0)
    print(f"1 M samples, default causal estimate: {min(times[True]):.2f} s against "
          f"{min(times[False]):.2f} s with the likelihood alone "
          f"({min(times[True]) / min(times[False]):.2f}x)")


def main() -> None:
    _simulated()
    _emps()
    _cost()


if __name__ == "__main__":
    main()
