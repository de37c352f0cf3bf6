"""``flexsense monitor`` over a simulated day of a 3-mass drive: the alarms it raises on a
day with a wearing spring and a friction step, and the false alarms on days with no change.

The rig is the verdict corpus's (:mod:`rig`: a finer integrator, a quantised encoder,
current noise; not flexsense's model), Table I's chain. Every hour it runs a health check:
30 s of rigid-mode excitation (the actuator's friction, identified with the chain as one
body) and 8 s of broadband current (each spring's stiffness, the chain's model fit per
spring): one jobs file, 48 jobs in time order. On the changing day the second spring loses
10 % of its stiffness from hour 10 to hour 12 (linearly) and the motor's friction (Coulomb
and viscous) grows 30 % at hour 14. Printed: each alarm with how many of its series'
windows after the change it came; then, over the no-change days (seeds), the alarms per
window against the rate the detector was set for.

With ``--dask N``: N axis logs (the rig's motor alone, its Coulomb friction 30 % up from
the last third on) through ``monitor`` on local workers and on a local Dask cluster, the
tables compared (the largest relative difference of any figure) and the alarms.

    python benchmarks/bench_monitor.py [--days N] [--hours H]     # ≈ 1.5 min per day
    python benchmarks/bench_monitor.py --days 0 --dask 100        # ≈ 30 s

With ``--long MINUTES``: one CSV log of that many minutes (the axis, 1 kHz) in 60 s
windows: ``monitor`` (the log read once, its windows written as files) against the same
windows' jobs each reading the whole log (``Job.window`` alone), in the same run.

    python benchmarks/bench_monitor.py --days 0 --long 20         # ≈ 2 min
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import io
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import rig as rigs

from flexsense import multisine, rigid_excitation, write_plant
from flexsense.cli.main import main as flexsense_main
from flexsense.io import log_from_simulation, write_log, write_table
from flexsense.pipeline import jobs_from_logs, run_batch
from flexsense.pipeline.monitor import log_span, window_jobs
from flexsense.plant import Actuator, Chain, Plant, simulate

FS = 1000.0
RIG = rigs.Rig(j_m=2.09e-5, k_t=0.0406, b_m=5e-5, f_c=0.002,
               inertias=(5.1529e-4, 5.1529e-4, 6.1927e-4), stiffness=(1.2,) * 3,
               damping=(0.004,) * 3)
SPRING_HOURS, FRICTION_HOUR = (10, 12), 14
#: The parameters the changing day changes (the friction's viscous part too, whose
#: window-to-window scatter is about its change).
CHANGED = {"identify-chain.stiffness_2": "spring", "identify-actuator.coulomb_friction": "friction",
           "identify-actuator.viscous_friction": "friction"}
#: The first hour each change shows in (the wear is 0 at its first hour).
FIRST_CHANGED = {"spring": SPRING_HOURS[0] + 1, "friction": FRICTION_HOUR}


def _plants(folder: Path) -> None:
    """The plant files a user would write: the chain's, and the rigid body's for the
    actuator step (the chain moving as one)."""
    act = Actuator(RIG.j_m, RIG.k_t, viscous_friction=RIG.b_m, coulomb_friction=RIG.f_c)
    write_plant(folder / "plant.toml", Plant(act, Chain(RIG.inertias, RIG.stiffness, RIG.damping)))
    total = RIG.j_m + sum(RIG.inertias)
    write_plant(folder / "rigid.toml", Plant(dataclasses.replace(act, inertia=total)))


def rig_at(hour: int, change: bool) -> rigs.Rig:
    """The rig at ``hour``: the spring's wear and the friction's step on a changing day."""
    if not change:
        return RIG
    lo, hi = SPRING_HOURS
    wear = 0.1 * min(max((hour - lo) / (hi - lo), 0.0), 1.0)
    grow = 1.3 if hour >= FRICTION_HOUR else 1.0
    return dataclasses.replace(RIG, stiffness=(1.2, 1.2 * (1 - wear), 1.2),
                               f_c=RIG.f_c * grow, b_m=RIG.b_m * grow)


def write_day(folder: Path, hours: int, change: bool, seed: int) -> Path:
    """The day's logs and its jobs file (returned)."""
    _plants(folder)
    rigid, _ = rigid_excitation(Plant(Actuator(RIG.j_m, RIG.k_t), Chain(
        RIG.inertias, RIG.stiffness, RIG.damping)), 30.0, FS, 0.4)
    broad = multisine(8.0, FS, 0.6, (5.0, 400.0))
    jobs = []
    for h in range(hours):
        r, s = rig_at(h, change), 1000 * seed + h
        write_table(folder / f"h{h:02d}-rigid.csv", rigs.run(r, rigid, FS, seed=s))
        write_table(folder / f"h{h:02d}-chain.csv",
                    rigs.run(r, np.roll(broad, 137 * h), FS, seed=s + 500))
        jobs += [f'[job.h{h:02d}-rigid]\nlog = "h{h:02d}-rigid.csv"\nplant = "rigid.toml"\n'
                 f'steps = ["identify-actuator"]\n',
                 f'[job.h{h:02d}-chain]\nlog = "h{h:02d}-chain.csv"\nplant = "plant.toml"\n'
                 f'steps = ["identify-chain"]\n[job.h{h:02d}-chain.identify-chain]\n'
                 f'method = "model"\nper_spring = true\n']
    path = folder / "day.toml"
    path.write_text("\n".join(jobs), encoding="utf-8")
    return path


