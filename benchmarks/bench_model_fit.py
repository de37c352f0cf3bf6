"""``identify chain --method model`` in the log's length and the chain's masses (issue 19).

Each case is the command itself in a fresh process (time and peak memory of the whole
command, imports and the log's read included) on a simulated broadband log — the rig in
its position loop at 80 rad/s, a 0.3 A multisine over 1–300 rad/s, started from
``starting_guess`` (k 1.0, c 0.006 against the truth's 1.2, 0.004). The baseline, in the
same run, is the exact sample-by-sample CasADi recursion the modal runner replaced
(``casadi``: the sample-by-sample mapaccum the fit ran before issue 19, its Jacobian built
per log length; 115 s and 3.3 GB at 1 M samples, so it runs to 100 k here), with the
blocked scan (``scan``: the runner for an ill-conditioned basis, forced).

    python benchmarks/bench_model_fit.py            # ≈ 5 min
    python benchmarks/bench_model_fit.py --long     # and 10 M samples
    python benchmarks/bench_model_fit.py --quick    # 10 k and 100 k only
"""

from __future__ import annotations

import argparse
import dataclasses
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from flexsense import PositionLoop, log_from_simulation, multisine, preset, simulate
from flexsense.io import write_log, write_plant
from flexsense.plant import Chain, starting_guess

CHILD = """
import json, resource, sys, time
import numpy as np
from flexsense.ident import model, modal_runner
from flexsense.ident.anchored import chain_outputs
if sys.argv[4] == "scan":
    modal_runner.MAX_BASIS_CONDITION = 0.0
if sys.argv[4] == "casadi":  # the fit's simulation before issue 19
    class Before:
        runner = "casadi"
        def __init__(self, chain, dt, families, layout):
            self.args, self.kw, self.runs = (chain, dt, families), layout, {"modal": 0, "blocked scan": 0}
        def fn(self, u, jacobian):
            chain, dt, families = self.args
            return chain_outputs(chain, dt, u.shape[1], families, self.kw, jacobian=jacobian)
        def outputs(self, q, x0, u):
            return np.asarray(self.fn(u, False)(q, x0, u))
        def outputs_and_jacobian(self, q, x0, u):
            y, jac = self.fn(u, True)(q, x0, u)
            return np.asarray(y), np.asarray(jac)
        def output_chunks(self, q, x0, inputs):
            yield self.outputs(q, x0, np.concatenate(list(inputs), axis=1))
        def chunks(self, q, x0, inputs):
            y, jac = self.outputs_and_jacobian(q, x0, np.concatenate(list(inputs), axis=1))
            yield 0, y, jac.reshape(y.shape[0], y.shape[1], -1)
    model.ChainRunner = Before
from flexsense.cli.main import main
t = time.perf_counter()
code = main(["identify", "chain", "--method", "model", "--plant", sys.argv[1], sys.argv[2],
             "--out", sys.argv[3], "--quiet"])
elapsed = time.perf_counter() - t
print(json.dumps({"code": code, "seconds": elapsed,
                  "peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
"""


def rig(masses: int):
    """Table I's motor and a uniform chain of ``masses`` (Table I itself for 3)."""
    if masses == 3:
        return preset("table1")
    base = preset("table1")
    return dataclasses.replace(base, chain=Chain(inertias=(1.64985e-3 / masses,) * masses,
                                                 stiffness=1.2, damping=0.004))


def make_log(folder: Path, masses: int, samples: int) -> tuple[Path, Path]:
    true = rig(masses)
    loop = PositionLoop.for_plant(true, velocity_bias=80.0)
    current = multisine(samples / 1000.0 + 3.0, 1000.0, 0.3, (1.0, 300.0))
    log = log_from_simulation(simulate(true, current, 1000.0, loop=loop, seed=1))[3000:]
    path = folder / f"m{masses}_{samples}.parquet"
    write_log(path, log)
    plant = folder / f"m{masses}.toml"
    write_plant(plant, starting_guess(true))
    return path, plant


