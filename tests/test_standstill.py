"""The friction at rest (issue 29, Deliver 2): while the motor's encoder does not count,
its Coulomb friction is any torque in [−F_c, F_c], which the motor side cannot tell from
a load, and the estimate's band says so. Logs from the verdict corpus's rig (benchmarks/rig.py: Karnopp stiction with a
breakaway at twice F_c, which flexsense's model does not have): Table I's chain excited
for 5 s, held by a current below the breakaway for 5 s, excited again."""

from __future__ import annotations

import dataclasses
import importlib
import sys
from pathlib import Path

import numpy as np
import pytest

from flexsense import EstimateOptions, estimate_log, log_from_simulation, preset
from flexsense.io import read_log, write_table
from flexsense.pipeline.standstill import rest_seconds
from flexsense.plant import interaction_run

REPO = Path(__file__).resolve().parents[1]


def _corpus():
    sys.path.insert(0, str(REPO / "benchmarks"))
    try:
        return importlib.import_module("bench_verdicts"), importlib.import_module("rig")
    finally:
        sys.path.pop(0)


def _held_run(tmp_path, load: float, holding: np.ndarray):
    bench, rigs = _corpus()
    rig = dataclasses.replace(bench.TABLE1, f_s=0.004)  # breakaway 2 F_c
    u = bench.multisine(15.0, bench.FS, 0.15, (1.0, 30.0))
    u[5000:10000] = holding
    cols = rigs.run(rig, u, bench.FS, seed=1,
                    external=lambda t: [0.0, 0.0, load if 4.99 <= t < 10.0 else 0.0])
    write_table(tmp_path / "held.csv", cols)
    est = estimate_log(bench.plant_of(bench.TABLE1), read_log(tmp_path / "held.csv"),
                       EstimateOptions("smoother"))
    return est, cols["true_tau_ext_3"], 0.0406 * cols["current"]


def test_a_motor_held_by_its_friction_is_inside_the_band(tmp_path):
    """No external torque; 0.8 F_c of current, its sign switched every 2.2 s, holds the
    motor. The smoother's estimate there is the holding torque (a phantom 0.33 of the
    motor torque's RMS: the point estimate stays the model's, module notes of
    ``pipeline.standstill``); its band, widened by F_c at rest, holds the true zero on
    91.7 % of the samples (56 % before; the issue's goal at least 90 %)."""
    holding = 0.8 * 0.002 / 0.0406 * np.sign(np.sin(np.arange(5000) / 700.0))
    est, truth, motor = _held_run(tmp_path, 0.0, holding)
    lo, hi = est.columns["tau_ext_lo"], est.columns["tau_ext_hi"]
    assert np.mean((lo <= 0) & (0 <= hi)) >= 0.90
    rest = est.summary["standstill"]
    assert rest["friction_range"] == pytest.approx(0.002) and 0.45 < rest["share"] < 0.6


def test_a_load_held_at_rest_is_estimated_and_its_band_excludes_zero(tmp_path):
    """6 mN·m on mass 3 for the 5 s, the motor's current holding it (three times F_c):
    the estimate over the hold averages 6.11 mN·m (+1.8 %), and its widened band holds
    the true load on every sample of the hold and excludes zero."""
    holding = -0.006 / 0.0406 + 0.5 * 0.002 / 0.0406 * np.sign(np.sin(np.arange(5000) / 700.0))
    est, truth, _ = _held_run(tmp_path, 0.006, holding)
    tau, lo, hi = (est.columns[c][5500:9500] for c in ("tau_ext", "tau_ext_lo", "tau_ext_hi"))
    load = truth[5500:9500]
    assert tau.mean() == pytest.approx(0.006, rel=0.05)
    assert np.all((lo <= load) & (load <= hi)) and np.all(lo > 0)


def test_a_moment_s_stick_while_the_chain_swings_is_not_rest():
    """A slow 0.5 Hz current reverses the motor, which sticks for a moment at each
    reversal while the chain swings on and the model carries it through: the rest needs
    a quarter period of the chain's slowest mode either side (34 ms for Table I), so
    0.05 % of the samples are taken as at rest (0.44 % at a 20 ms criterion), and the
    estimate holds its accuracy (NRMSE 0.00099)."""
    plant = preset("table1")
    assert rest_seconds(plant) == pytest.approx(0.0344, abs=5e-4)
    t = np.arange(20_000) / 1000.0
    log = log_from_simulation(interaction_run(plant, 2.0, n_samples=t.size,
                                              current=0.05 * np.sin(2 * np.pi * 0.5 * t)))
    summary = estimate_log(plant, log, EstimateOptions("smoother")).summary
    assert summary["nrmse"]["tau_ext"] < 0.0015
    assert summary["standstill"]["share"] < 0.001
