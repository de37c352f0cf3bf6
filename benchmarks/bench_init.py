"""``flexsense init`` on simulated broadband logs (issue 30, Deliver 3): the number of masses
found, the stiffnesses and inertias it writes, and ``identify chain`` started from its file
(every inertia, spring and damper free, per spring) against the simulator's chain.

Rigs: the Table I motor with 2, 3, 4 and 5 masses (the motor included), chain damping
0.004 and 0.002 N·m·s/rad; each an open-loop log (0.12 A of offset, so that the motor turns
at about 40 rad/s without reversing, under a 0.05 A multisine over 1–400 rad/s; the first
of its three periods dropped), five seeds each. Printed per rig: how often the count was
right, the worst stiffness and inertia error of ``init`` where it was, the worst of
``identify chain`` from that file, how often its 95 % intervals held the truth, how far
(relative) its farthest parameter lies from the same fit started at the simulator's plant
(near 0: init's start is not what limits the answer, the log's noise is), and the time of
``init``.

Run: ``python benchmarks/bench_init.py [SEEDS]`` (≈ 9 minutes at 5 seeds on 2 cores).
"""

from __future__ import annotations

import sys
import time

import numpy as np

from flexsense import (
    Chain,
    Plant,
    identify_chain_model,
    log_from_simulation,
    modes,
    multisine,
    preset,
    simulate,
)
from flexsense.errors import IdentificationError
from flexsense.ident.structure import initial_plant

MOTOR = preset("table1").actuator
CHAINS = {
    "2 masses": ((1.64985e-3,), (1.2,)),
    "3 masses": ((8e-4, 6e-4), (1.5, 0.9)),
    "4 masses (Table I)": ((5.1529e-4, 5.1529e-4, 6.1927e-4), (1.2, 1.2, 1.2)),
    "5 masses": ((4e-4, 4e-4, 3e-4, 5e-4), (1.2, 2.0, 1.0, 1.5)),
    "5 masses, 1 mode barely seen": ((4e-4, 3e-4, 2e-4, 1e-4), (1.2, 1.0, 0.8, 0.5)),
    "5 masses, every mode seen": ((4e-4, 4e-4, 4e-4, 4e-4), (2.0, 1.5, 1.0, 0.5)),
}


def nearest_pair(plant: Plant) -> float:
    """How far apart [relative] the motor's response's closest resonance and
    anti-resonance lie: a mode whose pair nearly cancels barely shows in the response."""
    res, anti = modes(plant).omega, modes(plant, boundary="clamped").omega
    return float(min(np.min(np.abs(anti - r)) / r for r in res))


def broadband_log(plant: Plant, seed: int):
    """The open-loop broadband log of the module notes."""
    u = 0.12 + multisine(60.0, 1000.0, 0.05, (1.0, 400.0), n_periods=3)
    return log_from_simulation(simulate(plant, u, 1000.0, seed=seed))[20000:]


def _worst(got, true) -> float:
    return float(np.max(np.abs(np.asarray(got) / np.asarray(true) - 1)))


def one(plant: Plant, seed: int) -> dict[str, float] | None:
    """init and the chain fit from its file on one log; None where the count is wrong."""
    log = broadband_log(plant, seed)
    t0 = time.perf_counter()
    found = initial_plant(plant, log)
    elapsed = time.perf_counter() - t0
    chain, true = found.plant.chain, plant.chain
    assert chain is not None and true is not None
    if chain.n != true.n:
        return {"masses": chain.n + 1, "seconds": elapsed}
    try:
        fit = identify_chain_model(found.plant, log, free=("inertias", "stiffness", "damping"),
                                   per_spring=True)
    except IdentificationError:
        return {"masses": chain.n + 1, "seconds": elapsed, "k": _worst(chain.stiffness, true.stiffness),
                "J": _worst(chain.inertias, true.inertias), "refused": 1.0}
    held = all(lo <= v <= hi for name in ("stiffness", "inertias")
               for (lo, hi), v in zip(fit.interval95(name), getattr(true, name)))
    # the same fit started from the simulator's plant: where both land on one optimum, what
    # is left of the error is the log's noise, not init's start
    ideal = identify_chain_model(plant, log, free=("inertias", "stiffness", "damping"),
                                 per_spring=True)
    return {"masses": chain.n + 1, "seconds": elapsed,
            "k": _worst(chain.stiffness, true.stiffness), "J": _worst(chain.inertias, true.inertias),
            "k_fit": _worst(fit.parameters["stiffness"], true.stiffness),
            "J_fit": _worst(fit.parameters["inertias"], true.inertias), "held": float(held),
            "apart": max(_worst(fit.parameters[nm], ideal.parameters[nm])
                         for nm in ("stiffness", "inertias", "damping"))}


def main(seeds: int) -> None:
    print("| rig | closest pole-zero pair | damping | masses right | init: worst k / J error | "
          "identify chain from it: worst k / J error, intervals holding all; farthest parameter "
          "from the same fit started at the truth | init time |\n"
          "|---|---|---|---|---|---|---|")
    for name, (inertias, stiffness) in CHAINS.items():
        for c in (0.004, 0.002):
            plant = Plant(MOTOR, Chain(inertias, stiffness, c))
            rows = [one(plant, seed) for seed in range(seeds)]
            right = [r for r in rows if r and r["masses"] == plant.chain.n + 1]
            fitted = [r for r in right if "k_fit" in r]
            counts = ", ".join(sorted({str(int(r["masses"])) for r in rows if r}))
            init_err = (f"{100 * max(r['k'] for r in right):.2f} % / "
                        f"{100 * max(r['J'] for r in right):.2f} %" if right else "-")
            fit_err = (f"{100 * max(r['k_fit'] for r in fitted):.2f} % / "
                       f"{100 * max(r['J_fit'] for r in fitted):.2f} %, "
                       f"{int(sum(r['held'] for r in fitted))} of {len(fitted)}; "
                       f"{max(r['apart'] for r in fitted):.1e}"
                       if fitted else "-")
            secs = max(r["seconds"] for r in rows if r)
            print(f"| {name} | {100 * nearest_pair(plant):.1f} % | {c:g} | {len(right)} of "
                  f"{seeds} (found {counts}) | {init_err} | "
                  f"{fit_err} | ≤ {secs:.2f} s |", flush=True)


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 5)
