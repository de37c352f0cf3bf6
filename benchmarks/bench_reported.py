"""The cases issue 28 reported, rerun as a user would run them (its "Show it works": each
right within 15 %, or exit 4, or a warning naming its cause).

Real rigs (skipped with the reason when ``../shared/data`` is absent):

- EMPS (``emps/``): ``identify actuator`` on the plain run (any warning at all?), on the
  plain and the pulses runs together, with ``--friction asymmetric`` and with
  ``--no-coulomb``, each against the published IDIM-LS values of the data's README;
- the Aalto thruster bench (``aalto/``, through ``examples/aalto_bench.py``): the soft
  shaft's model fit (4 s of run 1, ``--free stiffness_3,damping_3``, the two sensors beside
  it) started at k = 1, at the plant's 30.13 and at 900 N·m/rad: k, its standard error,
  and what was said, against the upper transducer's own regression on the same samples.

Simulated (flexsense's own simulator, as the reports were made):

- a 60 s rigid-mode log of Table I's 4-mass chain in open loop, ``identify chain --method
  model --free stiffness`` with its true plant (the report: refused for "8 effective
  samples");
- ``estimate`` with the true plant on an interaction log (a sine torque on the last mass;
  the report: ``plant_agreement: 91 % off``);
- Table I's motor with a 4096-count encoder and 3 mA of current noise, 8 seeds: how often
  the 95 % interval of J holds the truth (the report: 0 of 8).

The three-disk rig and the other servo logs of the report are not in ``../shared/data``
and are not rerun. The checks the report found absent (``plant_agreement`` on a log
without a motor encoder, whiteness in both directions, advice that names options the
command has) are features with tests of their own (``tests/test_verdicts.py``,
``tests/test_kalman.py``).

Run: ``python benchmarks/bench_reported.py`` (≈ 25 s).
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import json
import math
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
import scipy.io

from flexsense import (
    Measurement,
    TorqueProfile,
    identify_actuator,
    log_from_simulation,
    multisine,
    preset,
    rigid_excitation,
    simulate,
    write_log,
    write_plant,
)
from flexsense.cli.main import main as flexsense_main
from flexsense.io import load_plant

HERE = Path(__file__).resolve().parent
SHARED = HERE.parents[1] / "shared" / "data"
sys.path.insert(0, str(HERE.parent / "examples"))
sys.path.insert(0, str(HERE))

from aalto_bench import write_bench  # noqa: E402
from bench_verdicts import _said  # noqa: E402

#: The published IDIM-LS values of the EMPS README (symmetric, and per direction).
EMPS = {"inertia": 95.1089, "viscous_friction": 203.5034, "coulomb_friction": 20.3935}
EMPS_ASYMMETRIC = {"inertia": 95.1540, "viscous_friction": (166.7061, 240.4236),
                   "coulomb_friction": (20.1440, 20.6277)}
BOUND = 0.15


def cli(*argv: object) -> tuple[int, dict[str, Any] | None, list[str]]:
    """``flexsense ARGV --json`` in-process: exit code, document, checks said."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = flexsense_main([str(a) for a in argv] + ["--json"])
    doc = json.loads(out.getvalue()) if code == 0 and out.getvalue().strip() else None
    return code, doc, _said(code, doc, err.getvalue())


def verdict(code: int, said: list[str], errors: list[float]) -> str:
    if code == 4:
        return "refused"
    if said:
        return "named"
    return "right" if all(abs(e) <= BOUND for e in errors) else "WRONG, SILENT"


def show(name: str, code: int, said: list[str], figures: str, errors: list[float]) -> None:
    print(f"{name:58s} exit {code}  {figures:44s} said: {', '.join(said) or '-':22s} "
          f"-> {verdict(code, said, errors)}")


def _values(doc: dict[str, Any], name: str) -> list[float]:
    v = doc["parameters"][name]
    return [v["positive"], v["negative"]] if isinstance(v, dict) else [v]


def emps(folder: Path) -> None:
    if not (SHARED / "emps" / "DATA_EMPS.mat").exists():
        print(f"EMPS: skipped, no data at {SHARED / 'emps'}")
        return
    logs = {}
    for stem, name in (("DATA_EMPS", "plain"), ("DATA_EMPS_PULSES", "pulses")):
        d = scipy.io.loadmat(SHARED / "emps" / f"{stem}.mat")
        logs[name] = folder / f"{name}.csv"
        np.savetxt(logs[name], np.column_stack([d[k].ravel() for k in ("t", "vir", "qm")]),
                   delimiter=",", header="t,vir,qm", comments="", fmt="%.17g")
        gtau = float(d["gtau"].ravel()[0])
    plant = folder / "emps.toml"
    plant.write_text(f"[actuator]\ninertia = 90.0\ntorque_constant = {gtau!r}\n")
    cols = ("--columns", "time=t,current=vir,position=qm", "--current-timing", "sampled")
    runs = (("EMPS plain run", (logs["plain"],), (), EMPS),
            ("EMPS plain and pulses runs together", (logs["plain"], logs["pulses"]), (), EMPS),
            ("EMPS --friction asymmetric", (logs["plain"],), ("--friction", "asymmetric"),
             EMPS_ASYMMETRIC),
            ("EMPS --no-coulomb (B_m is then not the published one)", (logs["plain"],),
             ("--no-coulomb",), {"inertia": EMPS["inertia"]}))
    for name, files, extra, truth in runs:
        code, doc, said = cli("identify", "actuator", "--plant", plant, *files, *cols, *extra)
        errors, parts = [], []
        for key, ref in truth.items():
            refs = list(ref) if isinstance(ref, tuple) else [ref]
            got = _values(doc, key) if doc else [math.nan] * len(refs)
            errors += [g / r - 1 for g, r in zip(got, refs)]
            parts.append(f"{key[:4]} " + "/".join(f"{g / r - 1:+.2%}" for g, r in zip(got, refs)))
        show(name, code, said, "; ".join(parts), errors)


