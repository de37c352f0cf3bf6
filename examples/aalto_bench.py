"""A real bench into flexsense: the Aalto / Åbo Akademi marine-thruster test bench (22 masses,
two gear stages, encoders inside the chain, two torque transducers, a logged load motor).

    python examples/aalto_bench.py OUT_DIR [--data ../shared/data/aalto]

reads the operators' files (see ``../shared/data/aalto/README.md``; MIT data from M.
Manngård et al., MSSP 172 (2022) 108969) and writes into OUT_DIR:

- ``bench.toml``: the plant, lumped from the nominal parameters of ``TestBenchData.m``
  (parsed, not copied: every number comes from the data folder at run time);
- ``sensorsR.csv`` and ``motorR.csv`` for the runs R = 1, 2, 3, in flexsense's columns and
  SI units, to be joined on their common clock (``--join``).

Then, for instance::

    flexsense identify chain --plant OUT_DIR/bench.toml OUT_DIR/sensors1.csv \\
        --join OUT_DIR/motor1.csv --method model --free stiffness_3,damping_3

The lumping (a judgement, written down here):

- the 22 masses become the motor and 7 chain masses; a mass between two soft springs is
  split half to each side, springs in series add as compliances (dampers likewise);
- chain mass 1 is the flexible couplings' flywheel (masses 4–6), 2 the coupling hub that
  carries the first encoder (mass 7), 3 the soft 6 mm shaft's far end with the second
  encoder (8–9), 4 the upper transducer's far side to the upper gearbox (10–12), 5 the
  gearbox output with the third encoder (13–14), 6 the 16 mm shaft's far end with the
  fourth encoder (15–17), 7 the lower gearbox output to the propeller and the load motor
  (18–22); the gears (3 and 4) stay where they are, every value in its own mass's units;
- the upper transducer measures spring 4; the lower one sits inside mass 7 and is not used;
- the load motor's torque, × 8 through its belt and with the sign of a brake, is a known
  load on mass 7; the drive motor's logged torque is the input (a ``torque`` column);
- there is no encoder on the drive motor (the logs have none);
- friction to the frame, from the steady state of the three runs (mean torques at
  338 rad/s): what the drive loses before the upper transducer is the motor's Coulomb
  friction, what is lost between the transducers is on mass 4, what the lower transducer
  carries beyond the load motor's torque is on mass 7 (the bench has a single speed, so
  viscous and Coulomb friction cannot be told apart; Coulomb is used).
"""

from __future__ import annotations

import argparse
import ast
import math
import operator
import re
from pathlib import Path

import numpy as np

from flexsense import Actuator, Chain, Plant
from flexsense.io import write_plant
from flexsense.io.tables import write_table

DATA = Path(__file__).resolve().parents[2] / "shared" / "data" / "aalto"
RUNS = (1, 2, 3)
#: chain mass → the bench's masses (1-based), a half (0.5) for one split between two
#: neighbours; the actuator first
GROUPS = ({1: 1, 2: 1, 3: 1, 4: 0.5}, {4: 0.5, 5: 1, 6: 0.5}, {6: 0.5, 7: 1}, {8: 1, 9: 1},
          {10: 1, 11: 1, 12: 1}, {13: 1, 14: 1}, {15: 1, 16: 1, 17: 1},
          {18: 1, 19: 1, 20: 1, 21: 1, 22: 1})
#: chain spring → the bench's springs in series (1-based)
SPRINGS = ((3, 4), (5, 6), (7,), (9,), (12,), (14,), (17,))
#: the bench's encoders and upper transducer → flexsense columns
ENCODERS = {"first encoder": "position_2", "second encoder": "position_3",
            "third encoder": "position_5", "fourth encoder": "position_6",
            "fifth encoder": "position_7"}
UPPER = ("upper torque sensor", "shaft_torque_4")
#: the same columns on the full plant (``bench_full.toml``): a sensor on bench mass m is on
#: flexsense's DOF m − 1, the upper transducer on bench shaft 9 is flexsense's spring 9
FULL_COLUMNS = {"first encoder": "position_6", "second encoder": "position_7",
                "third encoder": "position_13", "fourth encoder": "position_14",
                "fifth encoder": "position_21", "upper torque sensor": "shaft_torque_9"}
