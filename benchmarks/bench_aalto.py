"""The real thruster bench of ../shared/data/aalto (issue 14): the soft shaft by the
output-error fit against the upper transducer's regression, and the estimate of the
upper transducer's shaft torque.

For each of the three ice-excitation runs it prints:

- the transducer regression of the soft shaft: the upper transducer's torque against the
  twist between the first two encoders (static ratio of the means, affine least squares,
  and the 10–30 Hz band's regression, with the band's correlation);
- ``identify chain --method model --free stiffness_3,damping_3`` on the plant of
  ``examples/aalto_bench.py`` (the drive's torque as input, the load motor's torque as a
  known load, no motor encoder: anchored at the first encoder), fitting every sensor, and
  only the two next to the soft shaft (``--outputs position_3,shaft_torque_4``): k, c,
  the standard error of k, the time;
- the smoother's estimate of the shaft-4 torque against the transducer, or why it was
  refused.

Run: ``python benchmarks/bench_aalto.py`` (≈ 20 s since issue 19, 25 minutes before; skips
without ../shared/data/aalto).
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import scipy.signal

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "examples"))

from aalto_bench import DATA, RUNS, write_bench  # noqa: E402

from flexsense import EstimateOptions, IdentifyOptions, estimate_log, read_log  # noqa: E402
from flexsense.errors import FlexsenseError  # noqa: E402
from flexsense.io import load_plant  # noqa: E402
from flexsense.io.merge import JoinSpec  # noqa: E402
from flexsense.pipeline import identify_log  # noqa: E402

FREE = ("stiffness_3", "damping_3")


def regression(log) -> tuple[float, float, float, float]:
    twist = log.sensors["position_2"] - log.sensors["position_3"]
    torque = log.sensors["shaft_torque_4"]
    affine = np.linalg.lstsq(np.column_stack([twist, np.ones_like(twist)]), torque, rcond=None)[0]
    sos = scipy.signal.butter(4, [10.0, 30.0], btype="band", fs=log.fs, output="sos")
    tb, qb = scipy.signal.sosfiltfilt(sos, twist), scipy.signal.sosfiltfilt(sos, torque)
    return (float(torque.mean() / twist.mean()), float(affine[0]), float(tb @ qb / (tb @ tb)),
            float(np.corrcoef(tb, qb)[0, 1]))


def main() -> None:
    if not DATA.is_dir():
        print(f"skipped: {DATA} is absent")
        return
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        write_bench(out)
        plant = load_plant(out / "bench.toml")
        print("| run | static | affine | 10-30 Hz (corr) | fit, every sensor: k, c, σ_k, time |"
              " fit, position_3 + shaft_torque_4 | smoother shaft_torque_4 |")
        print("|---|---|---|---|---|---|---|")
        for r in RUNS:
            log = read_log(out / f"sensors{r}.csv", join=JoinSpec(str(out / f"motor{r}.csv")))
            static, affine, band, corr = regression(log)
            cells = []
            for outputs in (None, ("position_3", "shaft_torque_4")):
                t0 = time.perf_counter()
                try:
                    got = identify_log(plant, log, IdentifyOptions(
                        "chain", method="model", free=FREE, outputs=outputs))
                except FlexsenseError as exc:
                    cells.append(f"refused ({time.perf_counter() - t0:.0f} s): {exc}")
                    continue
                cells.append(f"{got.parameters['stiffness'][2]:.2f}, "
                             f"{got.parameters['damping'][2]:.4f}, "
                             f"± {got.stderr['stiffness'][2]:.2g}, "
                             f"{time.perf_counter() - t0:.0f} s")
            try:
                est = estimate_log(plant, log, EstimateOptions("smoother"))
                sensor = est.summary["sensors"]["shaft_torque_4"]
                cells.append(f"NRMSE {sensor['nrmse']:.3f} ({sensor['nrmse_varying']:.3f} "
                             f"without the means), corr {sensor['correlation']:.3f}")
            except FlexsenseError as exc:
                cells.append(f"refused: {exc}")
            print(f"| {r} | {static:.2f} | {affine:.2f} | {band:.2f} ({corr:.3f}) | "
                  + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
