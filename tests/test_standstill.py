"""The friction at rest (issue 29, Deliver 2): while the motor's encoder does not count,
its Coulomb friction is any torque in [−F_c, F_c], which the motor side cannot tell from
a load; the estimate's band says so, and its point estimate claims no more change than
the friction's range forces. Logs from the verdict corpus's rig (benchmarks/rig.py: Karnopp stiction with a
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


def _held_run(tmp_path, load: float, holding: np.ndarray, *, start: float = 4.99,
              method: str = "smoother"):
    bench, rigs = _corpus()
    rig = dataclasses.replace(bench.TABLE1, f_s=0.004)  # breakaway 2 F_c
    u = bench.multisine(15.0, bench.FS, 0.15, (1.0, 30.0))
    u[5000:10000] = holding
    cols = rigs.run(rig, u, bench.FS, seed=1,
                    external=lambda t: [0.0, 0.0, load if start <= t < 10.0 else 0.0])
    write_table(tmp_path / "held.csv", cols)
    est = estimate_log(bench.plant_of(bench.TABLE1), read_log(tmp_path / "held.csv"),
                       EstimateOptions(method))
    return est, cols["true_tau_ext_3"], 0.0406 * cols["current"]


def _rms(x):
    return float(np.sqrt(np.mean(np.square(x))))


def test_a_motor_held_by_its_friction_is_not_read_as_an_external_torque(tmp_path):
    """No external torque; 0.8 F_c of current, its sign switched every 2.2 s, holds the
    motor. The smoother carries its estimate through the rest as the least-varying torque
    the friction's range allows (module notes of ``pipeline.standstill``): over the hold
    the phantom is 0.235 of the motor torque's RMS (0.53 with the model's estimate there),
    over the run 0.190 (0.33; the issue's goal 0.15 is not met: the rest of it is the
    rig's stiction while the motor moves, which the model does not have); the band, widened
    by F_c at rest, holds the true zero on 95.9 % of the samples (91.7 %)."""
    holding = 0.8 * 0.002 / 0.0406 * np.sign(np.sin(np.arange(5000) / 700.0))
    est, truth, motor = _held_run(tmp_path, 0.0, holding)
    tau, lo, hi = (est.columns[c] for c in ("tau_ext", "tau_ext_lo", "tau_ext_hi"))
    assert _rms(tau[5000:10000]) / _rms(motor) == pytest.approx(0.235, abs=0.03)
    assert _rms(tau) / _rms(motor) == pytest.approx(0.190, abs=0.02)
    assert np.mean((lo <= 0) & (0 <= hi)) >= 0.94
    rest = est.summary["standstill"]
    assert rest["friction_range"] == pytest.approx(0.002) and 0.6 < rest["share"] < 0.7
    assert rest["carried"] == "taut string"
    assert not [w for w in est.summary.get("warnings", ()) if w.code == "encoder_stuck"]


def test_a_load_held_at_rest_shows_and_its_band_excludes_zero(tmp_path):
    """6 mN·m on mass 3 from the moment the motor is held (10 ms before), its current
    holding it (three times F_c). At rest the motor side cannot tell the load from the
    friction: the least-varying torque from the zero before the hold to the zero after it
    keeps to the band's edge nearest them, and averages 5.27 mN·m (−12 %); the band holds
    the true load on every sample of the hold and excludes zero."""
    holding = -0.006 / 0.0406 + 0.5 * 0.002 / 0.0406 * np.sign(np.sin(np.arange(5000) / 700.0))
    est, truth, _ = _held_run(tmp_path, 0.006, holding)
    tau, lo, hi = (est.columns[c][5500:9500] for c in ("tau_ext", "tau_ext_lo", "tau_ext_hi"))
    load = truth[5500:9500]
    assert tau.mean() / 0.006 - 1 == pytest.approx(-0.122, abs=0.03)
    assert np.all((lo <= load) & (load <= hi)) and np.all(lo > 0)


@pytest.mark.parametrize("method", ["smoother", "kalman"])
def test_a_load_measured_before_the_rest_is_carried_through_it(tmp_path, method):
    """The same load from 2 s on, while the motor still moves: both the smoother (taut
    string) and the causal filter (play operator) carry it through the hold, their mean
    over it 0.00 % and +0.01 % off."""
    holding = -0.006 / 0.0406 + 0.5 * 0.002 / 0.0406 * np.sign(np.sin(np.arange(5000) / 700.0))
    est, _, _ = _held_run(tmp_path, 0.006, holding, start=2.0, method=method)
    assert est.columns["tau_ext"][5500:9500].mean() == pytest.approx(0.006, rel=0.005)
    assert est.summary["standstill"]["carried"] == {"smoother": "taut string",
                                                    "kalman": "play"}[method]


def test_a_moment_s_stick_while_the_chain_swings_is_not_rest():
    """A slow 0.5 Hz current reverses the motor, which sticks for a moment at each
    reversal while the chain swings on and the model carries it through: the rest needs
    a quarter period of the chain's slowest mode either side (34 ms for Table I), so
    0.4 % of the samples are taken as still (the rests by that criterion, widened to the
    encoder's counts either side; 2.0 % at a 20 ms criterion), and the estimate holds its
    accuracy (NRMSE 0.00099)."""
    plant = preset("table1")
    assert rest_seconds(plant) == pytest.approx(0.0344, abs=5e-4)
    t = np.arange(20_000) / 1000.0
    log = log_from_simulation(interaction_run(plant, 2.0, n_samples=t.size,
                                              current=0.05 * np.sin(2 * np.pi * 0.5 * t)))
    summary = estimate_log(plant, log, EstimateOptions("smoother")).summary
    assert summary["nrmse"]["tau_ext"] < 0.0015
    assert summary["standstill"]["share"] < 0.006
