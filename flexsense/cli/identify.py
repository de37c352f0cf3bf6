"""``flexsense identify actuator|chain``: the paper's two off-line experiments from logs."""

from __future__ import annotations

import argparse
from contextlib import ExitStack
from types import ModuleType

from ..errors import UsageError
from ..ident import DEFAULT_FREE, FREE_PARAMETERS, IdentificationResult, parse_free
from ..ident.model import MAX_ITERATIONS
from ..io import LogSource, load_plant, windowed, write_plant
from ..pipeline import IdentifyOptions, identify_log
from ..pipeline.options import ACTUATOR_METHODS, CHAIN_METHODS, FRICTIONS
from ..plant import Directional
from .common import (
    ProgressBar,
    add_log_options,
    add_plot_option,
    add_window_option,
    as_usage,
    check_outputs,
    delay_option,
    describe_preparation,
    emit_json,
    load_plots,
    opened_log,
    positive_float,
    say,
)


def configure(p: argparse.ArgumentParser) -> None:
    """The ``identify`` command's arguments (its parser is made by :mod:`.main`)."""
    p.description = ("Constrained least-squares identification (cvxpy + Clarabel) "
                       "of the actuator (experiment 1) or the chain (experiment 2).")
    kinds = p.add_subparsers(dest="kind", metavar="actuator|chain")
    kinds.required = True
    a = kinds.add_parser("actuator", help="J_m, B_m, F_c, offset (and k_t with --second)",
                         description="Identify the unloaded actuator: inertia, viscous and "
                         "Coulomb friction and offset, with k_t anchored at the plant's value, "
                         "or identified from a second run with a known added inertia.")
    _common(a)
    a.add_argument("log", metavar="LOG.csv", nargs="+",
                   help="one log, or several of one rig at one rate fitted together (their "
                   "normal equations add up)")
    a.add_argument("--no-coulomb", action="store_true", help="do not fit Coulomb friction")
    a.add_argument("--no-offset", action="store_true", help="do not fit a constant offset")
    a.add_argument("--friction", choices=FRICTIONS, default="symmetric",
                   help="asymmetric: viscous and Coulomb friction per direction of motion "
                   "(the offset is then absorbed by the Coulomb terms)")
    a.add_argument("--method", choices=ACTUATOR_METHODS, default="auto",
                   help="lsq: the regression on the filtered, differentiated encoder; model: "
                   "the output-error fit (the motor simulated from the current, its position "
                   "matched: a coarse encoder's noise does not shrink J); auto (default): model "
                   "where the encoder's quantum would bias the regression, else lsq")
    a.add_argument("--second", metavar="LOG2.csv", help="a run with a known added inertia")
    a.add_argument("--added-inertia", type=positive_float("added-inertia"), metavar="KG_M2",
                   help="the inertia added for --second [kg m^2]")
    a.set_defaults(run=run_actuator)
    c = kinds.add_parser("chain", help="stiffness and damping of the chain",
                         description="Identify the chain's stiffness and damping: 'paper' (eq. "
                         "35 as written), 'corrected' (with the centre-of-inertia correction, "
                         "rigid-mode logs), or 'model' (output-error fit, any log); 'auto', "
                         "the default, picks corrected or model from the log.")
    _common(c)
    c.add_argument("log", metavar="LOG.csv")
    c.add_argument("--method", choices=CHAIN_METHODS, default="auto",
                   help="auto (default): corrected on a rigid-mode log of a free, ungeared "
                   "chain with the motor's encoder, model otherwise (said in a note); "
                   "paper: eq. 35 as written; corrected: with the centre-of-inertia "
                   "correction, rigid-mode logs; model: the output-error fit, any log")
    c.add_argument("--per-spring", action="store_true",
                   help="model method: one value per spring (or mass) of each free parameter")
    c.add_argument("--free", default=",".join(DEFAULT_FREE), metavar="NAME,...",
                   help="model method: the parameters estimated, among "
                   f"{', '.join(FREE_PARAMETERS)} (default %(default)s); the others are "
                   "taken from the plant as known")
    c.add_argument("--outputs", default=None, metavar="NAME,...",
                   help="model method: the log's sensor columns fitted beside the reflected "
                   "torque (default: every position_i and shaft_torque_i it has)")
    c.set_defaults(run=run_chain)


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--plant", required=True, metavar="P", help="plant TOML file or preset name")
    add_window_option(p, "fit")
    p.add_argument("--delay", type=delay_option, default=None, metavar="SECONDS|auto",
                   help="how much later the current (or torque) column was logged than the "
                   "encoder [s], undone before the fit; 'auto' (actuator): the shift that "
                   "makes the regression's residual least (every actuator fit warns when "
                   "one does by 10 %% or more)")
    p.add_argument("--bandwidth", type=positive_float("bandwidth"), default=None, metavar="RAD_S",
                   help="zero-phase low-pass of the regressors [rad/s] (default from the log: "
                   "fs/10, lowered where the encoder's quantum would dominate the acceleration "
                   "(actuator) or to 2.5x the current's content (model))")
    p.add_argument("--current-timing", choices=("held", "sampled"), default=None,
                   help="'held': current k is applied over [t_k, t_k+1) (drives, flexsense's "
                   "simulator); 'sampled': measured at t_k together with the position "
                   "(e.g. EMPS) (default: held, or sampled for a --join'ed or --resample'd "
                   "current)")
    add_log_options(p)
    add_plot_option(p, "measured against model torque, and the residuals")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--json", action="store_true", help="print the result as JSON on stdout")
    p.add_argument("--out", metavar="P_OUT.toml", help="write the plant with the identified values")


