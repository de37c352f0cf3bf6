"""The model fit from a poor start (issue 15, Deliver 1, the global start): starts at 0.2×,
0.5×, 2× and 5× the true stiffness on the 2-, 3- and 5-mass rigs, broadband and
rigid-mode logs; the largest errors of k and c and the time per fit, now (the fit to the
frequency response starts it, the grid is the safety net), with the grid alone
(``FRF_START_ERROR`` below 0) and with neither (also ``GRID_GAIN`` infinite: the fit before
issue 15), in the same run, and the ratio of the times now to neither.

Run: ``python benchmarks/bench_starts.py`` (≈ 3 minutes).
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np

import flexsense.ident.model as model_fit
from flexsense import (
    PositionLoop,
    identify_chain_model,
    log_from_simulation,
    multisine,
    preset,
    rigid_excitation,
    simulate,
)
from flexsense.errors import IdentificationError
from flexsense.plant import modes

STARTS = (0.2, 0.5, 2.0, 5.0)


def logs(plant):
    top = float(modes(plant).omega[-1])
    broadband = multisine(10.0, 1000.0, 0.3, (1.0, min(1.3 * top, 600.0)))
    rigid, _ = rigid_excitation(plant, 30.0, 1000.0, 2.0)
    for kind, current in (("broadband", broadband), ("rigid-mode", rigid)):
        run = simulate(plant, current, 1000.0, seed=1,
                       loop=PositionLoop.for_plant(plant, velocity_bias=20.0))
        yield kind, log_from_simulation(run)[3000:]


def fit(plant, log, factor):
    start = dataclasses.replace(plant, chain=dataclasses.replace(
        plant.chain, stiffness=tuple(factor * k for k in plant.chain.stiffness)))
    t0 = time.perf_counter()
    try:
        got = identify_chain_model(start, log)
    except IdentificationError:
        return "refused", time.perf_counter() - t0
    k = np.abs(np.asarray(got.parameters["stiffness"]) / np.asarray(plant.chain.stiffness) - 1)
    c = np.abs(np.asarray(got.parameters["damping"]) / np.asarray(plant.chain.damping) - 1)
    return f"{100 * k.max():.3f} / {100 * c.max():.2f}", time.perf_counter() - t0


def main() -> None:
    print("| rig | log | start × k | now: k / c error [%], time | grid only | neither | "
          "time now / neither |")
    print("|---|---|---|---|---|---|---|")
    gain, gate = model_fit.GRID_GAIN, model_fit.FRF_START_ERROR
    for name in ("two-mass", "table1", "five-mass"):
        plant = preset(name)
        for kind, log in logs(plant):
            for factor in STARTS:
                cells, times = [], []
                for grid, frf in ((gain, gate), (gain, -1.0), (math.inf, -1.0)):
                    model_fit.GRID_GAIN, model_fit.FRF_START_ERROR = grid, frf
                    text, seconds = fit(plant, log, factor)
                    cells.append(f"{text}, {seconds:.1f} s")
                    times.append(seconds)
                print(f"| {name} | {kind} | {factor:g} | {' | '.join(cells)} | "
                      f"{times[0] / times[2]:.2f} |")
    model_fit.GRID_GAIN, model_fit.FRF_START_ERROR = gain, gate


if __name__ == "__main__":
    main()