def made_log(folder: Path, masses: int, samples: int) -> tuple[Path, Path]:
    """:func:`make_log` in a process of its own: this one stays small, so that the fits'
    processes, forked from it, do not start with its pages in their peak (ru_maxrss counts
    them: a 10 M-row log made here put 0.5 GB into the fit's figure)."""
    code = (f"import sys; sys.path.insert(0, {str(Path(__file__).resolve().parent)!r}); "
            f"from pathlib import Path; import bench_model_fit as b; "
            f"b.make_log(Path({str(folder)!r}), {masses}, {samples})")
    subprocess.run([sys.executable, "-c", code], check=True)
    return folder / f"m{masses}_{samples}.parquet", folder / f"m{masses}.toml"


def fit(log: Path, plant: Path, runner: str) -> dict:
    import json
    import tomllib
    out = log.with_suffix(f".{runner}.toml")
    done = subprocess.run([sys.executable, "-c", CHILD, str(plant), str(log), str(out), runner],
                          capture_output=True, text=True, check=False)
    if done.returncode != 0:
        raise RuntimeError(done.stderr)
    res = json.loads(done.stdout.strip().splitlines()[-1])
    if res["code"] != 0:
        res["refused"] = done.stderr.strip().splitlines()[-1][:100]
        return res
    chain = tomllib.loads(out.read_text())["chain"]
    k, c = np.atleast_1d(chain["stiffness"]), np.atleast_1d(chain["damping"])
    res["k_err"] = 100 * float(np.max(np.abs(k / 1.2 - 1)))
    res["c_err"] = 100 * float(np.max(np.abs(c / 0.004 - 1)))
    res["k"] = float(k[0])
    return res


def exponent(xs, ys) -> float:
    return float(np.polyfit(np.log(xs), np.log(ys), 1)[0])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--long", action="store_true", help="10 M samples too (≈ 2 min more)")
    args = ap.parse_args()
    lengths = (10_000, 100_000) if args.quick else (10_000, 100_000, 1_000_000)
    lengths += (10_000_000,) if args.long else ()
    exact_up_to = 100_000  # the CasADi recursion's lengths
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        print("| samples | runner | time [s] | peak [MB] | k error | c error |")
        print("|---|---|---|---|---|---|")
        times = {}
        for n in lengths:
            log, plant = made_log(folder, 3, n)
            runners = ("modal", "scan", "casadi") if n <= exact_up_to else (
                ("modal", "scan") if n <= 1_000_000 else ("modal",))
            for runner in runners:
                r = fit(log, plant, runner)
                times[(n, runner)] = r
                print(f"| {n:,} | {runner} | {r['seconds']:.1f} | {r['peak_mb']:.0f} | "
                      f"{r['k_err']:.3f} % | {r['c_err']:.2f} % |", flush=True)
            if n <= exact_up_to:
                ratio = times[(n, "casadi")]["seconds"] / times[(n, "modal")]["seconds"]
                same = abs(times[(n, "casadi")]["k"] / times[(n, "modal")]["k"] - 1)
                print(f"|   | casadi / modal | {ratio:.1f}x | | k differs by {same:.1e} | |")
        big = [n for n in lengths if n >= 100_000]
        if len(big) > 1:
            print(f"\nlength exponent (modal, {big[0]:,}–{big[-1]:,}): "
                  f"{exponent(big, [times[(n, 'modal')]['seconds'] for n in big]):.2f}")
        print("\n| masses (chain) | time [s], 30 k samples | k error | c error |")
        print("|---|---|---|---|")
        counts, secs = [], []
        for m in (2, 3, 5, 10) if args.quick else (2, 3, 5, 10, 15, 20):
            log, plant = made_log(folder, m, 30_000)
            r = fit(log, plant, "modal")
            if "refused" in r:
                print(f"| {m} | {r['seconds']:.1f} | refused (exit {r['code']}): {r['refused']} | |")
                continue
            counts.append(m)
            secs.append(r["seconds"])
            print(f"| {m} | {r['seconds']:.1f} | {r['k_err']:.3f} % | {r['c_err']:.2f} % |",
                  flush=True)
        print(f"\nmass exponent ({counts[0]}–{counts[-1]}): {exponent(counts, secs):.2f} "
              f"({counts[2]}–{counts[-1]}: {exponent(counts[2:], secs[2:]):.2f})")


if __name__ == "__main__":
    main()
