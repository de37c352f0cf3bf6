"""``flexsense validate``: check a log or a plant file against the contract and describe it.

A path ending in ``.toml``, or a preset name, is read as a plant file; anything else as a
log.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from ..errors import ConfigError
from ..io import load_plant, sampling_report
from ..io.log import SENSOR_COLUMN
from ..plant import PRESETS, Directional, Plant, modes
from ..records import Finding
from .common import add_log_options, describe_preparation, emit_json, read_log_of


def configure(p: argparse.ArgumentParser) -> None:
    """The ``validate`` command's arguments (its parser is made by :mod:`.main`)."""
    p.description = ("Check a CSV log against the log contract and print its sampling rate, "
                     "duration, columns and jitter, or a plant file (.toml, or a preset "
                     "name) against the plant schema and print its parameters and "
                     "resonances; exit 3 on a problem.")
    p.add_argument("file", metavar="LOG.csv|PLANT.toml")
    add_log_options(p)
    p.add_argument("--json", action="store_true", help="print the report as JSON on stdout")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    if Path(args.file).suffix.lower() == ".toml" or args.file in PRESETS:
        return _plant(args)
    return _log(args)


def _plant(args: argparse.Namespace) -> int:
    plant = load_plant(args.file)
    body = _plant_doc(args.file, plant)
    if args.json:
        emit_json("validate", body)
        return 0
    a = plant.actuator
    print(f"{args.file}: ok (plant)")
    print(f"  actuator    J_m {a.inertia:.6g} kg m^2, k_t {a.torque_constant:.6g} N m/A, "
          f"B_m {_friction(a.viscous_friction, a.viscous_directions)} N m s/rad, "
          f"F_c {_friction(a.coulomb_friction, a.coulomb_directions)} N m, "
          f"offset {a.offset:.6g} N m")
    if plant.chain is None:
        print("  chain       none (the actuator alone: a rigid axis)")
    else:
        c = plant.chain
        print(f"  chain       {c.n} mass(es), inertias {_list(c.inertias)} kg m^2")
        print(f"  stiffness   {_list(c.stiffness)} N m/rad")
        print(f"  damping     {_list(c.damping)} N m s/rad")
        if any(c.ground_damping):
            print(f"  to frame    {_list(c.ground_damping)} N m s/rad (ground_damping)")
        if c.has_ground_coulomb:
            print(f"  to frame    {_list(c.ground_coulomb)} N m (ground_coulomb)")
        if c.is_geared:
            print(f"  gears       {_list(c.gear_ratios)} (speed of mass i-1 / mass i)")
        print(f"  resonances  free {_list(body['resonances']['free'])} rad/s, "
              f"clamped {_list(body['resonances']['clamped'])} rad/s")
    print(f"  observer    g_dist {plant.observer.g_dist:g} rad/s, "
          f"g_ref {plant.observer.g_ref:g} rad/s")
    return 0


def _plant_doc(name: str, plant: Plant) -> dict[str, Any]:
    a = plant.actuator
    doc: dict[str, Any] = {
        "file": name, "kind_of_file": "plant", "ok": True,
        "actuator": {"inertia": a.inertia, "torque_constant": a.torque_constant,
                     "viscous_friction": _plain(a.viscous_friction, a.viscous_directions),
                     "coulomb_friction": _plain(a.coulomb_friction, a.coulomb_directions),
                     "offset": a.offset},
        "chain": None,
        "observer": {"g_dist": plant.observer.g_dist, "g_ref": plant.observer.g_ref},
    }
    if plant.chain is not None:
        c = plant.chain
        doc["chain"] = {"inertias": list(c.inertias), "stiffness": list(c.stiffness),
                        "damping": list(c.damping), "ground_damping": list(c.ground_damping),
                        "ground_coulomb": list(c.ground_coulomb),
                        "gear_ratios": list(c.gear_ratios),
                        "uniform": c.is_uniform}
        try:
            doc["resonances"] = {b: [float(w) for w in modes(plant, boundary=b).omega]
                                 for b in ("free", "clamped")}
        except ConfigError as exc:  # modes a double cannot resolve
            raise ConfigError(f"{name}: {exc}") from None
    return doc


def _friction(mean: float, directions: Directional | None) -> str:
    if directions is None:
        return f"{mean:.6g}"
    return f"positive {directions.positive:.6g} / negative {directions.negative:.6g}"


def _plain(mean: float, directions: Directional | None) -> float | dict[str, float]:
    """A friction in the JSON: a number, or per direction as identify writes it."""
    return mean if directions is None else directions.to_dict()


def _list(values: Any) -> str:
    return ", ".join(f"{v:.4g}" for v in values)


def _log(args: argparse.Namespace) -> int:
    log = read_log_of(args, args.file)
    rep = sampling_report(log.time, source=log.source)
    canon = {"time", "current", "torque", "position", "velocity"}
    mapped = set((args.columns or {}).values())
    truth = [c for c in log.columns if c.startswith("true_")]
    ignored = [c for c in log.columns if c not in canon | mapped
               and not c.startswith("true_") and not SENSOR_COLUMN.match(c)]
    notes: list[Finding] = []
    if log.input == "torque":
        notes.append(Finding(
            "input",
            "a torque column: the motor torque is the input (k_t is not used)"))
    if not log.has_motor_encoder:
        notes.append(Finding(
            "encoders",
            "no motor encoder: the Kalman filter, the smoother and identify chain "
            "--method model use the chain's encoders; the motor-side methods refuse "
            "the log"))
    elif log.velocity is None:
        notes.append(Finding(
            "velocity",
            "no velocity column: estimators derive velocity from position"))
    if log.sensors:
        notes.append(Finding("sensors", f"sensors: {', '.join(log.sensors)}"))
    if ignored:
        notes.append(Finding("columns", f"ignored columns: {', '.join(ignored)}"))
    body = {"file": args.file, "n_samples": rep.n_samples, "fs": rep.fs,
            "duration": rep.duration, "jitter_percent": 100 * rep.jitter,
            "worst_jitter_row": rep.worst_row, "columns": list(log.columns),
            "velocity": log.velocity is not None, "truth_columns": truth,
            "motor_input": log.input, "motor_encoder": log.has_motor_encoder,
            "sensors": list(log.sensors),
            "ignored_columns": ignored, "notes": notes, "ok": True}
    if log.preparation:
        body["input"] = dict(log.preparation)
    if args.json:
        emit_json("validate", body)
    else:
        print(f"{args.file}: ok")
        print(f"  samples     {rep.n_samples}")
        print(f"  sampling    {rep.fs:.6g} Hz (duration {rep.duration:.6g} s)")
        print(f"  jitter      {100 * rep.jitter:.3g} % (worst at row {rep.worst_row})")
        print(f"  columns     {', '.join(log.columns)}")
        print(f"  truth       {', '.join(truth) if truth else 'none'}")
        for note in notes:
            print(f"  note        {note.message}")
        for step, what in log.preparation.items():
            print(f"  {step:11s} {describe_preparation(step, what)}")
    return 0

