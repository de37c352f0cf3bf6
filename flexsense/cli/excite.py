"""``flexsense excite``: design an excitation current for an identification experiment."""

from __future__ import annotations

import argparse
import math

import numpy as np

from ..errors import ConfigError, UsageError
from ..excitation import (
    broadband_excitation,
    flexible_content,
    optimal_excitation,
    rigid_excitation,
)
from ..io import load_plant, write_table
from .common import check_outputs, emit_json, positive_float, say

RIGID_METHODS = ("fourier", "notch", "ZV", "ZVD", "EI", "optimal")


def configure(p: argparse.ArgumentParser) -> None:
    """The ``excite`` command's arguments (its parser is made by :mod:`.main`)."""
    p.description = ("Design an excitation current: 'rigid' keeps its energy out "
                       "of the chain's resonance bands (experiment 2), 'actuator' is the "
                       "D-optimal design for J_m, B_m, F_c (experiment 1), 'broadband' excites "
                       "through the resonances (for identify chain --method model).")
    p.add_argument("--plant", required=True, metavar="P", help="plant TOML file or preset name")
    p.add_argument("--kind", required=True, choices=("rigid", "actuator", "broadband"))
    p.add_argument("--duration", required=True, type=positive_float("duration"), metavar="S")
    p.add_argument("--fs", required=True, type=positive_float("fs"), metavar="HZ")
    p.add_argument("--amplitude", required=True, type=positive_float("amplitude"), metavar="A_PEAK",
                   help="peak current [A]")
    p.add_argument("--i-max", type=float, default=None, metavar="A",
                   help="current limit [A] (default: the amplitude; the peak never exceeds it)")
    p.add_argument("--method", choices=RIGID_METHODS, default=None,
                   help="rigid kind: fourier (default), notch, ZV, ZVD, EI or optimal")
    p.add_argument("--speed-limit", type=positive_float("speed-limit"), default=None,
                   metavar="RAD_S", help="optimal designs: motor speed limit [rad/s]")
    p.add_argument("--position-limit", type=positive_float("position-limit"), default=None,
                   metavar="RAD", help="optimal designs: motor position limit [rad]")
    p.add_argument("--plot", metavar="PNG", help="write the current and its spectrum")
    p.add_argument("--json", action="store_true", help="print the design record as JSON")
    p.add_argument("--out", required=True, metavar="EXC.csv", help="time,current file to write")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    check_outputs(args)
    plant = load_plant(args.plant)
    i_max = args.amplitude if args.i_max is None else args.i_max
    if not i_max > 0:
        raise ConfigError(f"--i-max: must be > 0 A, found {args.i_max!r}")
    peak = min(args.amplitude, i_max)
    if args.method is not None and args.kind != "rigid":
        raise UsageError("--method applies to --kind rigid only")
    if args.kind == "actuator":
        x, design = optimal_excitation(plant, "actuator", args.duration, args.fs, peak,
                                       velocity_limit=args.speed_limit,
                                       position_limit=args.position_limit)
    elif args.kind == "broadband":
        x, design = broadband_excitation(plant, args.duration, args.fs, peak)
    elif (args.method or "fourier") == "optimal":
        x, design = optimal_excitation(plant, "chain", args.duration, args.fs, peak,
                                       velocity_limit=args.speed_limit,
                                       position_limit=args.position_limit)
    else:
        x, design = rigid_excitation(plant, args.duration, args.fs, peak,
                                     method=args.method or "fourier")
    time = np.arange(x.size) / args.fs
    body = design.to_dict()
    if plant.chain is not None and args.kind == "rigid":
        fc = flexible_content(plant, x, args.fs)
        body["flexible_content"] = {"to_rigid": fc.to_rigid, "to_quasi_static": fc.to_quasi_static}
    if args.plot:
        from .. import plots  # matplotlib is an optional extra: only --plot needs it

        plots.require_matplotlib()
    write_table(args.out, {"time": time, "current": x})
    if args.plot:
        plots.plot_excitation(args.plot, time, x, args.fs, [(b.low, b.high) for b in design.bands])
    if args.json:
        emit_json("excite", body)
    else:
        worst = max(design.resonance_energy_db.values(), default=-math.inf)
        say(f"wrote {args.out}: {design.kind} excitation ({design.method}), {x.size} samples, "
            f"peak {np.max(np.abs(x)):.4g} A, crest factor {design.crest_factor:.3g}"
            + (f", worst resonance-band energy {worst:.1f} dB" if design.bands else ""))
    return 0
