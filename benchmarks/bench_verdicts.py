"""The verdict corpus: how often each named check fires on good logs, and how often the
tool refuses or names what is wrong on bad ones.

Every case is a log from :mod:`rig` (a rig that is not flexsense's model: a finer
integrator, stiction, a delayed current, coloured noise, a floor-quantised encoder), a
plant file and one command, run as a user runs it (``flexsense …`` in-process, with
``--json``). A *good* case has a plant within 5 % of the rig and a log that excites what
is asked; a *bad* one has one fault (a plant 3× off, positions in degrees, a single sine,
a clipped or flipped current, an encoder stuck for 10 ms, stiction-dominated motion, an
unmodelled resonance, the
Coulomb friction left out of the fit, a rigid-mode log in open loop whose stiffness hinges
on the friction at its reversals). Each
family has six variants (seeds, and for good cases a nuisance each: a coarse encoder, a
delay with coloured noise, stiction, a start at speed).

A good case's answer is right when its main figure is within its bound (15 %) and every
95 % interval it reports holds the truth: a warning on a right answer is a false alarm, one
on a wrong answer (an interval that misses, too) a detection. Printed: per check, its false
alarms and detections; per case, the exit code, what was said and the error of the main
figure (``!`` marks a wrong answer); the intervals' coverage per family.

Run: ``python benchmarks/bench_verdicts.py [--cases NAME,...|--family F;...] [--json]``
(the whole corpus: about 2 minutes on 2 cores). A case or family that does not exist is
one line, exit 3.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import io
import json
import math
import re
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import rig as rigs

from flexsense import multisine, rigid_excitation, write_plant
from flexsense.cli.main import main as flexsense_main
from flexsense.io import write_table
from flexsense.plant import Actuator, Chain, Plant
from flexsense.records import Finding

FS = 1000.0
ACTUATOR = dict(j_m=2.09e-5, k_t=0.0406, b_m=5e-5, f_c=0.002)
TWO_MASS = rigs.Rig(**ACTUATOR, inertias=(1.64985e-3,), stiffness=(1.2,), damping=(0.004,))
TABLE1 = rigs.Rig(**ACTUATOR, inertias=(5.1529e-4, 5.1529e-4, 6.1927e-4),
                  stiffness=(1.2,) * 3, damping=(0.004,) * 3)
#: The nuisances of the good variants (and the sensors of every bad one: variant 0).
NUISANCES: tuple[tuple[str, dict[str, Any]], ...] = (
    ("plain", {}),
    ("coarse encoder 4096", {"sensors": {"counts_per_rev": 4096}}),
    ("delay 0.3 sample, coloured noise", {"sensors": {"delay": 0.3e-3, "coloured_noise": 3e-3}}),
    ("stiction 1.5 F_c", {"rig": {"f_s": 0.003}}),
    ("start at speed", {"v0": 2.0}),
    ("coloured noise 10 mA", {"sensors": {"coloured_noise": 10e-3, "pole": 0.98}}),
)


def plant_of(r: rigs.Rig, *, inertia_scale: float = 1.0, stiffness_scale: float = 1.0,
             chain: bool = True) -> Plant:
    """The plant file a user would write for rig ``r`` (chain inertias and stiffness
    scaled where a case needs a wrong one)."""
    act = Actuator(r.j_m, r.k_t, viscous_friction=r.b_m, coulomb_friction=r.f_c)
    if not chain or not r.n:
        return Plant(act)
    return Plant(act, Chain(tuple(j * inertia_scale for j in r.inertias),
                            tuple(k * stiffness_scale for k in r.stiffness), r.damping))


@dataclasses.dataclass(frozen=True)
class Case:
    """One corpus case: a log, a plant and a command (``{log}``, ``{plant}``, ``{out}``)."""

    name: str
    good: bool
    family: str
    make: Callable[[], tuple[dict[str, np.ndarray], Plant]]
    argv: tuple[str, ...]
    truth: dict[str, float] = dataclasses.field(default_factory=dict)
    bound: float = 0.15  # a right answer: |error| at most this, and intervals that hold it


def _variant(v: int, good: bool) -> dict[str, Any]:
    return NUISANCES[v % len(NUISANCES)][1] if good else {}


def _simulate(r: rigs.Rig, current: np.ndarray, v: int, good: bool, **kw: Any
              ) -> dict[str, np.ndarray]:
    nuis = _variant(v, good)
    r = dataclasses.replace(r, **nuis.get("rig", {}))
    sensors = rigs.Sensors(**nuis.get("sensors", {}))
    return rigs.run(r, current, FS, sensors=sensors, v0=nuis.get("v0", 0.0), seed=100 + v, **kw)


def _broadband(duration: float, amp: float, band: tuple[float, float], v: int) -> np.ndarray:
    u = multisine(duration, FS, amp, band)
    return np.roll(u, 137 * v)  # a different stretch of the period for each variant


def _sine_torque(mass: int, amp: float, w: float) -> Callable[[float], list[float]]:
    return lambda t: [amp * math.sin(w * t) if j == mass else 0.0 for j in range(1, 4)]


# ---------------------------------------------------------------- the families


def _actuator_open(v: int, good: bool = True, fault: str = "") -> Case:
    def make() -> tuple[dict[str, np.ndarray], Plant]:
        r = dataclasses.replace(TWO_MASS, inertias=(), stiffness=(), damping=())
        if fault == "stiction":
            r = dataclasses.replace(r, f_s=0.01, f_c=0.006)
            u = _broadband(10.0, 0.2, (1.0, 60.0), v)
        elif fault == "single sine":
            u = 0.3 * np.sin(20.0 * np.arange(10000) / FS)
        else:
            u = _broadband(10.0, 0.3, (1.0, 60.0), v)
        cols = _simulate(r, u, v, good)
        if fault == "degrees":
            cols["position"] = np.degrees(cols["position"])
        if fault == "clipped":
            peak = np.abs(cols["current"]).max()
            cols["current"] = np.clip(cols["current"], -0.5 * peak, 0.5 * peak)
        if fault == "stuck encoder":  # 10 ms where the motor turns fastest, mid-log
            x = cols["position"]
            mid = x.size // 4 + int(np.argmax(np.abs(np.diff(x[x.size // 4:3 * x.size // 4]))))
            x[mid - 5:mid + 5] = x[mid - 5]
        return cols, plant_of(r, inertia_scale=1.03)
    name = f"actuator-open{'-' + fault.replace(' ', '-') if fault else ''}-{v}"
    extra = ("--no-coulomb",) if fault == "no coulomb" else ()
    return Case(name, good, "actuator open loop" + (f", {fault}" if fault else ""), make,
                ("identify", "actuator", "--plant", "{plant}", "{log}", *extra),
                {"inertia": ACTUATOR["j_m"], "viscous_friction": ACTUATOR["b_m"]})


def _actuator_loop(v: int) -> Case:
    def make() -> tuple[dict[str, np.ndarray], Plant]:
        r = dataclasses.replace(TWO_MASS, inertias=(), stiffness=(), damping=())
        cols = _simulate(r, _broadband(10.0, 0.3, (1.0, 60.0), v), v, True,
                         loop=(0.5, 0.01, 2.0))
        return cols, plant_of(r, inertia_scale=0.97)
    return Case(f"actuator-loop-{v}", True, "actuator position loop", make,
                ("identify", "actuator", "--plant", "{plant}", "{log}"),
                {"inertia": ACTUATOR["j_m"]})


def _resonance_as_actuator(v: int) -> Case:
    """A two-mass rig identified as a motor alone, excited through its resonance."""
    def make() -> tuple[dict[str, np.ndarray], Plant]:
        cols = _simulate(TWO_MASS, _broadband(10.0, 0.3, (5.0, 400.0), v), v, False)
        return cols, plant_of(TWO_MASS, chain=False)
    return Case(f"actuator-unmodelled-resonance-{v}", False, "actuator, unmodelled resonance",
                make, ("identify", "actuator", "--plant", "{plant}", "{log}"),
                {"inertia": ACTUATOR["j_m"]})


def _chain_broadband(v: int, good: bool = True, inertia_scale: float = 1.0) -> Case:
    def make() -> tuple[dict[str, np.ndarray], Plant]:
        cols = _simulate(TWO_MASS, _broadband(8.0, 0.3, (5.0, 400.0), v), v, good)
        return cols, plant_of(TWO_MASS, inertia_scale=inertia_scale)
    tag = "" if inertia_scale == 1.0 else f"-inertias-{inertia_scale:g}x"
    return Case(f"chain-broadband{tag}-{v}", good,
                "chain model fit, broadband" + (f", inertias {inertia_scale:g}x" if tag else ""),
                make, ("identify", "chain", "--method", "model", "--plant", "{plant}", "{log}"),
                {"stiffness": 1.2, "damping": 0.004})


#: The plant file's Coulomb friction, as a fraction of the rig's, per variant of the
#: open-loop rigid-mode family: within the 5 % a good plant is allowed.
FRICTION_SCALES = (1.0, 0.98, 1.02, 0.95, 1.05)


def _chain_rigid(v: int) -> Case:
    """The rigid-mode run in open loop, as the paper records it: the motor reverses with
    the excitation. A bad case: such a log shows the springs only as the small compliance
    of a chain moving as one body, the same size as the error of the Coulomb friction at
    each reversal, so that the stiffness hinges on a friction no identification knows that
    well: a plant whose Coulomb friction is a few per cent off moves it by tens of per
    cent (the variants' errors show it), where a log at speed or a broadband one hardly
    moves. The plant file is the rig's with its Coulomb friction within 5 %
    (:data:`FRICTION_SCALES`); what the tool must do is name it (``rigid_reversals``)."""
    def make() -> tuple[dict[str, np.ndarray], Plant]:
        truth = plant_of(TABLE1)
        u, _ = rigid_excitation(truth, 20.0, FS, 0.4)
        cols = _simulate(TABLE1, np.roll(u, 97 * v), v, False)
        friction = FRICTION_SCALES[v % len(FRICTION_SCALES)] * TABLE1.f_c
        return cols, dataclasses.replace(truth, actuator=dataclasses.replace(
            truth.actuator, coulomb_friction=friction))
    return Case(f"chain-rigid-{v}", False,
                "chain model fit, rigid mode open loop (reversing), Coulomb friction within 5 %",
                make, ("identify", "chain", "--method", "model", "--free", "stiffness",
                       "--plant", "{plant}", "{log}"),
                {"stiffness": 1.2})


def _chain_rigid_at_speed(v: int) -> Case:
    """The rigid-mode run as flexsense recommends it: a position loop (5 rad/s, ζ 0.7)
    tracking a 20 rad/s ramp with the rigid excitation on top, so the motor never
    reverses (Coulomb friction never switches); every mass starts at that speed."""
    def make() -> tuple[dict[str, np.ndarray], Plant]:
        plant = plant_of(TABLE1)
        u, _ = rigid_excitation(plant, 20.0, FS, 0.4)
        total = TABLE1.j_m + sum(TABLE1.inertias)
        gains = (total * 25.0 / TABLE1.k_t, 2 * 0.7 * total * 5.0 / TABLE1.k_t, 5.0)
        nuis = _variant(v, True)
        r = dataclasses.replace(TABLE1, **nuis.get("rig", {}))
        cols = rigs.run(r, np.roll(u, 97 * v), FS, sensors=rigs.Sensors(**nuis.get("sensors", {})),
                        loop=gains, v0=20.0, seed=100 + v)
        return cols, plant
    return Case(f"chain-rigid-loop-{v}", True, "chain model fit, rigid mode at speed, Table I",
                make, ("identify", "chain", "--method", "model", "--free", "stiffness",
                       "--plant", "{plant}", "{log}"), {"stiffness": 1.2})


def _estimate(v: int, good: bool = True, fault: str = "") -> Case:
    def make() -> tuple[dict[str, np.ndarray], Plant]:
        u = _broadband(6.0, 0.15, (1.0, 30.0), v)
        cols = _simulate(TABLE1, u, v, good, external=_sine_torque(3, 0.006, 3.0 + v))
        if fault == "flipped current":
            cols["current"] = -cols["current"]
        return cols, plant_of(TABLE1, stiffness_scale=3.0 if fault == "stiffness 3x" else 1.0)
    name = f"estimate{'-' + fault.replace(' ', '-') if fault else ''}-{v}"
    return Case(name, good, "estimate, smoother, sine on mass 3" + (f", {fault}" if fault else ""),
                make, ("estimate", "--plant", "{plant}", "{log}", "--method", "smoother",
                       "--out", "{out}"), {"tau_ext_nrmse": 0.0})


def _estimate_loop(v: int, fault: str = "") -> Case:
    """A position loop (5 rad/s, ζ 0.7) holds the last mass against a sine torque while
    the broadband current rides on it as feed-forward: the current follows the external
    torque it holds (a bad case: its current sensor clipped at 70 % of its peak)."""
    def make() -> tuple[dict[str, np.ndarray], Plant]:
        u = _broadband(6.0, 0.15, (1.0, 30.0), v)
        total = TABLE1.j_m + sum(TABLE1.inertias)
        gains = (total * 25.0 / TABLE1.k_t, 2 * 0.7 * total * 5.0 / TABLE1.k_t, 5.0)
        nuis = _variant(v, not fault)
        r = dataclasses.replace(TABLE1, **nuis.get("rig", {}))
        cols = rigs.run(r, u, FS, sensors=rigs.Sensors(**nuis.get("sensors", {})), loop=gains,
                        v0=nuis.get("v0", 0.0), seed=100 + v,
                        external=_sine_torque(3, 0.006, 3.0 + v))
        if fault == "clipped":
            peak = np.abs(cols["current"]).max()
            cols["current"] = np.clip(cols["current"], -0.7 * peak, 0.7 * peak)
        return cols, plant_of(TABLE1)
    tag = f"-{fault}" if fault else ""
    return Case(f"estimate-loop{tag}-{v}", not fault, "estimate, smoother, position loop "
                "holding a sine on mass 3" + (f", {fault}" if fault else ""), make,
                ("estimate", "--plant", "{plant}", "{log}", "--method", "smoother", "--out",
                 "{out}"), {"tau_ext_nrmse": 0.0})


def _estimate_kalman(v: int) -> Case:
    def make() -> tuple[dict[str, np.ndarray], Plant]:
        u = _broadband(6.0, 0.15, (1.0, 30.0), v)
        step = lambda t: [0.0, 0.0, 0.015 if t > 3.0 else 0.0]  # noqa: E731
        return _simulate(TABLE1, u, v, True, external=step), plant_of(TABLE1)
    return Case(f"estimate-kalman-{v}", True, "estimate, Kalman filter, step on mass 3", make,
                ("estimate", "--plant", "{plant}", "{log}", "--method", "kalman", "--out",
                 "{out}"), {"tau_ext_nrmse": 0.0}, bound=0.5)  # a causal filter lags a step


def corpus() -> list[Case]:
    """Every case: 48 good, 60 bad."""
    six, five = range(6), range(5)
    return [
        *(_actuator_open(v) for v in six), *(_actuator_loop(v) for v in six),
        *(_chain_broadband(v) for v in six),
        *(_chain_rigid_at_speed(v) for v in six),
        *(_estimate(v) for v in six), *(_estimate_kalman(v) for v in six),
        *(_estimate_loop(v) for v in six),
        *(_chain_broadband(v, True, 1.03) for v in six),
        *(_chain_broadband(v, False, 3.0) for v in five),
        *(_actuator_open(v, False, "degrees") for v in five),
        *(_actuator_open(v, False, "single sine") for v in five),
        *(_actuator_open(v, False, "clipped") for v in five),
        *(_actuator_open(v, False, "stiction") for v in five),
        *(_actuator_open(v, False, "no coulomb") for v in five),
        *(_chain_rigid(v) for v in five),
        *(_resonance_as_actuator(v) for v in five),
        *(_estimate(v, False, "stiffness 3x") for v in five),
        *(_estimate(v, False, "flipped current") for v in five),
        *(_actuator_open(v, False, "stuck encoder") for v in five),
        *(_estimate_loop(v, "clipped") for v in five),
    ]


# ---------------------------------------------------------------- running a case


def _said(code: int, doc: dict[str, Any] | None, err: str) -> list[str]:
    """The checks that warned or failed (by name), from the JSON or the error line."""
    names: list[str] = []
    if doc is not None:
        diag = doc.get("diagnostics") or {}
        names += list(diag.get("warnings", [])) + list(diag.get("failed", []))
        names += [Finding.of(w).code for w in doc.get("warnings", [])]
    for line in err.splitlines():
        if ": error: " in line and code == 4:
            names += re.findall(r"(?:^|; )([a-z][a-z_]*): ", line.split(": error: ", 1)[1])
        elif line.startswith("warning: ") and doc is None:
            names.append(line[9:].split(":", 1)[0])
    return sorted(set(n for n in names if n))


def _first(value: Any) -> float | None:
    if isinstance(value, list):
        value = value[0] if value else None
    if isinstance(value, dict):  # per direction
        value = value.get("positive")
    return float(value) if isinstance(value, (int, float)) else None


def _coverage(case: Case, doc: dict[str, Any] | None) -> dict[str, bool]:
    """Per truth parameter: whether the 95 % interval (± 1.96 standard errors) holds it."""
    if doc is None:
        return {}
    out = {}
    for name, true in case.truth.items():
        value = _first(doc.get("parameters", {}).get(name))
        err = _first(doc.get("stderr", {}).get(name))
        if value is not None and err is not None:
            out[name] = bool(abs(value - true) <= 1.96 * err)
    return out


def _innovations(doc: dict[str, Any] | None) -> float:
    """The tuned design's lag-1 autocorrelation; for a causal filter tuned to the
    smoother's hindsight, the smoother's (the design whose intensity the likelihood chose)."""
    tuning = (doc or {}).get("tuning")
    if isinstance(tuning, dict) and tuning.get("source") == "hindsight":
        tuning = tuning.get("reference")
    return float(tuning.get("innovation_whiteness", math.nan)) if isinstance(tuning, dict) \
        else math.nan


def _error(case: Case, doc: dict[str, Any] | None) -> float:
    """The main figure's error: the first truth parameter's relative error, or the
    estimate's τ̂_ext NRMSE."""
    if doc is None:
        return math.nan
    for name, true in case.truth.items():
        if name == "tau_ext_nrmse":
            return float(doc.get("nrmse", {}).get("tau_ext", math.nan)
                         if isinstance(doc.get("nrmse"), dict) else math.nan)
        value = _first(doc.get("parameters", {}).get(name))
        if value is not None:
            return value / true - 1.0
    return math.nan


def run_case(case: Case, folder: Path) -> dict[str, Any]:
    """Make the case's files, run its command, and say what came of it."""
    cols, plant = case.make()
    log, plant_file, out = folder / f"{case.name}.csv", folder / f"{case.name}.toml", \
        folder / f"{case.name}.est.csv"
    write_table(log, cols)
    write_plant(plant_file, plant)
    argv = [a.format(log=log, plant=plant_file, out=out) for a in case.argv] + ["--json"]
    stdout, stderr = io.StringIO(), io.StringIO()
    t0 = time.perf_counter()
    with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
        code = flexsense_main(argv)
    doc = json.loads(stdout.getvalue()) if code == 0 and stdout.getvalue().strip() else None
    said = _said(code, doc, stderr.getvalue())
    error, covered = _error(case, doc), _coverage(case, doc)
    return {"case": case.name, "good": case.good, "family": case.family, "exit": code,
            "said": said, "error": error, "covered": covered,
            "right": bool(abs(error) <= case.bound and all(covered.values())),
            "innovation_whiteness": _innovations(doc),
            "seconds": time.perf_counter() - t0,
            "stderr": stderr.getvalue().strip().splitlines()[-1:] if code else []}


def _spoke(row: dict[str, Any]) -> bool:
    return bool(row["said"]) or row["exit"] != 0


def rates(rows: list[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """Per check: false alarms (it fired on a good case whose answer was right, or that
    was refused) and detections (it fired on a bad case, or on a good case whose answer
    came out wrong)."""
    fine = [r for r in rows if r["good"] and (r["right"] or r["exit"] != 0)]
    wrong = [r for r in rows if not r["good"] or (not r["right"] and r["exit"] == 0)]
    names = sorted({n for r in rows for n in r["said"]} | {"(refused)"})

    def fired(n: str, r: dict[str, Any]) -> bool:
        return n in r["said"] or (n == "(refused)" and r["exit"] != 0)
    return {n: {"false_alarms": sum(fired(n, r) for r in fine), "good": len(fine),
                "detections": sum(fired(n, r) for r in wrong), "bad": len(wrong)}
            for n in names}


def summary(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """The corpus's figures: good cases with anything said (right answers only), good
    cases whose answer came out wrong without a word, bad cases refused or named."""
    good = [r for r in rows if r["good"]]
    bad = [r for r in rows if not r["good"]]
    return {"good": len(good), "bad": len(bad),
            "good_with_anything_said": sum(_spoke(r) and (r["right"] or r["exit"] != 0)
                                           for r in good),
            "good_wrong_and_silent": sum(not _spoke(r) and not r["right"] for r in good),
            "good_wrong_and_named": sum(_spoke(r) and r["exit"] == 0 and not r["right"]
                                        for r in good),
            "bad_refused_or_named": sum(_spoke(r) for r in bad),
            "checks": rates(rows), "coverage": coverage(good)}


def coverage(rows: list[dict[str, Any]]) -> dict[str, dict[str, int]]:
    """Per family and parameter: how many good cases' 95 % intervals hold the truth."""
    out: dict[str, dict[str, int]] = {}
    for r in rows:
        for name, hit in r["covered"].items():
            cell = out.setdefault(f"{r['family']}: {name}", {"covered": 0, "cases": 0})
            cell["covered"] += int(hit)
            cell["cases"] += 1
    return out


def _select(args: argparse.Namespace, cases: list[Case]) -> list[Case]:
    if args.cases:
        known = {c.name: c for c in cases}
        missing = [n for n in args.cases.split(",") if n not in known]
        if missing:
            raise SystemExit(_refuse(f"--cases: no case {missing[0]!r}; expected one of "
                                     f"{', '.join(sorted(known)[:6])}, ..."))
        return [known[n] for n in args.cases.split(",")]
    if args.family:
        families = sorted({c.family for c in cases})
        wanted = [f.strip() for f in args.family.split(";")]
        missing = [f for f in wanted if f not in families]
        if missing:
            raise SystemExit(_refuse(f"--family: no family {missing[0]!r}; expected one of "
                                     f"{'; '.join(families)}"))
        return [c for c in cases if c.family in wanted]
    return cases


def _refuse(message: str) -> int:
    print(f"bench_verdicts: error: {message}", file=sys.stderr)
    return 3


def _print(rows: list[dict[str, Any]]) -> None:
    for r in rows:
        print(f"{'good' if r['good'] else 'bad ':4s} {r['case']:38s} exit {r['exit']}  "
              f"error {r['error']:+9.4f}{' ' if r['right'] or r['exit'] else '!'} "
              f"{', '.join(r['said']) or '-'}"
              + (f"  [{r['stderr'][0][:90]}]" if r['exit'] and not r['said'] else ""))
    s = summary(rows)
    print(f"\ngood cases, right, with anything said: {s['good_with_anything_said']} of {s['good']}"
          f"\ngood cases, wrong, named:             {s['good_wrong_and_named']} of {s['good']}"
          f"\ngood cases, wrong, silent:            {s['good_wrong_and_silent']} of {s['good']}"
          f"\nbad cases refused or named:           {s['bad_refused_or_named']} of {s['bad']}")
    print(f"\n{'check':28s} {'false alarms':>14s} {'detections':>14s}   (false alarms: on "
          f"good cases answered right or refused; detections: on bad cases and wrong answers)")
    for name, c in s["checks"].items():
        print(f"{name:28s} {c['false_alarms']:5d} of {c['good']:3d}   "
              f"{c['detections']:5d} of {c['bad']:3d}")
    print(f"\n{'coverage of the 95 % intervals (good cases)':60s} covered")
    for name, c in s["coverage"].items():
        print(f"{name:60s} {c['covered']:3d} of {c['cases']:3d}")
    whiteness = [(r["case"], r["innovation_whiteness"]) for r in rows
                 if not math.isnan(r["innovation_whiteness"])]
    if whiteness:
        print("\ninnovations' lag-1 autocorrelation (tuned estimates): " + ", ".join(
            f"{name} {w:+.2f}" for name, w in whiteness))


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--cases", help="only these cases (comma-separated names)")
    p.add_argument("--family", help="only these families (semicolon-separated)")
    p.add_argument("--list", action="store_true", help="list the cases and stop")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    args = p.parse_args(argv)
    cases = _select(args, corpus())
    if args.list:
        for c in cases:
            print(f"{'good' if c.good else 'bad '} {c.name:38s} {c.family}")
        return 0
    with tempfile.TemporaryDirectory() as tmp:
        rows = [run_case(c, Path(tmp)) for c in cases]
    if args.json:
        print(json.dumps({"rows": rows, **summary(rows)}, default=str))
    else:
        _print(rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())
