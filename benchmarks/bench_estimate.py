"""External-torque estimation: NRMSE with identified parameters, and smoother throughput.

    python benchmarks/bench_estimate.py

Rigs: Table I and five-mass, PD position loop, encoder 16384 counts/rev, 1 mA current
noise, 0.05 N·m sin(ωt) on the last mass for ω = 1..5 rad/s (20 s each). Parameters come
from identification (experiment 1 on the unloaded motor, the model method on a broadband
log), not from the truth. Printed beside each other: the RTS smoother, the causal
steady-state Kalman filter, and the paper's chain (zero phase and causal) on the same logs.
Throughput: the batch smoother on a 3-mass rig against a plain per-sample Python Kalman
loop on the same data (both timed in this run).
"""

from __future__ import annotations

import time

import numpy as np
import scipy.signal
from timing import best, interleaved

from flexsense import Plant, PositionLoop, preset, simulate
from flexsense.dsp import friction_sign
from flexsense.dsp.modal import ModalRecursion
from flexsense.excitation import multisine
from flexsense.ident import identify_actuator, identify_chain_model
from flexsense.io import Log
from flexsense.observers import (
    PaperEstimator,
    SteadyStateKalman,
    TorqueModel,
    kalman_design,
    kalman_filter,
    paper_offline,
    rts_smoother,
)
from flexsense.plant import interaction_run, starting_guess

FS, DT = 1000.0, 1e-3


def nrmse(est, truth, edge=2000):
    sl = slice(edge, truth.size - edge)
    return float(np.sqrt(np.mean((est[sl] - truth[sl]) ** 2) / np.mean(truth[sl] ** 2)))


def identified(true: Plant, actuator) -> Plant:
    start = starting_guess(true, actuator)
    r = simulate(true, multisine(15, FS, 0.3, (1.0, 300.0)), FS,
                 loop=PositionLoop.for_plant(true, velocity_bias=80.0), seed=4)
    return identify_chain_model(start, Log(r.time[3000:], r.current[3000:],
                                                  r.position[3000:])).plant


def main() -> None:
    act = preset("table1-actuator")
    r1 = simulate(act, multisine(20, FS, 0.3, (1.0, 50.0)), FS, loop=PositionLoop.for_plant(act), seed=3)
    actuator = identify_actuator(act, Log(r1.time, r1.current, r1.position)).plant.actuator
    print("NRMSE of the external torque (bounds: smoother 0.05, causal Kalman 0.08)")
    print("  (kalman: the causal filter's default, double-integrated random walk; kalman IRW: "
          "the integrated random walk; both with the causal friction sign)")
    print(f"  {'rig':10s} {'ω':>4s} {'smoother':>9s} {'kalman':>8s} {'kalman IRW':>11s} "
          f"{'kalman harmonic@ω':>18s} {'paper zp':>9s} {'paper causal':>13s}")
    for name in ("table1", "five-mass"):
        true = preset(name)
        plant = identified(true, actuator)
        design = kalman_design(plant, DT)
        third = kalman_design(plant, DT, model=TorqueModel(kind="double-integrated-random-walk"))
        # the smoother's default (integrated random walk) is `design`
        for w in (1.0, 2.0, 3.0, 4.0, 5.0):
            res = interaction_run(true, w)
            truth = res.tau_ext[:, -1]
            sign = friction_sign(res.position, DT, 100.0, causal=False)
            sm = rts_smoother(plant, design, res.current, res.position, sign).tau_ext[:, 0]
            harmonic = kalman_design(plant, DT, model=TorqueModel(kind="harmonic", frequency=w))
            causal_sign = friction_sign(res.position, DT, 100.0, causal=True)
            k3 = SteadyStateKalman(plant, third).run(res.current, res.position,
                                                     causal_sign).tau_ext[:, 0]
            kf = SteadyStateKalman(plant, design).run(res.current, res.position,
                                                      causal_sign).tau_ext[:, 0]
            kh = SteadyStateKalman(plant, harmonic).run(res.current, res.position,
                                                         causal_sign).tau_ext[:, 0]
            pz = paper_offline(plant, res.current, res.position, DT).tau_ext
            pc = PaperEstimator(plant, DT).run(res.current, res.position).tau_ext
            print(f"  {name:10s} {w:4.0f} {nrmse(sm, truth):9.4f} {nrmse(k3, truth):8.4f} "
                  f"{nrmse(kf, truth):11.4f} {nrmse(kh, truth):18.4f} {nrmse(pz, truth):9.4f} {nrmse(pc, truth):13.3f}")

    p = preset("table1")
    n = 1_000_000
    res = simulate(p, multisine(n / FS, FS, 0.2, (1.0, 20.0), n_periods=50), FS,
                   loop=PositionLoop.for_plant(p), seed=2)
    sign = friction_sign(res.position, DT, 100.0, causal=False)
    design = kalman_design(p, DT)
    t_s = best(lambda: rts_smoother(p, design, res.current, res.position, sign), 3)
    m = 50_000
    t0 = time.perf_counter()
    kalman_filter(p, design, res.current[:m], res.position[:m], sign[:m])
    t_loop = (time.perf_counter() - t0) / m * n
    print(f"\nbatch RTS smoother, 3 masses: {n / t_s / 1e6:.2f} M samples/s (target 2 M); "
          f"a per-sample Python Kalman loop (time-varying filter, forward pass only): "
          f"{n / t_loop / 1e3:.0f} k samples/s; ratio {t_loop / t_s:.0f}x")
    # two more encoders (masses 1 and 3) as measurements: the same smoother, three outputs
    three = kalman_design(p, DT, encoders=(0, 1, 3))
    y = np.column_stack([res.position, res.theta[:, 1], res.theta[:, 3]])
    t_s1, t_s3 = interleaved(lambda: rts_smoother(p, design, res.current, res.position, sign),
                             lambda: rts_smoother(p, three, res.current, y, sign), 3)
    print(f"same smoother with encoders on masses 1 and 3 too: {n / t_s3 / 1e6:.2f} M samples/s "
          f"(target 1.5 M), {t_s3 / t_s1:.2f}x the motor-encoder-only time in this run")
    # its floor: the first-order lfilter passes of its two modal recursions (the forward
    # filter's and the backward smoother's kept modes) over the log, nothing else
    modes = [ModalRecursion(design.a @ (np.eye(design.a.shape[0]) - design.gain @ design.c),
                            np.eye(design.a.shape[0])),
             ModalRecursion(design.smoother_gain, np.eye(design.a.shape[0]))]
    poles = [lam for rec in modes for lam in rec.lam]
    drive = np.random.default_rng(0).standard_normal(n) + 0j

    def floor() -> None:
        for lam in poles:
            scipy.signal.lfilter([1.0], [1.0, -lam], drive)

    t_s, t_floor = interleaved(lambda: rts_smoother(p, design, res.current, res.position, sign),
                               floor, 3)
    print(f"smoother at 1 M samples: {t_s:.3f} s, its floor ({len(poles)} first-order lfilter "
          f"passes) {t_floor:.3f} s: {t_s / t_floor:.2f}x (goal 3x)")


if __name__ == "__main__":
    main()
