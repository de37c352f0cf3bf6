"""``flexsense estimate``: external torque (and the chain's motion) from a log."""

from __future__ import annotations

import argparse
import math
from typing import Any

import numpy as np

from ..dsp import every_row
from ..io import LogSource, load_plant, write_table_chunks
from ..observers.torque_model import DEFAULT_INTENSITY, INTENSITY_UNITS
from ..pipeline import EstimateOptions, EstimateTable, estimate_table
from ..pipeline.accuracy import unknown_truth
from ..pipeline.options import ESTIMATE_METHODS
from ..plant import DEFAULT_CURRENT_NOISE, ENCODER_COUNTS_PER_REV
from .common import (
    add_log_options,
    add_plot_option,
    argparse_type,
    as_usage,
    check_outputs,
    current_noise_option,
    delay_option,
    emit_json,
    intensity_option,
    intensity_range_option,
    load_plots,
    opened_log,
    positive_float,
    say,
    torque_model_option,
)


def configure(p: argparse.ArgumentParser) -> None:
    """The ``estimate`` command's arguments (its parser is made by :mod:`.main`)."""
    p.description = ("Estimate the reflected torque, the chain's motion and the external torque "
        "from motor current and encoder position only. By default the RTS smoother (zero lag, "
        "the most accurate); --causal alone gives the causal Kalman filter; --method paper runs "
        "the paper's chain (eq. 14 to eq. 49) zero phase, or with --causal its real-time "
        "observers.")
    p.add_argument("--plant", required=True, metavar="P", help="plant TOML file or preset name")
    p.add_argument("log", metavar="LOG.csv")
    add_estimate_options(p)
    add_log_options(p)
    add_plot_option(p, "tau_ext with its +-2 sigma band (kalman/smoother) and the log's truth")
    p.add_argument("--json", action="store_true", help="print a JSON summary on stdout")
    p.add_argument("--out", required=True, metavar="EST.csv")
    p.set_defaults(run=run)


def add_estimate_options(p: argparse.ArgumentParser, defaults: bool = True) -> None:
    """The estimator's options (shared with ``flexsense batch``, which passes
    ``defaults=False`` so that only the options given appear in the namespace)."""
    def d(value: Any) -> Any:
        return value if defaults else argparse.SUPPRESS

    p.add_argument("--method", choices=ESTIMATE_METHODS, default=d(None),
                   help="smoother (default, the most accurate): RTS smoother (zero lag); "
                   "kalman (the default with --causal): causal steady-state Kalman filter; "
                   "paper: the paper's chain (zero phase, or --causal)")
    p.add_argument("--ext-mass", type=int, default=d(None), metavar="MASS",
                   help="kalman/smoother: the mass carrying the external torque, 0 for the "
                   "motor (default the last; the motor for a plant without a chain)")
    p.add_argument("--encoder-resolution", type=positive_float("encoder-resolution"),
                   default=d(None), metavar="Q",
                   help="kalman/smoother: the encoder's quantum in SI units, rad or m "
                   f"(default: the log's smallest position step, reported in the summary; "
                   f"2 pi/{ENCODER_COUNTS_PER_REV} rad with a warning when it shows none)")
    p.add_argument("--current-noise", type=current_noise_option,
                   default=d(DEFAULT_CURRENT_NOISE), metavar="A|auto",
                   help="kalman/smoother: the current sensor's noise sigma [A] (default 0.001); "
                   "'auto': by the filter's likelihood from 0.001, adopted where it gains at "
                   "least 0.01 per sample (reported in the JSON's current_noise)")
    p.add_argument("--transducer-noise", type=positive_float("transducer-noise"), default=d(None),
                   metavar="N_M", help="kalman/smoother: the noise sigma of the log's "
                   "shaft_torque_i transducers [N m]; given, they are measurements (fused), "
                   "otherwise only compared with the estimate")
    p.add_argument("--torque-model", type=argparse_type("torque-model", torque_model_option),
                   default=d(None),
                   metavar="MODEL|auto",
                   help="kalman/smoother: model of the external torque: random-walk, "
                   "integrated-random-walk (the smoother's default), "
                   "double-integrated-random-walk (the causal filter's default: less lag), "
                   "harmonic:FREQ_RAD_S when its frequency is known, or 'auto': the first "
                   "three's most likely on the log (reported in the JSON's torque_model)")
    p.add_argument("--torque-intensity", type=intensity_option, default=d("auto"),
                   metavar="Q|auto|default", help="kalman/smoother: the intensity of the torque "
                   "model's driving white noise. 'auto' (the default): by maximum likelihood "
                   "of the filter's innovations on the log, kept only where it is at least "
                   "0.01 per sample more likely than the kind's default (reported in the "
                   "JSON's tuning); 'default': the kind's default, untuned (chosen for torques "
                   "of some 0.05 N m at 1-5 rad/s: "
                   + ", ".join(f"{kind} {value:g} {INTENSITY_UNITS[kind]}"
                               for kind, value in DEFAULT_INTENSITY.items())
                   + "; scale it with the square of the torques you expect); or a number")
    p.add_argument("--intensity-range", type=intensity_range_option, default=d(None),
                   metavar="LO:HI", help="kalman/smoother with --torque-intensity auto and one "
                   "torque model: search the intensity within LO..HI (its kind's unit) instead "
                   "of around the kind's default, and use the likelihood's optimum there (the "
                   "range's geometric centre where it lies at the rig's ceiling, which still "
                   "holds)")
    p.add_argument("--delay", type=delay_option, default=d(None), metavar="SECONDS|auto",
                   help="kalman/smoother: how much later the current (or torque) column was "
                   "logged than the encoder [s], undone before the estimate; 'auto' finds it "
                   "by the filter's likelihood within +-20 ms (reported in the JSON's delay)")
    p.add_argument("--causal", action="store_true", default=d(False),
                   help="a causal (real-time) estimate: the Kalman filter by default, the "
                   "paper's observers with --method paper")
    p.add_argument("--bandwidth", type=positive_float("bandwidth"), default=d(None), metavar="RAD_S",
                   help="differentiation bandwidth [rad/s] (default: the plant's g_ref)")
    p.add_argument("--current-timing", choices=("held", "sampled"), default=d(None),
                   help="how the log's current relates to its position samples: 'held' "
                   "(current k applied over [t_k, t_k+1)) or 'sampled' (measured at t_k) "
                   "(default: held, or sampled for a --join'ed or --resample'd current)")


