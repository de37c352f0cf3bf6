"""The model fit from a poor start (issue 15, Deliver 1, the global start): starts at 0.2×,
0.5×, 2× and 5× the true stiffness on the 2-, 3-, 4- (non-uniform) and 5-mass rigs,
broadband and rigid-mode logs; the largest errors of k and c and the time per fit, now
(the fit to the frequency response starts it, the grid is the safety net), with the grid
alone (``FRF_START_ERROR`` below 0), with neither (also ``GRID_GAIN`` infinite), and with
neither and the band from the start's resonances (the fit before issue 15), in the same
run, and the ratio of the times now to before.

Run: ``python benchmarks/bench_starts.py`` (≈ 6 minutes).
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np

import flexsense.ident.model as model_fit
import flexsense.ident.output_error as output_error
from flexsense import (
    Chain,
    PositionLoop,
    identify_chain_model,
    log_from_simulation,
    multisine,
    preset,
    rigid_excitation,
    simulate,
)
from flexsense.errors import IdentificationError
from flexsense.ident.regressors import default_bandwidth
from flexsense.plant import modes

STARTS = (0.2, 0.5, 2.0, 5.0)
#: The presets, and a four-mass chain with a non-uniform profile (light end, soft middle)
FOUR = dataclasses.replace(preset("table1"), chain=Chain(
    inertias=(4e-5, 2e-5, 3e-5, 1e-5), stiffness=(1.5, 0.8, 1.2, 0.6), damping=0.004))
RIGS = [(name, preset(name)) for name in ("two-mass", "table1")] + [
    ("four-mass", FOUR), ("five-mass", preset("five-mass"))]


def logs(plant):
    top = float(modes(plant).omega[-1])
    broadband = multisine(10.0, 1000.0, 0.3, (1.0, min(1.3 * top, 600.0)))
    rigid, _ = rigid_excitation(plant, 30.0, 1000.0, 2.0)
    for kind, current in (("broadband", broadband), ("rigid-mode", rigid)):
        run = simulate(plant, current, 1000.0, seed=1,
                       loop=PositionLoop.for_plant(plant, velocity_bias=20.0))
        yield kind, log_from_simulation(run)[3000:]


def fit(plant, log, factor, old_band=False):
    start = dataclasses.replace(plant, chain=dataclasses.replace(
        plant.chain, stiffness=tuple(factor * k for k in plant.chain.stiffness)))
    # before issue 15 the band followed the start's top resonance
    band = default_bandwidth(log.fs, plant=start, current=log.current) if old_band else None
    t0 = time.perf_counter()
    try:
        got = identify_chain_model(start, log, bandwidth=band)
    except IdentificationError:
        return "refused", time.perf_counter() - t0
    k = np.abs(np.asarray(got.parameters["stiffness"]) / np.asarray(plant.chain.stiffness) - 1)
    c = np.abs(np.asarray(got.parameters["damping"]) / np.asarray(plant.chain.damping) - 1)
    return f"{100 * k.max():.3f} / {100 * c.max():.2f}", time.perf_counter() - t0


def main() -> None:
    print("| rig | log | start × k | now: k / c error [%], time | grid only | neither | "
          "neither, band from the start (before issue 15) | time now / before |")
    print("|---|---|---|---|---|---|---|---|")
    gain, gate = output_error.GRID_GAIN, model_fit.FRF_START_ERROR
    for name, plant in RIGS:
        for kind, log in logs(plant):
            for factor in STARTS:
                cells, times = [], []
                for grid, frf, old in ((gain, gate, False), (gain, -1.0, False),
                                       (math.inf, -1.0, False), (math.inf, -1.0, True)):
                    output_error.GRID_GAIN, model_fit.FRF_START_ERROR = grid, frf
                    text, seconds = fit(plant, log, factor, old)
                    cells.append(f"{text}, {seconds:.1f} s")
                    times.append(seconds)
                print(f"| {name} | {kind} | {factor:g} | {' | '.join(cells)} | "
                      f"{times[0] / times[3]:.2f} |")
    output_error.GRID_GAIN, model_fit.FRF_START_ERROR = gain, gate


if __name__ == "__main__":
    main()
