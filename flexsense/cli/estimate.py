"""``flexsense estimate``: external torque (and the chain's motion) from a log."""

from __future__ import annotations

import argparse
import re

import numpy as np

from ..errors import ConfigError, DataError
from ..io import Log, load_plant, read_log, write_table
from ..observers import (
    PaperEstimator,
    SteadyStateKalman,
    TorqueModel,
    comparison_window,
    estimate_errors,
    friction_sign,
    kalman_design,
    paper_offline,
    rts_smoother,
)
from ..plant import Plant, output_matrix
from .common import add_log_options, emit_json, positive_float, say

_TRUE_INDEXED = re.compile(r"^true_(theta|omega|tau_ext)_(\d+)$")


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "estimate", help="estimate the external torque from current and encoder",
        description="Estimate the reflected torque, the chain's motion and the external torque "
        "from motor current and encoder position only. --method paper runs the paper's chain "
        "(eqs. 14-49) zero phase over the whole log; add --causal for the real-time observers.")
    p.add_argument("--plant", required=True, metavar="P", help="plant TOML file or preset name")
    p.add_argument("log", metavar="LOG.csv")
    p.add_argument("--method", choices=("paper", "kalman", "smoother"), default="paper",
                   help="paper: the paper's chain (zero phase, or --causal); kalman: causal "
                   "steady-state Kalman filter; smoother: RTS smoother (zero lag)")
    p.add_argument("--ext-mass", type=int, default=None, metavar="MASS",
                   help="kalman/smoother: the mass carrying the external torque (default the last)")
    p.add_argument("--torque-model", type=_torque_model, default=("integrated-random-walk", 0.0),
                   metavar="random-walk|integrated-random-walk|harmonic:FREQ_RAD_S",
                   help="kalman/smoother: model of the external torque (default "
                   "integrated-random-walk; harmonic:FREQ when its frequency is known)")
    p.add_argument("--torque-intensity", type=positive_float("torque-intensity"), default=None,
                   metavar="Q", help="kalman/smoother: intensity of the torque model's noise")
    p.add_argument("--causal", action="store_true",
                   help="run the causal (real-time) observers instead of the zero-phase variant")
    p.add_argument("--bandwidth", type=positive_float("bandwidth"), default=None, metavar="RAD_S",
                   help="differentiation bandwidth [rad/s] (default: the plant's g_ref)")
    p.add_argument("--current-timing", choices=("held", "sampled"), default="held",
                   help="zero-phase variant: 'held' (current k applied over [t_k, t_k+1)) or "
                   "'sampled' (measured at t_k with the position) (default held)")
    add_log_options(p)
    p.add_argument("--json", action="store_true", help="print a JSON summary on stdout")
    p.add_argument("--out", required=True, metavar="EST.csv")
    p.set_defaults(run=run)


def _torque_model(text: str) -> tuple[str, float]:
    kind, sep, freq = text.partition(":")
    if kind in ("random-walk", "integrated-random-walk") and not sep:
        return kind, 0.0
    if kind == "harmonic" and sep:
        try:
            w = float(freq)
        except ValueError:
            w = -1.0
        if w > 0:
            return kind, w
    raise argparse.ArgumentTypeError(
        f"expected random-walk, integrated-random-walk or harmonic:FREQ_RAD_S, found {text!r}")


def check_truth_matches(log: Log, plant: Plant) -> None:
    """A log's ``true_*_i`` columns must belong to a chain of the plant's length."""
    n = plant.n_masses
    masses = {int(m.group(2)) for c in log.columns if (m := _TRUE_INDEXED.match(c))}
    thetas = {int(m.group(2)) for c in log.columns
              if (m := _TRUE_INDEXED.match(c)) and m.group(1) == "theta"}
    if (masses and max(masses) > n) or (thetas and thetas != set(range(1, n + 1))):
        found = max(masses | thetas)
        raise DataError(
            f"{log.source}: the log's true_* columns describe a chain of {found} mass(es), "
            f"the plant has {n}; use the plant the log was made with"
        )