FULL_LOAD = "load_torque_21"
LOAD_BELT = 8.0  # the load motor's belt (readme.txt: "Propeller motor gear ratio 1:8")

_OPS = {ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul,
        ast.Div: operator.truediv, ast.Pow: operator.pow}


def shaft_inertia_stiffness(d: float, length: float, shear: float, density: float
                            ) -> tuple[float, float]:
    """A round steel shaft: torsional stiffness G J_p / L and inertia ρ L J_p."""
    polar = math.pi * d**4 / 32.0
    return shear * polar / length, density * length * polar


def _value(node: ast.AST, names: dict[str, float]) -> float:
    if isinstance(node, ast.Constant) and isinstance(node.value, (int, float)):
        return float(node.value)
    if isinstance(node, ast.Name):
        return names[node.id]
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub):
        return -_value(node.operand, names)
    if isinstance(node, ast.BinOp) and type(node.op) in _OPS:
        return float(_OPS[type(node.op)](_value(node.left, names), _value(node.right, names)))
    raise ValueError(f"not an arithmetic expression: {ast.dump(node)}")


def _vector(text: str, names: dict[str, float]) -> list[float]:
    """A MATLAB row vector ``[a b (c*d)]``: entries split on blanks outside parentheses."""
    body, depth, items, word = text.strip().strip("[]'"), 0, [], ""
    for ch in body + " ":
        depth += (ch == "(") - (ch == ")")
        if ch in " ,;" and depth == 0:
            if word:
                items.append(word)
            word = ""
        else:
            word += ch
    return [_value(ast.parse(w.replace("^", "**"), mode="eval").body, names) for w in items]


def read_bench_data(path: Path) -> dict[str, list[float]]:
    """``MassmomentI`` (as ``inertias``) and the vectors of ``TestBenchData.m`` (arithmetic
    only: nothing in the file is executed)."""
    names: dict[str, float] = {"pi": math.pi}
    inertia: dict[int, float] = {}
    vectors: dict[str, list[float]] = {}
    for raw in path.read_text().splitlines():
        line = raw.split("%", 1)[0].strip().rstrip(";")
        if "=" not in line:
            continue
        left, right = (s.strip() for s in line.split("=", 1))
        call = re.match(r"^\[(\w+),\s*(\w+)\]$", left)
        try:
            if call and right.startswith("Shaft_inertia_stiffness("):
                args = [_value(ast.parse(a.strip(), mode="eval").body, names)
                        for a in right[len("Shaft_inertia_stiffness("):-1].split(",")]
                names[call.group(1)], names[call.group(2)] = shaft_inertia_stiffness(*args)
            elif m := re.match(r"^MassmomentI\((\d+)\)$", left):
                inertia[int(m.group(1))] = _value(ast.parse(right.replace("^", "**"),
                                                            mode="eval").body, names)
            elif right.startswith("["):
                vectors[left] = _vector(right, names)
            elif re.match(r"^\w+$", left):
                names[left] = _value(ast.parse(right.replace("^", "**"), mode="eval").body, names)
        except (KeyError, ValueError, SyntaxError, ZeroDivisionError):
            continue  # strings, cell arrays, cumprod: not needed
    return {"inertias": [inertia[i] for i in sorted(inertia)], **vectors}


def _series(values: list[float]) -> float:
    return 1.0 / sum(1.0 / v for v in values)


def _runs(data: Path) -> dict[int, tuple[np.ndarray, np.ndarray]]:
    return {r: (np.genfromtxt(data / f"Ice_excitation{r}.csv", delimiter=",", names=True),
                np.genfromtxt(data / f"Ice_excitation{r}_motor.csv", delimiter=",", names=True))
            for r in RUNS}


def _column(table: np.ndarray, name: str) -> np.ndarray:
    return np.asarray(table[name.replace(" ", "_")], dtype=float)


def _friction(data: Path, reach: float) -> tuple[float, float, float]:
    """The motor's Coulomb friction, and what is lost between the transducers (at the
    upper one's side) and beyond the lower one (at the propeller's side, ``reach`` the
    gears' product), from the three runs' steady state (module notes)."""
    motor, between, beyond = [], [], []
    for sensors, drive in _runs(data).values():
        upper, lower = _column(sensors, "upper torque sensor"), _column(sensors, "lower torque sensor")
        motor.append(_column(drive, "motor real").mean() - upper.mean())
        between.append(upper.mean() - lower.mean() / reach)
        beyond.append(lower.mean() - LOAD_BELT * _column(drive, "propeller real").mean())
    return float(np.mean(motor)), float(np.mean(between)), float(np.mean(beyond))