def monitor(jobs: Path, out: Path) -> dict:
    """``flexsense monitor --jobs JOBS --out OUT --json``, in-process."""
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf), contextlib.redirect_stderr(io.StringIO()):
        code = flexsense_main(["monitor", "--jobs", str(jobs), "--out", str(out), "--json",
                               "--quiet"])
    if code != 0:
        raise SystemExit(f"monitor exited {code}")
    return json.loads(buf.getvalue())


def _series_delay(doc: dict, alarm: dict, first: int) -> int:
    """How many of the alarm's series' windows after the change's first hour ``first``
    it came (1: the first window of the change)."""
    names = [w["name"] for w in doc["windows"]]
    kind = names[alarm["window"]].split("-")[1]
    hours = [int(n[1:3]) for n in names if n.endswith(kind)]
    at = int(names[alarm["window"]][1:3])
    return sum(first <= h <= at for h in hours)


def dask_check(root: Path, n: int) -> None:
    """N axis logs on local workers and on a local Dask cluster: the same table?"""
    import distributed
    import pyarrow.parquet as pq

    axis = rigs.Rig(j_m=RIG.j_m, k_t=RIG.k_t, b_m=RIG.b_m, f_c=RIG.f_c)
    write_plant(root / "axis.toml", Plant(Actuator(axis.j_m, axis.k_t, viscous_friction=axis.b_m,
                                                   coulomb_friction=axis.f_c)))
    u = multisine(4.0, FS, 0.3, (1.0, 60.0))
    logs = []
    for k in range(n):
        rig = dataclasses.replace(axis, f_c=1.3 * axis.f_c) if k >= 2 * n // 3 else axis
        logs.append(str(root / f"run{k:03d}.csv"))
        write_table(logs[-1], rigs.run(rig, np.roll(u, 37 * k), FS, seed=k))
    args = ["monitor", *logs, "--plant", str(root / "axis.toml"), "--quiet", "--out"]
    t0 = time.perf_counter()
    assert flexsense_main([*args, str(root / "local")]) == 0
    t_local = time.perf_counter() - t0
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        t0 = time.perf_counter()
        assert flexsense_main([*args, str(root / "dask"), "--scheduler",
                               cluster.scheduler_address]) == 0
        t_dask = time.perf_counter() - t0
    a, b = (pq.read_table(root / d / "monitor.parquet") for d in ("local", "dask"))
    worst = 0.0
    for name in a.column_names:
        x, y = a.column(name).to_pylist(), b.column(name).to_pylist()
        if x and isinstance(x[0], str):
            assert x == y, name
            continue
        xa, ya = np.asarray(x, float), np.asarray(y, float)
        ok = np.isfinite(xa) & (xa != 0)
        worst = max(worst, float(np.max(np.abs(xa[ok] - ya[ok]) / np.abs(xa[ok]), initial=0.0)))
    docs = [json.loads((root / d / "monitor.json").read_text()) for d in ("local", "dask")]
    same = [(x["parameter"], x["at"]) for x in docs[0]["alarms"]] == [
        (x["parameter"], x["at"]) for x in docs[1]["alarms"]]
    print(f"{n} logs: local {t_local:.0f} s, Dask {t_dask:.0f} s; the same windows and "
          f"statuses; largest relative difference {worst:.2g}; the same alarms: {same} "
          f"({', '.join(x['parameter'] + ' at ' + x['at'] for x in docs[0]['alarms'])})")


