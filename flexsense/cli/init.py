"""``flexsense init``: a starting plant file from a log and the actuator alone — the
chain's masses, springs and dampers read off the motor's measured frequency response
(:func:`flexsense.ident.structure.initial_plant`), with comments saying where each value
came from."""

from __future__ import annotations

import argparse
import dataclasses
from typing import Any

from ..ident.structure import MAX_MASSES, Structure, initial_plant
from ..io import atomic_write_text, load_plant, windowed
from ..io.plantfile import plant_to_toml
from ..pipeline.inputs import plant_for_input
from ..plant.parameters import require_chain
from ..records import Finding
from .common import (
    add_log_options,
    add_window_option,
    check_outputs,
    emit_json,
    read_log_of,
    say,
)

#: The log's J_m further than this share from the actuator's is warned of.
MOTOR_INERTIA_TOLERANCE = 0.10


#: The most masses ``init`` takes.
MOST_MASSES = 12


def _count(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, found {text!r}") from None
    if not 2 <= value <= MOST_MASSES:
        raise argparse.ArgumentTypeError(f"expected 2 (the motor and one mass) to "
                                         f"{MOST_MASSES}, found {value}")
    return value


def _masses(text: str) -> int | None:
    return None if text == "auto" else _count(text)


def configure(p: argparse.ArgumentParser) -> None:
    """The ``init`` command's arguments (its parser is made by :mod:`.main`)."""
    p.description = ("A starting plant file from a broadband log and the identified actuator: "
                     "the motor's frequency response is fitted by rational models of 1, 2, … "
                     "springs; the simplest one the information criterion (BIC) supports gives "
                     "the chain's resonances and anti-resonances, the chain with exactly those "
                     "frequencies and the actuator's inertia gives the masses and springs, and "
                     "every inertia, spring and damper is then fitted to the response. The "
                     "file's comments say where each value came from; it starts `identify "
                     "chain`. Exit 4 when the log resolves no chain (or fewer masses than "
                     "--masses asks for).")
    p.add_argument("log", metavar="LOG.csv")
    p.add_argument("--plant", required=True, metavar="ACTUATOR.toml",
                   help="the identified actuator (identify actuator --out); a chain in it "
                   "is ignored")
    p.add_argument("--masses", type=_masses, default=None, metavar="N|auto",
                   help="the chain's masses, the motor included (default auto: the simplest "
                   "the log supports, up to --max-masses)")
    p.add_argument("--max-masses", type=_count, default=MAX_MASSES, metavar="N",
                   help="the most masses tried with --masses auto (default %(default)s)")
    add_window_option(p, "use")
    add_log_options(p)
    p.add_argument("--out", required=True, metavar="PLANT.toml", help="the plant to write")
    p.add_argument("--json", action="store_true", help="print the result as JSON on stdout")
    p.set_defaults(run=run)


def _header(found: Structure, log: str, actuator: str) -> str:
    lines = [f"# written by `flexsense init` from {log} and the actuator of {actuator}:"]
    lines += [f"# - {note}" for note in found.notes]
    lines.append("# free modes [rad/s]: " + ", ".join(f"{w:.6g}" for w in found.modes_free)
                 + "; with the motor clamped: "
                 + ", ".join(f"{w:.6g}" for w in found.modes_clamped))
    lines.append("# a start: identify chain --plant THIS LOG refines it; the inertias are read off")
    lines.append("# the response too: --per-spring --free inertias,stiffness,damping fits them all")
    return "\n".join(lines) + "\n\n"


def _doc(found: Structure) -> dict[str, Any]:
    chain = require_chain(found.plant, "init's result")
    return {"n_masses": found.plant.n_masses, "inertias": list(chain.inertias),
            "stiffness": list(chain.stiffness), "damping": list(chain.damping),
            "resonances": list(found.resonances), "anti_resonances": list(found.anti_resonances),
            "rational_bic": {str(n): b for n, b in found.rational.items()},
            "motor_inertia_ratio": found.motor_inertia_ratio,
            "fit": None if found.fit is None else {
                "status": found.fit.status, "magnitude_error": found.fit.magnitude_error,
                "n_bins": found.fit.n_bins, "band": list(found.fit.band)},
            "modes_free": list(found.modes_free), "modes_clamped": list(found.modes_clamped),
            "notes": list(found.notes)}


def run(args: argparse.Namespace) -> int:
    check_outputs(args)
    given = load_plant(args.plant)
    log = windowed(read_log_of(args, args.log), args.window)
    found = initial_plant(plant_for_input(dataclasses.replace(given, chain=None), log), log,
                          masses=args.masses, max_masses=args.max_masses)
    plant = dataclasses.replace(found.plant, actuator=given.actuator)
    atomic_write_text(args.out, _header(found, args.log, str(args.plant)) + plant_to_toml(plant))
    warnings = []
    if abs(found.motor_inertia_ratio - 1.0) > MOTOR_INERTIA_TOLERANCE:
        warnings.append(Finding("motor_inertia", f"the log's motor inertia (its response far "
                                f"above the modes) is {found.motor_inertia_ratio:.3g}x the "
                                f"actuator's: check the actuator file, the torque constant or "
                                f"the log's units"))
    if found.fit is None or not found.fit.is_usable:
        warnings.append(Finding("response_fit", "the chain's fit to the response did not "
                                "converge; the inverse problem's chain is written (a rougher "
                                "start)"))
    for w in warnings:
        say(f"warning: {w}")
    if args.json:
        emit_json("init", {**_doc(found), "warnings": warnings})
        return 0
    chain = require_chain(plant, "init's result")
    print(f"{args.log}: {plant.n_masses} masses")
    print("  inertias    " + ", ".join(f"{j:.6g}" for j in chain.inertias) + " kg m^2")
    print("  stiffness   " + ", ".join(f"{k:.6g}" for k in chain.stiffness) + " N m/rad")
    print("  damping     " + ", ".join(f"{c:.6g}" for c in chain.damping) + " N m s/rad")
    print("  modes       " + ", ".join(f"{w:.6g}" for w in found.modes_free) + " rad/s")
    say(f"wrote {args.out}")
    return 0