def run(args: argparse.Namespace) -> int:
    plant = load_plant(args.plant)
    if plant.chain is None:
        raise ConfigError(f"{args.plant}: the paper's estimator needs a [chain] in the plant")
    log = read_log(args.log, columns=args.columns, units=args.units, truth=True)
    check_truth_matches(log, plant)
    dt = log.dt
    bw = plant.observer.g_ref if args.bandwidth is None else args.bandwidth
    if args.method == "paper":
        if args.causal:
            est = PaperEstimator(plant, dt, chain_bandwidth=bw).run(log.current, log.position,
                                                                     log.velocity)
        else:
            est = paper_offline(plant, log.current, log.position, dt, bandwidth=bw,
                                current_timing=args.current_timing)
        cols = {"time": log.time, "disturbance": est.disturbance, "tau_ref": est.tau_ref}
        for i in range(est.theta.shape[1]):
            cols[f"theta_{i + 1}"] = est.theta[:, i]
        tau_ext, tau_ref = est.tau_ext, est.tau_ref
        cols["tau_ext"] = tau_ext
        variant = "causal" if args.causal else "zero-phase"
    else:
        masses = () if args.ext_mass is None else (args.ext_mass,)
        kind, freq = args.torque_model
        design = kalman_design(plant, dt, TorqueModel(masses=masses, kind=kind, frequency=freq,
                                                      intensity=args.torque_intensity))
        # friction sign from the encoder: zero phase for the smoother, causal for the filter
        causal = args.method == "kalman"
        sign = friction_sign(log.position, dt, bw, causal)
        if causal:
            kest = SteadyStateKalman(plant, design).run(log.current, log.position, sign)
        else:
            kest = rts_smoother(plant, design, log.current, log.position, sign)
        plant_states = kest.states[:, : 2 * plant.n_dof]
        tau_ref = plant_states @ output_matrix(plant)[2]
        cols = {"time": log.time, "tau_ref": tau_ref}
        for i in range(kest.theta.shape[1]):
            cols[f"theta_{i + 1}"] = kest.theta[:, i]
        tau_ext = kest.tau_ext[:, 0]
        cols["tau_ext"] = tau_ext
        cols["tau_ext_lo"] = tau_ext - 2 * kest.tau_ext_std[0]
        cols["tau_ext_hi"] = tau_ext + 2 * kest.tau_ext_std[0]
        variant = "causal" if args.method == "kalman" else "zero-lag"
    write_table(args.out, cols)
    summary: dict = {"out": args.out, "method": args.method, "variant": variant,
                     "n_samples": log.n_samples, "fs": log.fs, "bandwidth": bw}
    ext_truth = [v for k, v in sorted(log.truth.items()) if k.startswith("true_tau_ext_")]
    if ext_truth:
        win = comparison_window(log.n_samples, dt, bw)
        total = np.sum(ext_truth, axis=0)
        e_ext = estimate_errors(tau_ext[win], total[win])
        summary["nrmse"] = {"tau_ext": e_ext["nrmse"]}
        summary["rms_error"] = {"tau_ext": e_ext["rms_error"]}
        if "true_tau_ref" in log.truth:
            e_ref = estimate_errors(tau_ref[win], log.truth["true_tau_ref"][win])
            summary["nrmse"]["tau_ref"] = e_ref["nrmse"]
            summary["rms_error"]["tau_ref"] = e_ref["rms_error"]
        summary["nrmse_window_s"] = [float(log.time[win.start]), float(log.time[win.stop - 1])]
    if args.json:
        emit_json("estimate", summary)
    else:
        msg = f"wrote {args.out}: {log.n_samples} samples ({args.method}, {variant})"
        if "nrmse" in summary:
            nr = summary["nrmse"]["tau_ext"]
            msg += (f"; NRMSE of tau_ext against the log's truth: {nr:.4f}" if nr is not None else
                    f"; RMS error of tau_ext (the truth is zero): {summary['rms_error']['tau_ext']:.3g} N m")
        say(msg)
    return 0
