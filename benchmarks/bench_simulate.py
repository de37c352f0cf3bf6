"""Simulator throughput (issue 19): the sampled closed loop (quantised encoder, filtered
velocity, PD loop, current saturation, implicit Coulomb friction) against a compiled loop
of the same law (numba, a benchmark-only dependency; skipped without it), at 3 masses
(Table I) and 10 (a uniform chain), 10 minutes at 1 kHz; and the open-loop linear
simulation against python-control's ``forced_response`` and ``scipy.signal.dlsim``.

    python benchmarks/bench_simulate.py [--minutes 10]

Every timing is the best of ``--repeat`` runs in this process (the simulator's compile,
about 0.3 s once per rig, and numba's are outside them; both are printed). The
trajectories are compared encoder count by encoder count: the same law rounds
differently in the two, and a chaotic stick–slip rig may part at a count's edge.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import time

import numpy as np
import scipy.signal
from timing import best

from flexsense import Measurement, PositionLoop, preset, simulate
from flexsense.excitation import multisine
from flexsense.plant import Chain, Plant, discretize_state_space, state_matrices


def uniform(masses: int) -> Plant:
    return dataclasses.replace(preset("table1"), chain=Chain(
        inertias=(1.64985e-3 / masses,) * masses, stiffness=1.2 * masses / 5,
        damping=0.004 * masses / 5))


def references(current: np.ndarray, plant: Plant, dt: float, speed: float, ramp: float):
    """The loop's references as the simulator forms them: the rigid body's ZOH double
    integral of the feed-forward current, plus a raised-cosine run-up to ``speed``."""
    acc = plant.actuator.torque_constant / plant.total_inertia * current
    omega = np.concatenate(([0.0], np.cumsum(acc[:-1]) * dt))
    theta = np.concatenate(([0.0], np.cumsum(omega[:-1] * dt + 0.5 * acc[:-1] * dt**2)))
    t = np.arange(current.size) * dt
    r = np.clip(t / ramp, 0.0, 1.0)
    omega_b = speed * 0.5 * (1.0 - np.cos(np.pi * r))
    theta_b = np.where(t < ramp, speed * ramp * 0.5 * (r - np.sin(np.pi * r) / np.pi),
                       speed * ramp * 0.5 + speed * (t - ramp))
    return theta + theta_b, omega + omega_b


def numba_loop():
    import numba

    @numba.njit(cache=False, fastmath=False)
    # a numba kernel takes plain arrays and scalars
    def run(ad, bm, b_i, w, x0, kp, kd, imax, pole, quantum, f_pos, f_neg, offset, dt,  # noqa: PLR0913
            states, applied, friction):
        nx = ad.shape[0]
        size = nx // 2
        x = x0.copy()
        nxt = np.empty(nx)
        qprev = quantum * np.floor(x[0] / quantum + 0.5)
        vel = 0.0
        for k in range(w.shape[0]):
            states[k] = x
            tq = quantum * np.floor(x[0] / quantum + 0.5)
            vel = pole * vel + (1.0 - pole) * (tq - qprev) / dt
            i = w[k, 0] + kp * (w[k, 1] - tq) + kd * (w[k, 2] - vel)
            i = min(max(i, -imax), imax)
            for r in range(nx):
                acc = b_i[r] * i - offset * bm[r]
                for c in range(nx):
                    acc += ad[r, c] * x[c]
                nxt[r] = acc
            f = min(max(-nxt[size] / bm[size], -f_pos), f_neg)
            for r in range(nx):
                x[r] = nxt[r] + f * bm[r]
            qprev = tq
            applied[k] = i
            friction[k] = f

    return run


def closed_loop(masses: int, minutes: float, repeat: int, run) -> None:
    fs, dt = 1000.0, 1e-3
    plant = {3: preset("table1"), 5: preset("five-mass")}.get(masses) or uniform(masses)
    n = int(minutes * 60 * fs)
    current = multisine(minutes * 60, fs, 0.3, (1.0, 20.0))
    loop = PositionLoop.for_plant(plant, velocity_bias=5.0)
    t0 = time.perf_counter()
    ours = simulate(plant, current, fs, loop=loop)
    first = time.perf_counter() - t0
    t_ours = best(lambda: simulate(plant, current, fs, loop=loop), repeat)
    line = (f"| {masses} | {n:,} | {t_ours * 1e9 / n:.0f} | {first - t_ours:.2f} |")
    if run is None:
        print(line + " (numba not installed) | | |")
        return
    a, b = state_matrices(plant)
    ad, bd = discretize_state_space(a, b, dt)
    bm = bd[:, 0] / plant.actuator.torque_constant
    act = plant.actuator
    q = Measurement().encoder_resolution
    nx = ad.shape[0]
    law = (loop.kp, loop.kd, loop.i_max, math.exp(-loop.velocity_filter * dt), q,
           act.coulomb_friction + act.coulomb_asymmetry,
           act.coulomb_friction - act.coulomb_asymmetry, act.offset, dt)

    def compiled() -> np.ndarray:
        """As a simulator must: the references formed, the outputs allocated, the loop."""
        theta_ref, omega_ref = references(current, plant, dt, loop.velocity_bias, loop.bias_ramp)
        w = np.column_stack([current, theta_ref, omega_ref])
        states, applied, fric = np.empty((n, nx)), np.empty(n), np.empty(n)
        run(ad, bm, bd[:, 0], w, np.zeros(nx), *law, states, applied, fric)
        return states

    t0 = time.perf_counter()
    states = compiled()
    compile_numba = time.perf_counter() - t0
    t_numba = best(compiled, repeat)
    counts = np.round(ours.theta[:, 0] / q)
    theirs = np.round(states[:, 0] / q)
    differ = np.flatnonzero(counts != theirs)
    first_diff = f"sample {differ[0]:,}" if differ.size else "none"
    print(line + f" {t_numba * 1e9 / n:.0f} ({compile_numba:.1f} s) | {t_ours / t_numba:.2f} | "
          f"{first_diff} |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--minutes", type=float, default=10.0)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    try:
        run = numba_loop()
    except ImportError:
        run = None
    print("| masses | samples | flexsense [ns/sample] | its compile [s] | numba [ns/sample] "
          "(its compile) | ratio | first differing encoder count |")
    print("|---|---|---|---|---|---|---|")
    for masses in (3, 5, 10):
        closed_loop(masses, args.minutes, args.repeat, run)

    for masses in (5, 10):
        open_loop(masses, args.repeat)


def open_loop(masses: int, repeat: int) -> None:
    import control

    fs = 1000.0
    lin = preset("five-mass") if masses == 5 else uniform(10)
    a, b = state_matrices(lin)
    m = 120_000
    current = multisine(m / fs, fs, 0.3, (1.0, 20.0))
    u = np.vstack([current, np.zeros((lin.n_masses, m))])
    t = np.arange(m) / fs
    dsys = control.c2d(control.ss(a, b, np.eye(a.shape[0]), 0), 1 / fs, "zoh")
    ad, bd = discretize_state_space(a, b, 1 / fs)
    frictionless = dataclasses.replace(lin, actuator=dataclasses.replace(
        lin.actuator, coulomb_friction=0.0))
    t_ours = best(lambda: simulate(frictionless, current, fs, measurement=Measurement.exact()),
                  repeat)
    t_ctrl = best(lambda: control.forced_response(dsys, T=t, U=u), repeat)
    t_dlsim = best(lambda: scipy.signal.dlsim((ad, bd, np.eye(ad.shape[0]), np.zeros(bd.shape),
                                               1 / fs), u.T), repeat)
    print(f"open loop, {masses} masses, {m} samples: flexsense {m / t_ours:,.0f} samples/s, "
          f"control.forced_response {m / t_ctrl:,.0f} ({t_ctrl / t_ours:.1f}x the time), "
          f"scipy.signal.dlsim {m / t_dlsim:,.0f} ({t_dlsim / t_ours:.1f}x)")


if __name__ == "__main__":
    main()
