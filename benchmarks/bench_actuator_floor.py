"""``identify_actuator`` against the same work written directly with scipy, and what its
diagnostics cost (issue 34, Deliver 3).

The floor: the log's current and position through the same zero-phase order-4 Butterworth
(``scipy.signal.sosfiltfilt``) at the same band, the central differences of the filtered
position, the current aligned to them (the mean of samples k−1 and k), and one
``numpy.linalg.lstsq`` of k_t·i on [θ̈, θ̇, sign θ̇, 1] — no constraint, no standard
errors, no checks. flexsense's fit is timed whole, and its diagnostics apart, each by a
timer around the function that computes it: the allowances' refits (the band lowered,
the delay, the reversals), the frequency-response check, the delay scan and the
quantum's band. Best of 3 rounds each, interleaved; J from both printed beside them.

Run: ``python benchmarks/bench_actuator_floor.py [ROWS]`` (default 1 M rows, ≈ 1 minute).
"""

from __future__ import annotations

import functools
import math
import sys
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import scipy.signal

from flexsense import PositionLoop, multisine, preset, simulate
from flexsense.ident import actuator
from flexsense.ident.regressors import default_bandwidth
from flexsense.io import Log

#: The diagnostics timed apart, by their function in ``flexsense.ident.actuator``.
DIAGNOSTICS = {"_allowance": "allowances' refits", "_agreement": "frequency-response check",
               "_undo_delay": "delay scan", "quantum_bandwidth": "quantum's band"}


def floor(log: Log, kt: float, bw: float) -> float:
    """J from the plain scipy pipeline of the module notes."""
    sos = scipy.signal.butter(4, bw / (2 * math.pi), fs=log.fs, output="sos")
    p = scipy.signal.sosfiltfilt(sos, log.position)
    i = scipy.signal.sosfiltfilt(sos, log.current)
    dt, edge = log.dt, 200
    v = (p[2:] - p[:-2]) / (2 * dt)
    a = (p[2:] - 2 * p[1:-1] + p[:-2]) / dt**2
    u = kt * 0.5 * (i[:-2] + i[1:-1])
    rows = slice(edge, v.size - edge)
    regressors = np.column_stack([a[rows], v[rows], np.sign(v[rows]), np.ones(v[rows].size)])
    return float(np.linalg.lstsq(regressors, u[rows], rcond=None)[0][0])


def _timed(name: str, spent: dict[str, float]) -> Callable[..., Any]:
    inner = getattr(actuator, name)

    @functools.wraps(inner)
    def run(*args: Any, **kwargs: Any) -> Any:
        t0 = time.perf_counter()
        try:
            return inner(*args, **kwargs)
        finally:
            spent[name] += time.perf_counter() - t0
    return run


def main(rows: int) -> None:
    plant = preset("table1-actuator")
    periods = max(1, rows // 20_000)
    run = simulate(plant, np.tile(multisine(20.0, 1000.0, 0.3, (1.0, 50.0)), periods), 1000.0,
                   loop=PositionLoop.for_plant(plant), seed=3)
    log = Log(run.time, run.current, run.position)
    kt, bw = plant.actuator.torque_constant, default_bandwidth(log.fs)
    actuator.identify_actuator(plant, log[:20_000])  # imports and first calls out of the way
    spent = dict.fromkeys(DIAGNOSTICS, 0.0)
    originals = {name: getattr(actuator, name) for name in DIAGNOSTICS}
    best = {"floor": math.inf, "flexsense": math.inf}
    parts: dict[str, float] = {}
    try:
        for name in DIAGNOSTICS:
            setattr(actuator, name, _timed(name, spent))
        for _ in range(3):
            t0 = time.perf_counter()
            j_floor = floor(log, kt, bw)
            best["floor"] = min(best["floor"], time.perf_counter() - t0)
            spent.update(dict.fromkeys(DIAGNOSTICS, 0.0))
            t0 = time.perf_counter()
            fit = actuator.identify_actuator(plant, log)
            took = time.perf_counter() - t0
            if took < best["flexsense"]:
                best["flexsense"], parts = took, dict(spent)
    finally:
        for name, f in originals.items():
            setattr(actuator, name, f)
    diagnostics = sum(parts.values())
    core = best["flexsense"] - diagnostics
    print(f"{log.n_samples} rows, band {bw:.4g} rad/s; J: flexsense "
          f"{fit.parameters['inertia']:.6g}, the floor's lstsq {j_floor:.6g}")
    print(f"the floor (filter, differences, lstsq): {best['floor']:.3f} s")
    print(f"identify_actuator, whole: {best['flexsense']:.3f} s, "
          f"{best['flexsense'] / best['floor']:.2f}x the floor")
    for name, what in DIAGNOSTICS.items():
        print(f"  {what}: {parts[name]:.3f} s")
    print(f"identify_actuator without those: {core:.3f} s, {core / best['floor']:.2f}x the "
          f"floor (issue 34's goal: 1.5x, the diagnostics included)")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 1_000_000)