def estimate_options(args: argparse.Namespace) -> EstimateOptions:
    with as_usage():
        return _estimate_options(args)


def _estimate_options(args: argparse.Namespace) -> EstimateOptions:
    return EstimateOptions(method=args.method or "", causal=args.causal, ext_mass=args.ext_mass,
                           torque_model=args.torque_model, torque_intensity=args.torque_intensity,
                           intensity_range=args.intensity_range,
                           delay=args.delay,
                           bandwidth=args.bandwidth, current_timing=args.current_timing,
                           encoder_resolution=args.encoder_resolution,
                           current_noise=args.current_noise,
                           transducer_noise=args.transducer_noise)


#: Most points of an estimate's plot: a longer log is plotted every m-th sample.
PLOT_POINTS = 200_000


def run(args: argparse.Namespace) -> int:
    check_outputs(args)
    options = estimate_options(args)
    plots = load_plots(args.plot)
    plant = load_plant(args.plant)
    with (opened_log(args, args.log, truth=True) as log,
          estimate_table(plant, log, options, plant_name=str(args.plant)) as table):
        write_table_chunks(args.out, table.names, table.blocks())
        if plots is not None:
            step = max(1, math.ceil(log.n_samples / PLOT_POINTS))
            cols = table.every(step)
            band = (cols["tau_ext_lo"], cols["tau_ext_hi"]) if "tau_ext_lo" in cols else None
            plots.plot_estimate(args.plot, cols["time"], cols["tau_ext"], band,
                                _truth_every(log, table, step),
                                f"{log.source}: {options.method} ({table.summary['variant']})")
        summary = {"out": args.out, **table.summary}
    for text in summary.get("warnings", ()):
        say(f"warning: {text}")
    if args.json:
        emit_json("estimate", summary)
        return 0
    msg = (f"wrote {args.out}: {summary['n_samples']} samples ({options.method}, "
           f"{summary['variant']})")
    if "nrmse" in summary:
        nr, nv = summary["nrmse"]["tau_ext"], summary["nrmse_varying"]["tau_ext"]
        msg += (f"; NRMSE of tau_ext against the log's truth: {nr:.4f}" if nr is not None else
                f"; RMS error of tau_ext (the truth is zero): {summary['rms_error']['tau_ext']:.3g} N m")
        if nv is not None:
            msg += f" ({nv:.4f} with the means removed)"
        if "band_coverage" in summary:
            msg += (f"; its ±2 sigma band holds the truth at "
                    f"{100 * summary['band_coverage']['tau_ext']:.1f} % of the samples")
    say(msg)
    for name, why in summary.get("skipped_checks", {}).items():
        say(f"note: {name} not checked: {why}")
    if args.method is None:
        say(f"note: method {options.method}, the default: "
            + ("the causal estimate --causal asks for; --method paper --causal for the "
               "paper's observers" if options.method == "kalman" else
               "the most accurate the log allows; --method kalman for a causal estimate, "
               "paper for the paper's chain"))
    for name in summary.get("unused_truth", ()):
        say(f"note: {name} not compared: an external torque's truth is true_tau_ext_i (i the "
            f"mass, 0 the motor); name it with --columns true_tau_ext_0={name}")
    if args.plot:
        say(f"wrote {args.plot}")
    return 0


def _truth_every(log: LogSource, table: EstimateTable, step: int) -> np.ndarray | None:
    """Every ``step``-th sample of the true external torque the estimate is compared with
    (for the plot)."""
    if not table.truth_names:
        return None
    return every_row(lambda a, b: unknown_truth(log[a:b], table.truth_names,
                                                table.load_names)[:, np.newaxis],
                     log.n_samples, step)[:, 0]