def _report(args: argparse.Namespace, result: IdentificationResult, plots: ModuleType | None,
            log: LogSource) -> int:
    for check in result.diagnostics.warnings:
        say(f"warning: {check.name}: {check.message}")
    if args.out:
        write_plant(args.out, result.plant)
    if plots is not None and result.series is not None:
        plots.plot_fit(args.plot, result.series,
                       f"{args.log}: {result.kind} identification ({result.method})")
    if args.json:
        doc = result.to_dict()
        if log.preparation:  # what --join / --resample did
            doc["input"] = dict(log.preparation)
        emit_json(result.kind, doc)
        return 0
    print(f"{result.kind} identification ({result.method}), {result.n_samples} samples")
    for name, value in result.parameters.items():
        pairs = list(zip(result.values(name), result.errors(name)))
        if isinstance(value, Directional):
            text = ", ".join(f"{side} {v:.6g} ± {e:.2g}" for side, (v, e) in zip("+-", pairs))
        else:
            text = ", ".join(f"{v:.6g} ± {e:.2g}" for v, e in (pairs[:1] if result.is_uniform
                                                                 else pairs))
        print(f"  {name:17s} {text}")
    print(f"  fit {result.fit_percent:.2f} %, rms residual {result.rms_residual:.3g} N m, "
          f"condition number {result.condition_number:.3g}")
    for note in result.notes:  # the message (the JSON has its code too)
        say(f"note: {note.message}")
    for check in result.diagnostics.skipped:
        say(f"note: {check.name} not checked: {check.message}")
    for step, what in log.preparation.items():  # the fit saw interpolated data
        say(f"note: {step}: {describe_preparation(step, what)}")
    for path in (args.out, args.plot):
        if path:
            say(f"wrote {path}")
    return 0


def run_actuator(args: argparse.Namespace) -> int:
    check_outputs(args)
    if (args.second is None) != (args.added_inertia is None):
        raise UsageError("--second and --added-inertia go together")
    with as_usage():
        options = IdentifyOptions("actuator", method=args.method, coulomb=not args.no_coulomb,
                                  offset=not args.no_offset, friction=args.friction,
                                  bandwidth=args.bandwidth, current_timing=args.current_timing,
                                  delay=args.delay)
    plots = load_plots(args.plot)
    plant = load_plant(args.plant)
    with ExitStack() as files:  # long logs are read in chunks (spooled, removed at the end)
        logs = [windowed(files.enter_context(opened_log(args, path)), args.window)
                for path in args.log]
        second = None
        if args.second:
            second = windowed(files.enter_context(opened_log(args, args.second, join=False)),
                              args.window)
        result = identify_log(plant, logs if len(logs) > 1 else logs[0], options,
                              second=second, added_inertia=args.added_inertia or 0.0)
        return _report(args, result, plots, logs[0])


def run_chain(args: argparse.Namespace) -> int:
    check_outputs(args)
    model_fit = args.method in ("model", "auto")  # auto takes model with these options
    if args.per_spring and not model_fit:
        raise UsageError("--per-spring needs --method model")
    with as_usage():
        free = parse_free(args.free)
    if free != DEFAULT_FREE and not model_fit:
        raise UsageError("--free needs --method model")
    if args.outputs is not None and not model_fit:
        raise UsageError("--outputs needs --method model")
    outputs = None if args.outputs is None else tuple(
        s.strip() for s in args.outputs.split(",") if s.strip())
    with as_usage():
        options = IdentifyOptions("chain", method=args.method, per_spring=args.per_spring, free=free,
                                  outputs=outputs,
                                  bandwidth=args.bandwidth, current_timing=args.current_timing,
                                  delay=args.delay)
    plots = load_plots(args.plot)
    plant = load_plant(args.plant)
    with opened_log(args, args.log) as whole:  # a long log is read in chunks (spooled)
        log = windowed(whole, args.window)
        bar = ProgressBar(MAX_ITERATIONS, "iteration", args.quiet or not model_fit,
                          desc="output-error fit")
        try:
            result = identify_log(plant, log, options, plant_name=str(args.plant),
                                  progress=lambda it, cost: bar.update(f"rss {cost:.3g}"))
        finally:
            bar.close()
        return _report(args, result, plots, log)
