"""The README's EMPS rows, printed (issue 19, Deliver 5: figures that reproduce).

The real rig of ``../shared/data/emps`` through the command line, as the tests run it
(``tests/test_ident.py``, ``tests/test_friction_directions.py``, ``tests/test_kalman.py``
assert bounds; this prints the figures the README states):

- ``identify actuator --current-timing sampled`` against the published IDIM-LS values;
- ``--friction asymmetric`` against the published asymmetric model (Janot et al.);
- the force pulses of ``DATA_EMPS_PULSES.mat`` estimated by the smoother and the causal
  filter from the identified axis: mean error on the pulses and RMS error, in % of the
  175.75 N pulse.

    python benchmarks/bench_emps.py      # ≈ 30 s
"""

from __future__ import annotations

import contextlib
import io
import json
import sys
import tempfile
from pathlib import Path

import numpy as np
import scipy.io

from flexsense.cli.main import main as flexsense

EMPS = Path(__file__).resolve().parents[2] / "shared" / "data" / "emps"
PUBLISHED = {"inertia": 95.1089, "viscous_friction": 203.5034, "coulomb_friction": 20.3935,
             "offset": -3.1648}
ASYMMETRIC = {"inertia": 95.1540, "viscous_friction+": 166.7061, "coulomb_friction+": 20.1440,
              "viscous_friction-": 240.4236, "coulomb_friction-": 20.6277}
PULSE = 175.75


def run(*args: object) -> str:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = flexsense([str(a) for a in args])
    if code != 0:
        raise SystemExit(f"flexsense {' '.join(map(str, args))}: exit {code}: {err.getvalue()}")
    return out.getvalue()


def csv(folder: Path, name: str, pulses: bool) -> tuple[Path, float, float]:
    d = scipy.io.loadmat(EMPS / name)
    t, qm, vir = (d[k].ravel() for k in ("t", "qm", "vir"))
    gtau = float(d["gtau"].ravel()[0])
    cols, head = [t, vir, qm], "t,vir,qm"
    if pulses:
        p = d["pulses_N"].ravel()
        cols, head = [t, vir - p, qm, gtau * p], head + ",true_tau_ext_0"
    path = folder / name.replace(".mat", ".csv")
    np.savetxt(path, np.column_stack(cols), delimiter=",", header=head, comments="", fmt="%.17g")
    dq = np.abs(np.diff(qm))
    return path, gtau, float(dq[dq > 0].min())


def pct(got: float, ref: float) -> str:
    return f"{100 * (got / ref - 1):+.2f} %"


def main() -> None:
    if not (EMPS / "DATA_EMPS.mat").exists():
        sys.exit(f"the EMPS data is not at {EMPS}")
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        log, gtau, quantum = csv(folder, "DATA_EMPS.mat", False)
        pulses, _, _ = csv(folder, "DATA_EMPS_PULSES.mat", True)
        plant = folder / "emps.toml"
        plant.write_text(f"[actuator]\ninertia = 90.0\ntorque_constant = {gtau!r}\n")
        cols = ("--columns", "time=t,current=vir,position=qm", "--current-timing", "sampled")
        got = json.loads(run("identify", "actuator", "--plant", plant, log, *cols, "--json",
                             "--out", folder / "identified.toml"))["parameters"]
        print("symmetric vs IDIM-LS: " + ", ".join(
            f"{k} {pct(got[k], v)}" for k, v in PUBLISHED.items()))
        got = json.loads(run("identify", "actuator", "--plant", plant, log, *cols, "--json",
                             "--friction", "asymmetric"))["parameters"]
        flat = {"inertia": got["inertia"]}
        for k in ("viscous_friction", "coulomb_friction"):
            flat[k + "+"], flat[k + "-"] = got[k]["positive"], got[k]["negative"]
        print("asymmetric vs Janot et al.: " + ", ".join(
            f"{k} {pct(flat[k], v)}" for k, v in ASYMMETRIC.items()))
        truth = np.loadtxt(pulses, delimiter=",", skiprows=1)[:, 3]
        for method in ("smoother", "kalman"):
            out = folder / f"{method}.csv"
            run("estimate", "--plant", folder / "identified.toml", pulses, "--columns",
                "time=t,current=vir,position=qm", "--method", method, "--ext-mass", "0",
                "--torque-model", "random-walk", "--torque-intensity", "1e6",
                "--encoder-resolution", repr(quantum), "--current-noise", "0", "--out", out)
            est = np.loadtxt(out, delimiter=",", skiprows=1)[:, -3]
            on, keep = truth > 0, slice(100, -100)
            rms = np.sqrt(np.mean((est[keep] - truth[keep]) ** 2)) / PULSE
            print(f"pulses, {method}: mean on the pulses {pct(float(np.mean(est[on])), PULSE)}, "
                  f"RMS error {100 * rms:.2f} % of the pulse")


if __name__ == "__main__":
    main()
