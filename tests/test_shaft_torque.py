"""Torque transducers on the chain's shafts (issue 14, third part): the simulator writes
``shaft_torque_i`` on request, and ``estimate`` compares its estimate of that shaft's
torque with the measured one — the check a bench engineer makes first."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pyarrow.csv as pa_csv
import pytest

from flexsense import EstimateOptions, estimate_log, log_from_simulation, preset
from flexsense.dsp import chunked
from flexsense.errors import ConfigError
from flexsense.io import open_log, read_log, write_log, write_table
from flexsense.observers import comparison_window
from flexsense.plant import interaction_run

PLANT = preset("table1")


def test_the_simulated_shaft_torque_of_spring_1_is_the_reflected_torque():
    run = interaction_run(PLANT, 2.0, n_samples=3000)
    shafts = run.shaft_torques()
    assert shafts.shape == (3000, 3)
    np.testing.assert_allclose(shafts[:, 0], run.tau_ref, rtol=0, atol=1e-15)
    with pytest.raises(ConfigError, match="'shaft_torque_4' is not a torque transducer"):
        log_from_simulation(run, sensors=["shaft_torque_4"])


@pytest.mark.parametrize("frequency", [1.0, 5.0])
def test_the_smoother_s_shaft_torques_match_the_transducers(frequency):
    """Measured at 1 / 2 / 5 rad/s: NRMSE 0.0071 / 0.0058 / 0.0049 (shaft 1) and 0.0026 /
    0.0008 / 0.0007 (shaft 3), correlation 1.0000; the Kalman filter 0.012-0.033. The
    issue's bound is 0.03; here 0.01."""
    log = log_from_simulation(interaction_run(PLANT, frequency, n_samples=20_000),
                              sensors=["shaft_torque_1", "shaft_torque_3"])
    est = estimate_log(PLANT, log, EstimateOptions("smoother"))
    for name in ("shaft_torque_1", "shaft_torque_3"):
        check = est.summary["sensors"][name]
        assert check["nrmse"] < 0.01 and check["correlation"] > 0.9999, (name, check)
        assert name in est.columns
    assert "shaft_torque_2" not in est.columns  # only the shafts the log measures


def test_cli_simulate_writes_and_estimate_compares_the_transducer(cli, tmp_path):
    log, out = tmp_path / "run.csv", tmp_path / "est.csv"
    r = cli("simulate", "--plant", "table1", "--signal", "multisine", "--duration", "8",
            "--fs", "1000", "--amplitude", "0.05", "--loop", "position", "--ext-torque",
            "3:sine:0.05:2", "--sensors", "shaft_torque_2", "--out", log)
    assert r.code == 0, r.err
    assert "shaft_torque_2" in read_log(log).sensors
    r = cli("estimate", "--plant", "table1", log, "--method", "smoother", "--out", out, "--json")
    assert r.code == 0, r.err
    check = json.loads(r.out)["sensors"]["shaft_torque_2"]
    assert check["nrmse"] < 0.02 and check["correlation"] > 0.999
    table = pa_csv.read_csv(out)
    assert "shaft_torque_2" in table.column_names


def test_a_transducer_on_a_spring_the_plant_lacks_is_one_line(cli, tmp_path):
    log, out = tmp_path / "run.csv", tmp_path / "est.csv"
    five = log_from_simulation(interaction_run(preset("five-mass"), 2.0, n_samples=3000),
                               sensors=["shaft_torque_5"])
    write_table(log, {"time": five.time, "current": five.current, "position": five.position,
                      "shaft_torque_5": five.sensors["shaft_torque_5"]})
    r = cli("estimate", "--plant", "table1", log, "--method", "smoother", "--out", out)
    assert r.code == 3
    assert len(r.err.strip().splitlines()) == 1
    assert "'shaft_torque_5' is not a torque transducer of this plant" in r.err
    assert not out.exists()
    r = cli("simulate", "--plant", "table1", "--signal", "multisine", "--duration", "1",
            "--fs", "1000", "--sensors", "shaft_torque_9", "--out", log)
    assert r.code == 3 and "its springs and chain masses are 1..3" in r.err


def test_the_paper_method_says_it_does_not_compare_shaft_torques(tmp_path):
    log = log_from_simulation(interaction_run(PLANT, 2.0, n_samples=6000), sensors=["shaft_torque_1"])
    est = estimate_log(PLANT, log, EstimateOptions("paper"))
    assert "sensors" not in est.summary
    assert any(w.code == "sensors" and "does not estimate shaft torques" in w.message
               for w in est.summary["warnings"])


