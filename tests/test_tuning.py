"""The torque model's intensity by the innovations' likelihood (issue 16, Deliver 2):
``torque_intensity="auto"`` (``--torque-intensity auto``), opt-in."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.io
from conftest import EMPS

from flexsense import (
    EstimateOptions,
    PositionLoop,
    estimate_log,
    log_from_simulation,
    multisine,
    preset,
    simulate,
)
from flexsense.plant import TorqueProfile

TRUE = preset("table1")


@pytest.fixture(scope="module")
def slow_torque():
    """0.05 N·m sin(t) on mass 3 at 5 rad/s, 20 s."""
    run = simulate(TRUE, multisine(20.0, 1000.0, 0.05, (1.0, 30.0)), 1000.0, seed=3,
                   external=[TorqueProfile(3, "sine", 0.05, 1.0)],
                   loop=PositionLoop.for_plant(TRUE, velocity_bias=5.0))
    return log_from_simulation(run)


def test_auto_is_deterministic_and_reported(slow_torque):
    """Same log, same intensity to the last bit; the summary says what was chosen. Measured
    NRMSE with auto / the per-kind default: smoother 0.0005 / 0.0006, causal 0.0071 /
    0.0099."""
    runs = [estimate_log(TRUE, slow_torque, EstimateOptions("kalman", torque_intensity="auto"))
            for _ in range(2)]
    assert runs[0].summary["tuning"] == runs[1].summary["tuning"]
    tuning = runs[0].summary["tuning"]
    assert tuning["unit"] == "N^2 m^2/s^5" and not tuning["at_search_edge"]
    default = estimate_log(TRUE, slow_torque, EstimateOptions("kalman")).summary
    assert runs[0].summary["nrmse"]["tau_ext"] < 0.8 * default["nrmse"]["tau_ext"]
    smooth = estimate_log(TRUE, slow_torque, EstimateOptions("smoother", torque_intensity="auto"))
    assert smooth.summary["nrmse"]["tau_ext"] < 0.001


def test_a_log_too_short_to_tune_falls_back_with_a_warning(slow_torque):
    short = slow_torque[:150]
    got = estimate_log(TRUE, short, EstimateOptions("smoother", torque_intensity="auto")).summary
    assert "tuning" not in got
    assert any(w.startswith("tuning: not done (tuning: the log has 150 samples")
               and "default intensity used" in w for w in got["warnings"])


@pytest.mark.skipif(not (EMPS / "DATA_EMPS_PULSES.mat").exists(),
                    reason=f"EMPS data not found at {EMPS} (the shared data folder is absent)")
def test_emps_pulses_with_auto_and_no_other_option(cli, tmp_path):
    """The real rig, the published axis, `--torque-intensity auto` and nothing else (no
    encoder quantum, no current noise, the smoother's default kind): mean 175.17 N
    (−0.33 %) and RMS error 4.14 % of the pulse (the inverse-dynamics baseline 6.4 %; with
    the defaults 50 %)."""
    d = scipy.io.loadmat(EMPS / "DATA_EMPS_PULSES.mat")
    t, qm, vir = (d[k].ravel() for k in ("t", "qm", "vir"))
    gtau = float(d["gtau"].ravel()[0])
    pulses = d["pulses_N"].ravel()
    log = tmp_path / "pulses.csv"
    np.savetxt(log, np.column_stack([t, vir - pulses, qm, gtau * pulses]), delimiter=",",
               header="t,vir,qm,true_tau_ext_0", comments="", fmt="%.17g")
    plant = tmp_path / "emps.toml"
    plant.write_text(f"[actuator]\ninertia = 95.0265\ntorque_constant = {gtau!r}\n"
                     f"viscous_friction = 203.957\ncoulomb_friction = 20.3515\n"
                     f"offset = -3.16994\n")
    out = tmp_path / "est.csv"
    r = cli("estimate", "--plant", plant, log, "--columns", "time=t,current=vir,position=qm",
            "--current-timing", "sampled", "--method", "smoother", "--torque-intensity", "auto",
            "--out", out)
    assert r.code == 0, r.err
    est = np.loadtxt(out, delimiter=",", skiprows=1)[:, -3]
    truth = gtau * pulses
    assert np.mean(est[truth > 0]) == pytest.approx(175.75, rel=0.03)
    rms = np.sqrt(np.mean((est[100:-100] - truth[100:-100]) ** 2)) / 175.75
    assert rms < 0.064, rms
