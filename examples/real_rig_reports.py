"""``flexsense monitor`` and ``flexsense report`` on the two public real rigs, and the pages'
screenshots in headless Chromium.

- EMPS: the axis identified over 8 s windows every 4 s of both of its files
  (``DATA_EMPS.mat``, ``DATA_EMPS_PULSES.mat``) read as they are;
- the Aalto thruster bench: its soft shaft identified in each of its three runs, from the
  files ``examples/aalto_bench.py`` writes.

Writes into OUT_DIR the two monitor folders, ``emps.html``, ``aalto.html`` and, where a
Chromium is installed, ``emps.png`` and ``aalto.png`` (the documentation's screenshots).

    python examples/real_rig_reports.py OUT_DIR [--data ../shared/data]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import scipy.io

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent / "benchmarks"))

from aalto_bench import RUNS, write_bench  # noqa: E402
from browser import browser, render  # noqa: E402

from flexsense.cli.main import main as flexsense  # noqa: E402


def emps(data: Path, out: Path) -> Path:
    """The EMPS monitor run and its report."""
    gtau = float(scipy.io.loadmat(data / "DATA_EMPS.mat")["gtau"].ravel()[0])
    plant = out / "emps.toml"
    plant.write_text(f"[actuator]\ninertia = 90.0\ntorque_constant = {gtau!r}\n")
    code = flexsense(["monitor", "--plant", str(plant), str(data / "DATA_EMPS.mat"),
                      str(data / "DATA_EMPS_PULSES.mat"), "--columns",
                      "time=t,current=vir,position=qm", "--current-timing", "sampled",
                      "--window", "8s", "--step", "4s", "--out", str(out / "emps-watch"),
                      "--quiet"])
    if code != 0:
        raise SystemExit(f"monitor on EMPS exited {code}")
    page = out / "emps.html"
    flexsense(["report", str(out / "emps-watch"), "--out", str(page), "--title",
               "EMPS: the axis over 8 s windows of its two files"])
    return page


def aalto(data: Path, out: Path) -> Path:
    """The thruster bench's soft shaft in its three runs: a monitor run and its report."""
    bench = out / "aalto-bench"
    write_bench(bench, data)
    jobs = [f'[job.run{r}]\nlog = "sensors{r}.csv"\njoin = "motor{r}.csv"\nplant = "bench.toml"\n'
            f'steps = ["identify-chain"]\n[job.run{r}.identify-chain]\nmethod = "model"\n'
            f'free = ["stiffness_3", "damping_3"]\noutputs = ["position_3", "shaft_torque_4"]\n'
            for r in RUNS]
    (bench / "runs.toml").write_text("\n".join(jobs), encoding="utf-8")
    code = flexsense(["monitor", "--jobs", str(bench / "runs.toml"), "--baseline", "2",
                      "--out", str(out / "aalto-watch"), "--quiet"])
    if code != 0:
        raise SystemExit(f"monitor on the thruster bench exited {code}")
    page = out / "aalto.html"
    flexsense(["report", str(out / "aalto-watch"), "--out", str(page), "--title",
               "Aalto thruster bench: the soft shaft in its three runs"])
    return page


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("out", type=Path)
    p.add_argument("--data", type=Path, default=HERE.parent.parent / "shared" / "data")
    args = p.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    pages = [emps(args.data / "emps", args.out), aalto(args.data / "aalto", args.out)]
    for page in pages:
        doc = json.loads((page.parent / f"{page.stem}-watch" / "monitor.json").read_text())
        print(f"{page}: {doc['counts']}, {len(doc['alarms'])} alarms")
        if browser() is not None:
            shot = render(page, page.with_suffix(".png"), height=1800)
            print(f"  {shot.screenshot}: console errors {len(shot.console_errors)}")


if __name__ == "__main__":
    main()
