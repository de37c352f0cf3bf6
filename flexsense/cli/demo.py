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
import json
import sys
from pathlib import Path

import numpy as np

from ..errors import ConfigError
from ..excitation import multisine, optimal_excitation
from ..ident import identify_actuator, identify_chain_model
from ..io import Log, atomic_write_text, log_from_simulation, write_log, write_plant
from ..pipeline import EstimateOptions, estimate_log
from ..plant import Actuator, Chain, Plant, PositionLoop, TorqueProfile, preset, simulate
from .common import emit_json, say

FS = 1000.0


def configure(p: argparse.ArgumentParser) -> None:
    """The ``demo`` command's arguments (its parser is made by :mod:`.main`)."""
    p.description = (__doc__.split("\n\n")[0])
    p.add_argument("--out", metavar="DIR", help="write logs, plant files, JSON and plots here")
    p.add_argument("--seed", type=int, default=1, help="seed of the simulated noise (default 1)")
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
    # what the user knows before identifying: the motor's nominal data and the inertias
    nominal = Plant(Actuator(true.actuator.inertia, true.actuator.torque_constant),
                    Chain(true.chain.inertias, 1.0, 0.006), true.observer)
    seed = args.seed
    say("1/5 designing the actuator excitation (D-optimal multisine, CasADi + IPOPT)")
    i_act, _ = optimal_excitation(unloaded, "actuator", 20.0, FS, 0.5)
    say("2/5 simulating experiment 1 (unloaded motor) and experiment 2 (loaded, broadband)")
    r1 = simulate(unloaded, i_act, FS, loop=PositionLoop.for_plant(unloaded), seed=seed)
    i_broad = multisine(15.0, FS, 0.3, (1.0, 300.0), phases="min-crest")
    r2 = simulate(true, i_broad, FS, loop=PositionLoop.for_plant(true, velocity_bias=80.0),
                  seed=seed + 1)
    say("3/5 identifying the actuator (cvxpy + Clarabel) and the chain (CasADi output error)")
    act = identify_actuator(nominal, Log(r1.time, r1.current, r1.position))
    skip = 3000
    chain = identify_chain_model(act.plant, Log(r2.time[skip:], r2.current[skip:],
                                                       r2.position[skip:]))
    ident = chain.plant
    say("4/5 simulating an interaction run: 0.05 N m sin(2t) on mass 3")
    r3 = simulate(true, np.zeros(20000), FS, loop=PositionLoop.for_plant(true), seed=seed + 2,
                  external=[TorqueProfile(3, "sine", 0.05, 2.0)])
    say("5/5 estimating the external torque")
    interaction = log_from_simulation(r3)
    methods = {"paper, zero phase": EstimateOptions("paper"),
               "paper, causal": EstimateOptions("paper", causal=True),
               "Kalman filter": EstimateOptions("kalman"),
               "RTS smoother": EstimateOptions("smoother")}
    results = {k: estimate_log(ident, interaction, opt) for k, opt in methods.items()}
    estimates = {k: est.columns["tau_ext"] for k, est in results.items()}
    truth = r3.tau_ext[:, 2]
    errs = {k: est.summary["nrmse"]["tau_ext"] for k, est in results.items()}
    rows = [("inertia J_m", true.actuator.inertia, ident.actuator.inertia),
            ("viscous friction B_m", true.actuator.viscous_friction, ident.actuator.viscous_friction),
            ("Coulomb friction F_c", true.actuator.coulomb_friction, ident.actuator.coulomb_friction),
            ("stiffness k", true.chain.stiffness[0], ident.chain.stiffness[0]),
            ("damping c", true.chain.damping[0], ident.chain.damping[0])]
    doc = {"parameters": {name: {"true": t, "identified": e, "error_percent": 100 * (e / t - 1)}
                          for name, t, e in rows},
           "nrmse_tau_ext": errs}
    if out is not None:
        _write_outputs(out, r1, r2, r3, nominal, ident, act, chain, estimates, truth, doc)
    if args.json:
        emit_json("demo", doc)
        return 0
    print("flexsense demo: Table I rig, closed loop, encoder 16384 counts/rev, 1 mA current noise")
    print(f"\n  {'parameter':22s} {'true':>12s} {'identified':>12s} {'error':>8s}")
    for name, t, e in rows:
        print(f"  {name:22s} {t:12.5g} {e:12.5g} {100 * (e / t - 1):+7.2f} %")
    print("\n  external torque on mass 3 (0.05 N m at 2 rad/s), NRMSE with the identified plant")
    for name, v in errs.items():
        print(f"  {name:22s} {v:8.4f}")
    if out is not None:
        print(f"\n  logs, plant files, JSON results and plots in {out}")
    return 0


def _write_outputs(out, r1, r2, r3, nominal, ident, act, chain, estimates, truth, doc) -> None:
    write_log(out / "experiment1_actuator.csv", log_from_simulation(r1))
    write_log(out / "experiment2_chain.csv", log_from_simulation(r2))
    write_log(out / "interaction.csv", log_from_simulation(r3))
    write_plant(out / "nominal.toml", nominal)
    write_plant(out / "identified.toml", ident)
    for name, res in (("identify_actuator.json", act), ("identify_chain.json", chain)):
        text = json.dumps({"schema_version": 1, **res.to_dict()}, indent=2)
        atomic_write_text(out / name, lambda f, t=text: f.write(t + "\n"))
    text = json.dumps({"schema_version": 1, "kind": "demo", **doc}, indent=2)
    atomic_write_text(out / "summary.json", lambda f: f.write(text + "\n"))
    try:
        from .. import plots  # optional: the plot extra
        plt = plots.require_matplotlib()
    except ConfigError as exc:
        print(f"flexsense demo: no plot ({exc})", file=sys.stderr)
        return
    fig, ax = plt.subplots(figsize=(9, 4))
    t = r3.time
    sl = slice(2000, 12000)
    ax.plot(t[sl], truth[sl], lw=2, label="true")
    for name, v in estimates.items():
        ax.plot(t[sl], v[sl], lw=0.8, label=name)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("external torque [N m]")
    ax.legend(loc="upper right", fontsize=8)
    plots.save_figure(fig, out / "external_torque.png")
