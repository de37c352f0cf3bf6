"""The chain fit's Runge–Kutta bias on its fastest mode (issue 31, Deliver 5, measured).

The output-error chain fit simulates the chain with classical Runge–Kutta sub-steps of at
most ``MAX_OMEGA_H`` (``ω_max h``) each. At ``ω h = 1`` one RK4 step damps a mode by
|R(i)| = 0.9931 and slows it by 0.56 % of its phase per step, which would show as a bias of
the stiffness that sets the fastest mode. This prints that bias on simulated logs whose
fastest mode lies at ``ω_max h`` 0.25, 0.5 and 0.6 (the Table I chain with its springs made
stiffer, at 1 kHz; at 0.75 and 0.95 these logs defeat the fit from any start, which says so:
``fit_variation``, ``frf_agreement``): every spring's k from the default sub-steps and from sub-steps four
times as fine (RK4's error then 256 times smaller: the exact discretisation's answer to
within the fit's own scatter), each against the simulator's truth.

    python benchmarks/bench_discretisation.py      # ≈ 1 min
"""

from __future__ import annotations

import dataclasses

import numpy as np

from flexsense import (
    PositionLoop,
    identify_chain_model,
    log_from_simulation,
    multisine,
    preset,
    simulate,
)
from flexsense.ident import anchored
from flexsense.plant import starting_guess

DT = 1e-3


def _fit(true, log, max_omega_h: float) -> tuple[np.ndarray, int]:
    """The fitted stiffnesses and the sub-steps per sample at ``max_omega_h``, started from
    ``starting_guess``'s damping and the true stiffness 15 % low (the guess's k = 1 is a
    wrong basin for the stiffened chains)."""
    guess = starting_guess(true)
    guess = dataclasses.replace(guess, chain=dataclasses.replace(
        guess.chain, stiffness=tuple(0.85 * k for k in true.chain.stiffness)))
    default = anchored.MAX_OMEGA_H
    anchored.MAX_OMEGA_H = max_omega_h
    try:
        result = identify_chain_model(guess, log)
    finally:
        anchored.MAX_OMEGA_H = default
    return np.asarray(result.parameters["stiffness"]), int(result.details["substeps"])


def _pct(got: np.ndarray, ref: np.ndarray, scale: np.ndarray | None = None) -> str:
    """``got − ref`` per spring in % of ``scale`` (default ``ref``)."""
    scale = ref if scale is None else scale
    return ", ".join(f"{100 * (g - r) / s:+.3f} %" for g, r, s in zip(got, ref, scale))


def main() -> None:
    base = preset("table1")
    # ω_max of the chain clamped at the motor: what substeps_for sees
    omega = anchored.fastest_mode(base.chain)
    print(f"Table I chain: ω_max {omega:.1f} rad/s, ω_max h {omega * DT:.3f} at 1 kHz")
    print("| ω_max h | sub-steps | k error per spring, default | sub-steps | "
          "k error per spring, 4x finer | default − finer |")
    print("|---|---|---|---|---|---|")
    for target in (0.25, 0.5, 0.6):
        scale = (target / (omega * DT)) ** 2  # k scales ω²
        chain = dataclasses.replace(base.chain, stiffness=tuple(scale * k for k in base.chain.stiffness))
        true = dataclasses.replace(base, chain=chain)
        current = multisine(10.0, 1.0 / DT, 0.3, (1.0, 0.9 * target / DT))
        loop = PositionLoop.for_plant(true, velocity_bias=80.0)
        log = log_from_simulation(simulate(true, current, 1.0 / DT, loop=loop, seed=1))[3000:]
        k_true = np.asarray(chain.stiffness)
        coarse, n_coarse = _fit(true, log, anchored.MAX_OMEGA_H)
        fine, n_fine = _fit(true, log, anchored.MAX_OMEGA_H / 4)
        print(f"| {target:.2f} | {n_coarse} | {_pct(coarse, k_true)} | {n_fine} | "
              f"{_pct(fine, k_true)} | {_pct(coarse, fine, k_true)} |")


if __name__ == "__main__":
    main()