def bench_plant(data: Path = DATA) -> Plant:
    """The lumped plant (module notes), its friction from the three runs' steady state."""
    bench = read_bench_data(data / "TestBenchData.m")
    inertia, stiff, damp = bench["inertias"], bench["StiffnessK"], bench["DampingC"]
    ratios = [1.0 / g for g in bench["GearRatios"]]  # the file's GearRatios: output/input speed
    lumped = [math.fsum(w * inertia[m - 1] for m, w in g.items()) for g in GROUPS]
    k = [_series([stiff[s - 1] for s in group]) for group in SPRINGS]
    c = [_series([damp[s - 1] for s in group]) for group in SPRINGS]
    gears = [math.prod(ratios[s - 1] for s in group) for group in SPRINGS]
    motor, between, beyond = _friction(data, math.prod(gears))
    ground = [0.0] * len(SPRINGS)
    ground[3], ground[6] = between, beyond
    return Plant(actuator=Actuator(lumped[0], 1.0, coulomb_friction=motor),
                 chain=Chain(lumped[1:], k, c, gear_ratios=gears, ground_coulomb=ground))


def bench_full_plant(data: Path = DATA) -> Plant:
    """The bench as ``TestBenchData.m`` describes it, unlumped: the drive motor and 21
    chain masses (bench mass m is DOF m − 1, bench shaft s is spring s), the friction of
    :func:`bench_plant` on bench masses 10 and 22."""
    bench = read_bench_data(data / "TestBenchData.m")
    inertia = bench["inertias"]
    ratios = [1.0 / g for g in bench["GearRatios"]][:len(inertia) - 1]
    motor, between, beyond = _friction(data, math.prod(ratios))
    ground = [0.0] * (len(inertia) - 1)
    ground[8], ground[-1] = between, beyond
    return Plant(actuator=Actuator(inertia[0], 1.0, coulomb_friction=motor),
                 chain=Chain(inertia[1:], bench["StiffnessK"], bench["DampingC"],
                             gear_ratios=ratios, ground_coulomb=ground))


def write_runs(out: Path, columns: dict[str, str], load: str | None, data: Path = DATA,
               prefix: str = "") -> None:
    """``{prefix}sensorsR.csv`` and ``{prefix}motorR.csv`` for the runs R into ``out``:
    the bench's ``columns`` under flexsense's names (encoders in radians), the drive's
    torque as the input and the load motor's as ``load`` (None: left out)."""
    out.mkdir(parents=True, exist_ok=True)
    for r, (sensors, drive) in _runs(data).items():
        cols = {"time": _column(sensors, "time")}
        cols.update({col: np.radians(_column(sensors, name)) if "encoder" in name
                     else _column(sensors, name) for name, col in columns.items()})
        write_table(out / f"{prefix}sensors{r}.csv", cols)
        motor = {"time": _column(drive, "time"), "torque": _column(drive, "motor real")}
        if load is not None:
            motor[load] = -LOAD_BELT * _column(drive, "propeller real")
        write_table(out / f"{prefix}motor{r}.csv", motor)


def write_bench(out: Path, data: Path = DATA) -> None:
    """``bench.toml`` (lumped by hand), ``bench_full.toml`` (unlumped) and the runs'
    ``sensorsR.csv`` / ``motorR.csv`` for the hand-lumped plant into ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    write_plant(out / "bench.toml", bench_plant(data))
    write_plant(out / "bench_full.toml", bench_full_plant(data))
    write_runs(out, {**ENCODERS, UPPER[0]: UPPER[1]}, "load_torque_7", data)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("out", type=Path)
    ap.add_argument("--data", type=Path, default=DATA)
    args = ap.parse_args()
    write_bench(args.out, args.data)
    print(f"wrote {args.out / 'bench.toml'}, {args.out / 'bench_full.toml'} and sensors/motor "
          f"files for runs {RUNS}")


if __name__ == "__main__":
    main()