def aalto(folder: Path) -> None:
    if not (SHARED / "aalto" / "TestBenchData.m").exists():
        print(f"Aalto: skipped, no data at {SHARED / 'aalto'}")
        return
    write_bench(folder, SHARED / "aalto")
    whole = np.loadtxt(folder / "sensors1.csv", delimiter=",", skiprows=1, max_rows=4000)
    header = (folder / "sensors1.csv").read_text().splitlines()[0].split(",")
    head = folder / "sensors1-4s.csv"
    np.savetxt(head, whole, delimiter=",", header=",".join(header), comments="", fmt="%.17g")
    col = {c: whole[:, header.index(c)] for c in ("position_2", "position_3", "shaft_torque_4")}
    twist = col["position_2"] - col["position_3"]
    k_ref = float(np.linalg.lstsq(np.column_stack([twist, np.ones_like(twist)]),
                                  col["shaft_torque_4"], rcond=None)[0][0])
    base = load_plant(folder / "bench.toml")
    for start in (1.0, None, 900.0):
        plant = folder / f"start-{start}.toml"
        stiffness = list(base.chain.stiffness)
        stiffness[2] = stiffness[2] if start is None else start
        write_plant(plant, dataclasses.replace(base, chain=dataclasses.replace(
            base.chain, stiffness=tuple(stiffness))))
        code, doc, said = cli("identify", "chain", "--plant", plant, head, "--join",
                              folder / "motor1.csv", "--method", "model", "--free",
                              "stiffness_3,damping_3", "--outputs", "position_3,shaft_torque_4")
        k = doc["parameters"]["stiffness"][2] if doc else math.nan
        se = doc["stderr"]["stiffness"][2] if doc else math.nan
        label = "the plant's 30.13" if start is None else f"{start:g}"
        show(f"Aalto soft shaft, k started at {label}", code, said,
             f"k {k:.2f} ± {1.96 * se:.2f} (transducer {k_ref:.2f}: {k / k_ref - 1:+.1%})",
             [k / k_ref - 1])


def rigid_mode(folder: Path) -> None:
    plant = preset("table1")
    u, _ = rigid_excitation(plant, 60.0, 1000.0, 0.4)
    log = folder / "rigid.csv"
    write_log(log, log_from_simulation(simulate(plant, u, 1000.0, seed=3)))
    code, doc, said = cli("identify", "chain", "--plant", "table1", log, "--method", "model",
                          "--free", "stiffness")
    k = np.asarray(doc["parameters"]["stiffness"]) if doc else np.full(3, math.nan)
    errors = list(k / np.asarray(plant.chain.stiffness) - 1)
    show("60 s rigid mode, open loop, Table I's true plant", code, said,
         "k " + "/".join(f"{e:+.1%}" for e in errors), errors)


def interaction(folder: Path) -> None:
    plant = preset("table1")
    u = multisine(10.0, 1000.0, 0.3, (1.0, 300.0))
    ext = [TorqueProfile(3, "sine", 0.01, 4.0)]
    log = folder / "interaction.csv"
    write_log(log, log_from_simulation(simulate(plant, u, 1000.0, seed=4, external=ext)))
    code, doc, said = cli("estimate", "--plant", "table1", log, "--method", "smoother",
                          "--out", folder / "interaction.est.csv")
    nrmse = doc["nrmse"]["tau_ext"] if doc else math.nan
    agree = doc.get("plant_agreement") if doc else None
    shown = "null" if agree is None else f"{agree:.3f}"
    show("estimate, true plant, sine torque on the last mass", code, said,
         f"tau_ext NRMSE {nrmse:.3f}, plant_agreement {shown}", [nrmse])


def coarse_encoder() -> None:
    plant = preset("table1-actuator")
    truth = plant.actuator.inertia
    u = multisine(10.0, 1000.0, 0.3, (1.0, 300.0))
    held, errors = 0, []
    for seed in range(8):
        run = simulate(plant, u, 1000.0, seed=seed, measurement=Measurement(
            encoder_resolution=2 * math.pi / 4096, current_noise=3e-3))
        got = identify_actuator(plant, log_from_simulation(run))
        j, se = got.parameters["inertia"], got.stderr["inertia"]
        held += abs(j - truth) <= 1.96 * se
        errors.append(j / truth - 1)
    print(f"{'Table I motor, 4096 counts, 3 mA, 8 seeds: J interval holds':58s} "
          f"{held} of 8; J error {min(errors):+.3%} to {max(errors):+.3%}")


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        emps(folder)
        aalto(folder)
        rigid_mode(folder)
        interaction(folder)
    coarse_encoder()


if __name__ == "__main__":
    main()
