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
  refused;
- the same on the plant that ``flexsense lump`` makes from the unlumped description
  (``bench_full.toml``, keeping the second, fourth and fifth encoders and the load at
  1 kHz): the torque of its spring 2 (the elastomer stage and the soft shaft) against the
  upper transducer, 5.7e-5 kg·m² further on; and on the unlumped plant itself;
- on the lumped plant, the load motor's torque estimated as unknown: the gain of τ̂_ext on
  it (the slope with the means removed), the correlation and the means.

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

from aalto_bench import DATA, FULL_COLUMNS, FULL_LOAD, RUNS, write_bench, write_runs  # noqa: E402

from flexsense import EstimateOptions, IdentifyOptions, estimate_log, read_log  # noqa: E402
from flexsense.errors import FlexsenseError  # noqa: E402
from flexsense.io import load_plant  # noqa: E402
from flexsense.io.merge import JoinSpec  # noqa: E402
from flexsense.pipeline import identify_log  # noqa: E402
from flexsense.plant import lump_chain  # noqa: E402

FREE = ("stiffness_3", "damping_3")


def regression(log) -> tuple[float, float, float, float]:
    twist = log.sensors["position_2"] - log.sensors["position_3"]
    torque = log.sensors["shaft_torque_4"]
    affine = np.linalg.lstsq(np.column_stack([twist, np.ones_like(twist)]), torque, rcond=None)[0]
    sos = scipy.signal.butter(4, [10.0, 30.0], btype="band", fs=log.fs, output="sos")
    tb, qb = scipy.signal.sosfiltfilt(sos, twist), scipy.signal.sosfiltfilt(sos, torque)
    return (float(torque.mean() / twist.mean()), float(affine[0]), float(tb @ qb / (tb @ tb)),
            float(np.corrcoef(tb, qb)[0, 1]))


#: The lumped plant's columns (``flexsense lump bench_full.toml --fs 1000 --keep
#: position_7,position_14,position_21,load_torque_21``; the transducer read as spring 2's).
LUMPED = {"second encoder": "position_2", "fourth encoder": "position_3",
          "fifth encoder": "position_4", "upper torque sensor": "shaft_torque_2"}


def _smoother(plant, log, sensor: str) -> str:
    try:
        est = estimate_log(plant, log, EstimateOptions("smoother"))
    except FlexsenseError as exc:
        return f"refused: {exc}"
    got = est.summary["sensors"][sensor]
    warned = sorted({w.code for w in est.summary.get("warnings", [])})
    return (f"NRMSE {got['nrmse']:.3f} ({got['nrmse_varying']:.3f} without the means), "
            f"corr {got['correlation']:.3f}" + (f", warnings: {', '.join(warned)}" if warned
                                               else ""))


def load_gain(plant, out: Path, r: int) -> str:
    """The load motor's torque estimated as unknown (a truth column) on the lumped plant:
    the slope of τ̂_ext on it with the means removed (its gain), the correlation, and the
    means (the part the encoders' static twist does not resolve)."""
    log = read_log(out / f"gain_sensors{r}.csv", join=JoinSpec(str(out / f"gain_motor{r}.csv")),
                   truth=True)
    est = estimate_log(plant, log, EstimateOptions("smoother"))
    keep = slice(500, -500)  # the smoother's ends
    tau, truth = est.columns["tau_ext"][keep], est.truth[keep]
    gain = np.cov(tau, truth)[0, 1] / np.var(truth, ddof=1)
    return (f"gain {gain:.3f}, corr {np.corrcoef(tau, truth)[0, 1]:.3f}, mean "
            f"{tau.mean():.2f} vs {truth.mean():.2f} N m")


def lumped_logs(out: Path):
    """The plant flexsense lumps from the unlumped description, and the runs written once
    for it (the load known, and the load as a truth) and for the unlumped one."""
    full = load_plant(out / "bench_full.toml")
    lumped = lump_chain(full, 1000.0 * np.pi, keep_masses=(7, 14, 21)).plant
    write_runs(out, LUMPED, "load_torque_4", prefix="auto_")
    write_runs(out, {k: v for k, v in LUMPED.items() if v.startswith("position")},
               "true_tau_ext_4", prefix="gain_")
    write_runs(out, FULL_COLUMNS, FULL_LOAD, prefix="full_")
    return full, lumped


def lumped_cells(out: Path, r: int, full, lumped) -> list[str]:
    """The smoother on the plant flexsense lumped and on the unlumped one, run r, and the
    load's gain on the lumped one."""
    cells = [load_gain(lumped, out, r)]
    for plant, prefix, sensor in ((lumped, "auto_", "shaft_torque_2"),
                                  (full, "full_", "shaft_torque_9")):
        log = read_log(out / f"{prefix}sensors{r}.csv",
                       join=JoinSpec(str(out / f"{prefix}motor{r}.csv")))
        cells.append(_smoother(plant, log, sensor))
    return cells


def main() -> None:
    if not DATA.is_dir():
        print(f"skipped: {DATA} is absent")
        return
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        write_bench(out)
        plant = load_plant(out / "bench.toml")
        full, lumped = lumped_logs(out)
        print("| run | static | affine | 10-30 Hz (corr) | fit, every sensor: k, c, σ_k, time |"
              " fit, position_3 + shaft_torque_4 | smoother shaft_torque_4 |"
              " load unknown, lumped: gain | smoother, lumped by flexsense | smoother, unlumped |")
        print("|---|---|---|---|---|---|---|---|---|---|")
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
            cells.append(_smoother(plant, log, "shaft_torque_4"))
            cells += lumped_cells(out, r, full, lumped)
            print(f"| {r} | {static:.2f} | {affine:.2f} | {band:.2f} ({corr:.3f}) | "
                  + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