def long_log(root: Path, minutes: int) -> None:
    """One long log in 60 s windows: read once (monitor) against once per window."""
    axis = Plant(Actuator(RIG.j_m, RIG.k_t, viscous_friction=RIG.b_m, coulomb_friction=RIG.f_c))
    write_plant(root / "axis.toml", axis)
    u = np.tile(multisine(60.0, FS, 0.3, (1.0, 60.0)), minutes)
    write_log(root / "long.csv", log_from_simulation(simulate(axis, u, FS, seed=1)))
    t0 = time.perf_counter()
    assert flexsense_main(["monitor", str(root / "long.csv"), "--plant", str(root / "axis.toml"),
                           "--window", "60s", "--out", str(root / "once"), "--quiet"]) == 0
    once = time.perf_counter() - t0
    t0 = time.perf_counter()
    (job,) = jobs_from_logs([str(root / "long.csv")], {"plant": str(root / "axis.toml"),
                                                        "steps": ["identify-actuator"]})
    report = run_batch(window_jobs(job, log_span(job), 60.0, 60.0), root / "each")
    each = time.perf_counter() - t0
    print(f"{minutes} min log, {len(report.records)} windows of 60 s: read once {once:.1f} s, "
          f"the whole log read by every window {each:.1f} s ({each / once:.1f}x)")


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--days", type=int, default=20, help="no-change days (seeds)")
    p.add_argument("--hours", type=int, default=24)
    p.add_argument("--dask", type=int, default=0, metavar="N", help="also N logs on Dask")
    p.add_argument("--long", type=int, default=0, metavar="MINUTES",
                   help="also one long log in 60 s windows")
    args = p.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        if args.long:
            long_log(root, args.long)
        if args.dask:
            dask_check(root, args.dask)
        if not args.days:
            return
        t0 = time.perf_counter()
        day = root / "change"
        day.mkdir()
        doc = monitor(write_day(day, args.hours, True, 0), day / "out")
        print(f"changing day ({time.perf_counter() - t0:.0f} s): "
              f"{doc['counts']}, rate {doc['detector']['rate_per_window']:g}/window, "
              f"h = {doc['detector']['threshold']:.2f}")
        for a in doc["alarms"]:
            where = ("attributed to the friction change" if a["context"] else
                     f"window {_series_delay(doc, a, FIRST_CHANGED[CHANGED.get(a['parameter'], 'spring')])} "
                     f"of the change" if a["parameter"] in CHANGED else "NOT ATTRIBUTED")
            print(f"  alarm {a['parameter']:36s} at {a['at']:9s} {a['before']:.4g} -> "
                  f"{a['after']:.4g} ({100 * a['relative']:+.1f} %, {a['sigmas']:.1f} σ): {where}")
        alarms = windows = 0
        for seed in range(1, args.days + 1):
            quiet = root / f"quiet{seed}"
            quiet.mkdir()
            doc = monitor(write_day(quiet, args.hours, False, seed), quiet / "out")
            used = doc["counts"]["ok"]
            alarms += len(doc["alarms"])
            # each parameter has half the jobs, the first DEFAULT_BASELINE of them the reference
            windows += (used // 2 - doc["detector"]["baseline_windows"]) * len(doc["parameters"])
            print(f"  no-change day {seed}: {len(doc['alarms'])} alarms "
                  f"({', '.join(a['parameter'] for a in doc['alarms']) or '-'}), {used} ok")
        if windows:
            print(f"no-change days: {alarms} alarms over {windows} parameter-windows "
                  f"after their references ({alarms / windows:.2g} per window; stated "
                  f"{doc['detector']['rate_per_window']:g})")


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    main()
