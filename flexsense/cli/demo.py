"""``flexsense demo``: the whole pipeline on the built-in Table I rig.

Designs the two identification experiments' excitations, simulates them and an
interaction run (closed loop, encoder 16384 counts/rev, 1 mA current noise), identifies the
actuator and the chain from the logs alone, estimates the external torque with the paper's
chain and with the Kalman filter and smoother, and prints identified-vs-true parameters and
the estimation errors. With ``--out DIR`` it also writes the logs, plant files, JSON
results and, when matplotlib is installed, a plot.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from ..errors import ConfigError
from ..excitation import multisine, optimal_excitation
from ..ident import identify_actuator, identify_chain_model
from ..io import atomic_write_text, log_from_simulation, write_log, write_plant
from ..pipeline import EstimateOptions, estimate_log
from ..plant import (
    ENCODER_COUNTS_PER_REV,
    Actuator,
    PositionLoop,
    interaction_run,
    preset,
    require_chain,
    simulate,
    starting_guess,
)
from .common import emit_json, json_text, load_plots, say, seed_option

FS = 1000.0
#: Samples of experiment 2 left out while the position loop's speed bias ramps up.
SETTLING = 3000


def configure(p: argparse.ArgumentParser) -> None:
    """The ``demo`` command's arguments (its parser is made by :mod:`.main`)."""
    p.description = __doc__.split("\n\n")[0]
    p.add_argument("--out", metavar="DIR", help="write logs, plant files, JSON and plots here")
    p.add_argument("--seed", type=seed_option, default=1, help="seed of the simulated noise (default 1)")
    p.add_argument("--json", action="store_true", help="print the results as JSON on stdout")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    out = Path(args.out) if args.out else None
    if out is not None:
        if out.exists() and not out.is_dir():
            raise ConfigError(f"--out: {out} exists and is not a folder")
        out.mkdir(parents=True, exist_ok=True)
    true = preset("table1")
    unloaded = preset("table1-actuator")
    true_chain = require_chain(true, "the demo")
    # what the user knows before identifying: the motor's nominal data and the inertias
    nominal = starting_guess(true, Actuator(true.actuator.inertia, true.actuator.torque_constant))
    seed = args.seed
    say("1/5 designing the actuator excitation (D-optimal multisine, CasADi + IPOPT)")
    i_act, _ = optimal_excitation(unloaded, "actuator", 20.0, FS, 0.5)
    say("2/5 simulating experiment 1 (unloaded motor) and experiment 2 (loaded, broadband)")
    r1 = simulate(unloaded, i_act, FS, loop=PositionLoop.for_plant(unloaded), seed=seed)
    i_broad = multisine(15.0, FS, 0.3, (1.0, 300.0), phases="min-crest")
    r2 = simulate(true, i_broad, FS, loop=PositionLoop.for_plant(true, velocity_bias=80.0),
                  seed=seed + 1)
    say("3/5 identifying the actuator (cvxpy + Clarabel) and the chain (CasADi output error)")
    act = identify_actuator(nominal, log_from_simulation(r1))
    chain = identify_chain_model(act.plant, log_from_simulation(r2)[SETTLING:])
    ident = chain.plant
    ident_chain = require_chain(ident, "the demo")
    say("4/5 simulating an interaction run: 0.05 N m sin(2t) on mass 3")
    r3 = interaction_run(true, 2.0, seed=seed + 2)
    say("5/5 estimating the external torque")
    interaction = log_from_simulation(r3)
    methods = {"paper, zero phase": EstimateOptions("paper"),
               "paper, causal": EstimateOptions("paper", causal=True),
               "Kalman filter": EstimateOptions("kalman"),
               "RTS smoother": EstimateOptions("smoother")}
    results = {k: estimate_log(ident, interaction, opt) for k, opt in methods.items()}
    errs = {k: est.summary["nrmse"]["tau_ext"] for k, est in results.items()}
    rows = [("inertia J_m", true.actuator.inertia, ident.actuator.inertia),
            ("viscous friction B_m", true.actuator.viscous_friction, ident.actuator.viscous_friction),
            ("Coulomb friction F_c", true.actuator.coulomb_friction, ident.actuator.coulomb_friction),
            ("stiffness k", true_chain.stiffness[0], ident_chain.stiffness[0]),
            ("damping c", true_chain.damping[0], ident_chain.damping[0])]
    doc = {"parameters": {name: {"true": t, "identified": e, "error_percent": 100 * (e / t - 1)}
                          for name, t, e in rows},
           "nrmse_tau_ext": errs}
    if out is not None:
        write_log(out / "experiment1_actuator.csv", log_from_simulation(r1))
        write_log(out / "experiment2_chain.csv", log_from_simulation(r2))
        write_log(out / "interaction.csv", interaction)
        write_plant(out / "nominal.toml", nominal)
        write_plant(out / "identified.toml", ident)
        for name, res in (("identify_actuator.json", act), ("identify_chain.json", chain)):
            atomic_write_text(out / name, json_text(res.kind, res.to_dict()))
        atomic_write_text(out / "summary.json", json_text("demo", doc))
        _plot(out / "external_torque.png", r3.time, r3.tau_ext[:, 2],
              {k: est.columns["tau_ext"] for k, est in results.items()})
    if args.json:
        emit_json("demo", doc)
        return 0
    print(f"flexsense demo: Table I rig, closed loop, encoder {ENCODER_COUNTS_PER_REV} "
          "counts/rev, 1 mA current noise")
    print(f"\n  {'parameter':22s} {'true':>12s} {'identified':>12s} {'error':>8s}")
    for name, t, e in rows:
        print(f"  {name:22s} {t:12.5g} {e:12.5g} {100 * (e / t - 1):+7.2f} %")
    print("\n  external torque on mass 3 (0.05 N m at 2 rad/s), NRMSE with the identified plant")
    for name, v in errs.items():
        print(f"  {name:22s} {v:8.4f}")
    if out is not None:
        print(f"\n  logs, plant files, JSON results and plots in {out}")
    return 0


def _plot(path: Path, time: np.ndarray, truth: np.ndarray,
          estimates: dict[str, np.ndarray]) -> None:
    """The estimates against the truth, when the plot extra is installed (else a note)."""
    try:
        plots = load_plots(str(path))
    except ConfigError as exc:
        say(f"flexsense demo: no plot ({exc})")
        return
    if plots is not None:
        window = slice(2000, 12000)
        plots.plot_estimates(path, time[window], truth[window],
                             {k: v[window] for k, v in estimates.items()},
                             "external torque on mass 3, identified plant")
