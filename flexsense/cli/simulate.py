"""``flexsense simulate``: make a log with ground truth from a plant and a signal."""

from __future__ import annotations

import argparse
import math
from dataclasses import replace
from pathlib import Path
from types import MappingProxyType

import numpy as np

from ..errors import ConfigError, UsageError
from ..excitation import chirp, multisine, prbs
from ..io import load_plant, log_from_simulation, read_signal, write_log
from ..io.sensors import sensor_targets
from ..plant import Measurement, PositionLoop, TorqueProfile, simulate
from ..plant.simulate import check_simulation_size
from .common import check_outputs, emit_json, positive_float, say, seed_option

SIGNALS = {"multisine": multisine, "chirp": chirp, "prbs": prbs}


def _torque(text: str) -> TorqueProfile:
    parts = text.split(":")
    if len(parts) != 4 or parts[1] not in ("sine", "step"):
        raise argparse.ArgumentTypeError(
            f"expected MASS:sine:AMP:FREQ_RAD_S or MASS:step:AMP:T_START, found {text!r}"
        )
    try:
        mass = int(parts[0])
        amp, par = float(parts[2]), float(parts[3])
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected an integer mass and numbers in {text!r}"
        ) from None
    try:
        return TorqueProfile(mass=mass, kind=parts[1], amplitude=amp, parameter=par)  # type: ignore[arg-type]
    except ConfigError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _band(text: str) -> tuple[float, float]:
    lo, sep, hi = text.partition(":")
    try:
        band = (float(lo), float(hi))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected LOW:HIGH in rad/s, found {text!r}") from None
    if not sep or not (0 <= band[0] < band[1] < math.inf):
        raise argparse.ArgumentTypeError(f"expected 0 <= LOW < HIGH in rad/s, found {text!r}")
    return band


def configure(p: argparse.ArgumentParser) -> None:
    """The ``simulate`` command's arguments (its parser is made by :mod:`.main`)."""
    p.description = ("Simulate the rig (exact zero-order hold) and write a CSV "
                       "log: time, current, position, and true_* ground-truth columns.")
    p.add_argument("--plant", required=True, metavar="P", help="plant TOML file or preset name")
    p.add_argument("--signal", required=True, metavar="multisine|chirp|prbs|FILE.csv",
                   help="built-in signal, or a time,current CSV (e.g. from 'flexsense excite')")
    p.add_argument("--duration", type=positive_float("duration"), metavar="S",
                   help="length [s] (built-in signals)")
    p.add_argument("--fs", type=positive_float("fs"), metavar="HZ", help="sampling rate [Hz]")
    p.add_argument("--amplitude", type=positive_float("amplitude"), default=0.5, metavar="A",
                   help="peak current of a built-in signal [A] (default 0.5)")
    p.add_argument("--band", type=_band, default=(1.0, 100.0), metavar="LOW:HIGH",
                   help="band of a built-in signal [rad/s] (default 1:100)")
    p.add_argument("--loop", choices=("open", "position"), default="open",
                   help="open-loop current, or a PD position loop on the motor that tracks the "
                   "signal's rigid-body trajectory (default open)")
    p.add_argument("--speed", type=float, default=0.0, metavar="RAD_S",
                   help="position loop: constant speed added to the reference, reached along a "
                   "2 s ramp (a rigid-mode run that never reverses the motor) (default 0)")
    p.add_argument("--ext-torque", type=_torque, action="append", default=[],
                   metavar="MASS:sine:AMP:FREQ_RAD_S|MASS:step:AMP:T_START",
                   help="external torque on a chain mass [N m]; repeatable")
    p.add_argument("--load-torque", type=_torque, action="append", default=[],
                   metavar="MASS:sine:AMP:FREQ_RAD_S|MASS:step:AMP:T_START",
                   help="a known load on a chain mass [N m], written as load_torque_MASS (an "
                   "input of the Kalman filter and smoother); repeatable")
    p.add_argument("--noise", choices=("none", "default"), default="default",
                   help="'default': 16384 counts/rev encoder and 1 mA current noise; "
                   "'none': exact data (default: default)")
    p.add_argument("--seed", type=seed_option, default=0, help="seed of the noise (default 0)")
    p.add_argument("--sensors", type=lambda text: [w.strip() for w in text.split(",") if w.strip()],
                   default=[], metavar="shaft_torque_1,position_3,...",
                   help="extra measured columns to write: shaft_torque_i (an ideal torque "
                   "transducer on spring i), position_i (an encoder on chain mass i, the "
                   "motor's quantum)")
    p.add_argument("--json", action="store_true", help="print a JSON summary on stdout")
    p.add_argument("--out", required=True, metavar="LOG.csv", help="log to write")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    check_outputs(args)
    plant = load_plant(args.plant)
    if args.signal in SIGNALS:
        if args.duration is None or args.fs is None:
            raise UsageError(f"--signal {args.signal}: --duration and --fs are required")
        check_simulation_size(plant, args.duration * args.fs)  # before the signal is built
        current = SIGNALS[args.signal](args.duration, args.fs, args.amplitude, args.band)
        fs = args.fs
    else:
        if not Path(args.signal).is_file():
            raise ConfigError(
                f"--signal: expected multisine, chirp, prbs or an existing CSV file, found "
                f"{args.signal!r}"
            )
        time, current = read_signal(args.signal)
        fs = (time.size - 1) / (time[-1] - time[0])
        if args.fs is not None and abs(args.fs - fs) > 1e-6 * fs:
            raise ConfigError(
                f"--fs: {args.signal} is sampled at {fs:.6g} Hz, found --fs {args.fs:g}; "
                "drop --fs or resample the signal"
            )
        if args.duration is not None:
            raise UsageError(f"--duration: the length comes from {args.signal}; drop --duration")
    for option, profiles in (("--ext-torque", args.ext_torque), ("--load-torque", args.load_torque)):
        for prof in profiles:
            if prof.mass > plant.n_masses:
                raise ConfigError(
                    f"{option}: mass {prof.mass} does not exist; the plant has "
                    f"{plant.n_masses} chain mass(es)"
                )
    sensor_targets(args.sensors, plant.n_masses, "--sensors")  # before the work is done
    if args.speed and args.loop != "position":
        raise UsageError("--speed needs --loop position")
    loop = PositionLoop.for_plant(plant, velocity_bias=args.speed) if args.loop == "position" else None
    meas = Measurement.exact() if args.noise == "none" else Measurement()
    result = simulate(plant, current, fs, external=tuple(args.ext_torque + args.load_torque),
                      loop=loop, measurement=meas, seed=args.seed)
    log = log_from_simulation(result, source=args.out, sensors=args.sensors,
                              encoder_resolution=meas.encoder_resolution)
    loads: dict[str, np.ndarray] = {}
    for prof in args.load_torque:  # the known part only, held like every external torque
        name = f"load_torque_{prof.mass}"
        loads[name] = loads.get(name, 0.0) + prof.evaluate(result.time)
    if loads:
        log = replace(log, sensors=MappingProxyType({**log.sensors, **loads}),
                      columns=log.columns + tuple(nm for nm in loads if nm not in log.columns))
    write_log(args.out, log)
    summary = {"out": args.out, "n_samples": int(result.time.size), "fs": float(fs),
               "duration": float(result.time[-1]), "loop": args.loop, "noise": args.noise,
               "seed": args.seed, "n_masses": plant.n_masses}
    if args.json:
        emit_json("simulate", summary)
    else:
        say(f"wrote {args.out}: {result.time.size} samples at {fs:g} Hz "
            f"({args.loop} loop, noise {args.noise})")
    return 0
