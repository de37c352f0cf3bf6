"""Coverage of the 95 % intervals on the paths the corpus of ``bench_verdicts.py`` does not
take: the actuator with direction-dependent friction, the actuator from two logs fitted
together, the actuator's output-error fit (``--method model``), and the chain per spring.

Each seed simulates its own logs (the 16,384-count encoder and 1 mA of current noise of
the simulator, Coulomb friction sticking at rest); a parameter is covered when
``estimate ± 1.96 σ`` holds the simulator's value. Goal: 90–98 % for every parameter.

Run: ``python benchmarks/bench_coverage_paths.py [SEEDS]`` (default 40; ≈ 3 minutes).
"""

from __future__ import annotations

import dataclasses
import sys

from flexsense import (
    Actuator,
    PositionLoop,
    identify_actuator,
    identify_chain_model,
    log_from_simulation,
    multisine,
    preset,
    simulate,
)
from flexsense.errors import IdentificationError

MOTOR = preset("table1-actuator")
ASYMMETRIC = dataclasses.replace(MOTOR, actuator=Actuator.with_directions(
    MOTOR.actuator.inertia, MOTOR.actuator.torque_constant, viscous=(4e-5, 6e-5),
    coulomb=(1.6e-3, 2.4e-3)))
CHAIN = preset("table1")


def _motor_log(plant, seed: int, speed: float):
    run = simulate(plant, multisine(10.0, 1000.0, 0.3, (2.0, 200.0)), 1000.0, seed=seed,
                   loop=PositionLoop.for_plant(plant, velocity_bias=speed))
    return log_from_simulation(run)[2500:]


def _chain_log(seed: int):
    run = simulate(CHAIN, multisine(15.0, 1000.0, 0.3, (1.0, 300.0)), 1000.0, seed=seed,
                   loop=PositionLoop.for_plant(CHAIN, velocity_bias=20.0))
    return log_from_simulation(run)[3000:]


def _covered(result, truth: dict[str, tuple[float, ...]]) -> dict[str, bool]:
    out = {}
    for name, values in truth.items():
        for j, ((lo, hi), value) in enumerate(zip(result.interval95(name), values)):
            label = name if len(values) == 1 else f"{name}[{j}]"
            out[label] = bool(lo <= value <= hi)
    return out


def _cases(seed: int) -> dict[str, dict[str, bool] | None]:
    act, asym = MOTOR.actuator, ASYMMETRIC.actuator
    symmetric = {"inertia": (act.inertia,), "viscous_friction": (act.viscous_friction,),
                 "coulomb_friction": (act.coulomb_friction,)}
    both = {"inertia": (asym.inertia,),
            "viscous_friction": (asym.viscous.positive, asym.viscous.negative),
            "coulomb_friction": (asym.coulomb.positive, asym.coulomb.negative)}
    chain = {"stiffness": CHAIN.chain.stiffness, "damping": CHAIN.chain.damping}
    runs = {
        "actuator, asymmetric friction (auto)": lambda: _covered(identify_actuator(
            ASYMMETRIC, [_motor_log(ASYMMETRIC, seed, 20.0), _motor_log(ASYMMETRIC, seed + 500,
                                                                       -20.0)],
            friction="asymmetric", offset=False), both),
        "actuator, two logs together (auto)": lambda: _covered(identify_actuator(
            MOTOR, [_motor_log(MOTOR, seed, 20.0), _motor_log(MOTOR, seed + 500, 20.0)],
            offset=False), symmetric),
        "actuator, output-error fit (model)": lambda: _covered(identify_actuator(
            MOTOR, _motor_log(MOTOR, seed, 20.0), offset=False, method="model"), symmetric),
        "chain, per spring (model)": lambda: _covered(identify_chain_model(
            CHAIN, _chain_log(seed), per_spring=True), chain),
    }
    out: dict[str, dict[str, bool] | None] = {}
    for name, run in runs.items():
        try:
            out[name] = run()
        except IdentificationError:
            out[name] = None
    return out


def main(seeds: int) -> None:
    counts: dict[str, dict[str, int]] = {}
    refused: dict[str, int] = {}
    for seed in range(seeds):
        for path, got in _cases(seed).items():
            refused.setdefault(path, 0)
            counts.setdefault(path, {})
            if got is None:
                refused[path] += 1
                continue
            for name, ok in got.items():
                counts[path][name] = counts[path].get(name, 0) + ok
    print(f"95 % interval coverage over {seeds} seeds (goal 90-98 %)\n")
    print("| path | parameter | covered | refused |\n|---|---|---|---|")
    for path, per in counts.items():
        answered = seeds - refused[path]
        for name, n in per.items():
            print(f"| {path} | {name} | {100 * n / max(answered, 1):.1f} % ({n} of "
                  f"{answered}) | {refused[path]} |")
    total = sum(sum(per.values()) for per in counts.values())
    cells = sum(len(per) * (seeds - refused[p]) for p, per in counts.items())
    print(f"\nall parameters: {100 * total / max(cells, 1):.1f} % of {cells}")



if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 40)