def test_a_spooled_log_carries_its_transducers(tmp_path, monkeypatch):
    log = log_from_simulation(interaction_run(PLANT, 2.0, n_samples=8000), sensors=["shaft_torque_1"])
    path = tmp_path / "run.parquet"
    write_log(path, log)
    whole = estimate_log(PLANT, read_log(path), EstimateOptions("kalman"))
    monkeypatch.setattr(chunked, "SPILL_ROWS", 64)
    with open_log(path) as spooled:
        part = estimate_log(PLANT, spooled, EstimateOptions("kalman"), chunk=997)
    assert part.summary["sensors"]["shaft_torque_1"]["nrmse"] == pytest.approx(
        whole.summary["sensors"]["shaft_torque_1"]["nrmse"], rel=1e-10)
    np.testing.assert_allclose(part.columns["shaft_torque_1"], whole.columns["shaft_torque_1"],
                               rtol=0, atol=1e-12 * np.max(np.abs(whole.columns["shaft_torque_1"])))


def test_a_transducer_with_its_noise_given_is_fused():
    """A transducer with 2 mN m of white noise on shaft 3, Fig. 4 at 5 rad/s. Measured
    τ̂_ext NRMSE, Kalman filter: compared only 0.0588, fused (σ given) 0.0277 (2 rad/s:
    0.0284 → 0.0260); the smoother gets worse, 0.0023 → 0.0055 (its torque model, tuned for
    the motor encoder, now follows the transducer's noise)."""
    import dataclasses
    from types import MappingProxyType

    log = log_from_simulation(interaction_run(PLANT, 5.0, n_samples=20_000),
                              sensors=["shaft_torque_3"])
    noise = np.random.default_rng(0).normal(0.0, 0.002, log.n_samples)
    noisy = dataclasses.replace(log, sensors=MappingProxyType(
        {"shaft_torque_3": log.sensors["shaft_torque_3"] + noise}))
    only = estimate_log(PLANT, noisy, EstimateOptions("kalman")).summary
    fused = estimate_log(PLANT, noisy, EstimateOptions("kalman", transducer_noise=0.002)).summary
    assert not only["transducers_fused"] and fused["transducers_fused"]
    assert only["nrmse"]["tau_ext"] > 0.05 and fused["nrmse"]["tau_ext"] < 0.035
    with pytest.raises(ConfigError, match="transducer_noise: the torque transducers on springs"):
        from flexsense import kalman_design
        kalman_design(PLANT, 1e-3, transducers=(3,))


def test_every_figure_of_accuracy_also_without_its_mean_and_the_band_s_coverage():
    """The summary's NRMSE with the means removed and the ±2σ band's share of samples
    holding the truth, against numpy's own over the comparison window of the estimate's
    columns (to 1e-9); a constant offset added to a shaft's transducer moves its NRMSE and
    leaves the mean-removed one as it was."""
    log = log_from_simulation(interaction_run(PLANT, 2.0, n_samples=8000),
                              sensors=["shaft_torque_1"])
    est = estimate_log(PLANT, log, EstimateOptions("kalman"))
    win = comparison_window(log.n_samples, log.dt, est.summary["bandwidth"])
    truth, got = est.truth[win], est.columns["tau_ext"][win]
    error = got - truth
    varying = np.std(error) / np.std(truth)
    assert est.summary["nrmse_varying"]["tau_ext"] == pytest.approx(varying, rel=1e-9)
    lo, hi = est.columns["tau_ext_lo"][win], est.columns["tau_ext_hi"][win]
    held = np.mean((lo <= truth) & (truth <= hi))
    assert est.summary["band_coverage"]["tau_ext"] == pytest.approx(held, rel=1e-12)
    offset = dataclasses.replace(log, sensors={"shaft_torque_1": log.sensors["shaft_torque_1"]
                                               + 0.05})
    moved = estimate_log(PLANT, offset, EstimateOptions("kalman")).summary["sensors"]
    plain = est.summary["sensors"]["shaft_torque_1"]
    assert moved["shaft_torque_1"]["nrmse"] > 2 * plain["nrmse"]
    assert moved["shaft_torque_1"]["nrmse_varying"] == pytest.approx(
        plain["nrmse_varying"], rel=1e-6)
