"""The causal filter's torque model tuned to the smoother's hindsight
(``flexsense.observers.hindsight``): against the simulator's truth where it is adopted
(torques that jump and hold), kept out where it gains little, its record and warnings,
and the real EMPS pulses."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.io
from conftest import EMPS

from flexsense import (
    Actuator,
    EstimateOptions,
    Measurement,
    Plant,
    PositionLoop,
    SteadyStateKalman,
    estimate_log,
    kalman_design,
    log_from_simulation,
    multisine,
    preset,
    simulate,
)
from flexsense.dsp import friction_sign
from flexsense.io import Log
from flexsense.observers.hindsight import hindsight_cost
from flexsense.observers.tuning import SearchRows
from flexsense.pipeline import estimation
from flexsense.pipeline.from_log import MIN_HINDSIGHT_RATIO
from flexsense.pipeline.plausibility import tuning_warnings

TRUE = preset("table1")


def _log(torque: np.ndarray, meas: Measurement = Measurement()) -> Log:
    external = np.column_stack([np.zeros((torque.size, TRUE.n_masses - 1)), torque])
    run = simulate(TRUE, multisine(20.0, 1000.0, 0.05, (1.0, 30.0)), 1000.0, seed=3,
                   measurement=meas, external=external,
                   loop=PositionLoop.for_plant(TRUE, velocity_bias=5.0))
    return log_from_simulation(run, encoder_resolution=meas.encoder_resolution)


def _likelihood_alone(monkeypatch, log: Log) -> float:
    """The causal NRMSE with the hindsight's search not run (the likelihood's design)."""
    with monkeypatch.context() as m:
        m.setattr(estimation, "tuned_to_hindsight", lambda *args, **kwargs: None)
        return estimate_log(TRUE, log, EstimateOptions("kalman")).summary["nrmse"]["tau_ext"]


def test_a_torque_step_is_followed_as_the_smoother_sees_it(monkeypatch):
    """0.05 N·m from 8 s on the last mass: measured causal NRMSE 0.0699 tuned to the
    smoother (the random walk), 0.1546 by the likelihood alone (the double-integrated
    walk, lagging the step); the distance to the smoother 2.40 times smaller."""
    t = np.arange(20_000) / 1000.0
    log = _log(0.05 * (t >= 8.0))
    est = estimate_log(TRUE, log, EstimateOptions("kalman"))
    tuning = est.summary["tuning"]
    assert tuning["source"] == "hindsight" and tuning["kind"] == "random-walk"
    assert est.summary["torque_model"]["source"] == "hindsight"
    assert len(est.summary["torque_model"]["hindsight_rms"]) == 3
    assert tuning["likelihood_rms"] / tuning["hindsight_rms"] == pytest.approx(2.40, abs=0.1)
    kept = "default (the likelihood's optimum gains less than 0.01 per sample)"
    # the smoother it follows: its kind's default intensity, as --method smoother has it
    assert tuning["reference"]["kind"] == "integrated-random-walk"
    assert tuning["reference"]["source"] == kept
    assert tuning["likelihood"]["source"] == kept  # the likelihood's design it replaced
    assert est.summary["nrmse"]["tau_ext"] < 0.075
    assert _likelihood_alone(monkeypatch, log) > 0.15
    # the design handed back is the one that ran: its kind's one torque state
    assert est.design is not None and est.design.a.shape[0] == 2 * TRUE.n_dof + 1
    assert not [w for w in est.summary.get("warnings", []) if w.code == "tuning"]


def test_little_gain_keeps_the_likelihood_s_design(monkeypatch):
    """A slow sine with a 4096-count encoder and 5 mA current noise: the filter tuned to
    the smoother comes only 1.08 times nearer it (under the ratio of 1.5), so the
    likelihood's design is kept (NRMSE 0.0077 as without the search) and what the search
    found is recorded."""
    meas = Measurement(encoder_resolution=2 * np.pi / 4096, current_noise=5e-3)
    log = _log(0.05 * np.sin(np.arange(20_000) / 1000.0), meas)
    got = estimate_log(TRUE, log, EstimateOptions("kalman")).summary
    tuning = got["tuning"]
    assert tuning["source"] == "likelihood" and tuning["hindsight"]["adopted"] is False
    ratio = tuning["hindsight"]["likelihood_rms"] / tuning["hindsight"]["rms"]
    assert 1.0 <= ratio < MIN_HINDSIGHT_RATIO and ratio == pytest.approx(1.08, abs=0.05)
    assert got["nrmse"]["tau_ext"] == _likelihood_alone(monkeypatch, log)


def test_the_smoother_and_a_given_intensity_are_not_tuned_to_hindsight():
    t = np.arange(20_000) / 1000.0
    log = _log(0.05 * (t >= 8.0))
    smooth = estimate_log(TRUE, log, EstimateOptions("smoother")).summary["tuning"]
    assert smooth["source"].startswith("default (") and "hindsight" not in smooth
    fixed = estimate_log(TRUE, log, EstimateOptions("kalman", torque_intensity=1.0)).summary
    assert "tuning" not in fixed


def test_the_cost_is_the_mean_square_of_the_gap():
    """hindsight_cost against the same filter run by hand, and inf for a reference of
    NaN (never chosen)."""
    log = _log(0.05 * np.sin(np.arange(20_000) / 1000.0))[:3000]
    design = kalman_design(TRUE, log.dt)
    sign = friction_sign(log.position, log.dt, TRUE.observer.g_ref, causal=True)
    ref = 0.01 * np.cos(np.arange(3000) / 300.0)
    tau = SteadyStateKalman(TRUE, design).run(log.current, log.position, sign).tau_ext[:, 0]
    want = float(np.mean((tau[200:] - ref[200:]) ** 2))
    rows = SearchRows(log.current, log.position, sign)
    got = hindsight_cost(TRUE, design, rows, ref, skip=200)
    assert got == pytest.approx(want, rel=1e-12)
    assert hindsight_cost(TRUE, design, rows, ref * np.nan) == math.inf


def test_the_warnings_of_a_hindsight_tuning_are_the_smoother_s():
    """The causal filter follows the smoother: the smoother's innovations are checked
    (their message says so), and a search that ends at its edge is said."""
    record = {"source": "hindsight", "at_search_edge": True,
              "reference": {"source": "likelihood", "innovation_whiteness": -0.9,
                            "at_search_edge": False, "designs": [25, 25]}}
    got = [str(w) for w in tuning_warnings(record)]
    assert got[0].startswith("tuning: the smoother the causal filter is tuned to: the "
                             "filter's innovations alternate in sign (lag-1 autocorrelation "
                             "-0.90)")
    assert got[1] == ("tuning: the causal filter's intensity nearest the smoother's estimate "
                      "lies at the edge of its search; give --torque-intensity")
    record["reference"]["innovation_whiteness"], record["at_search_edge"] = -0.2, False
    assert tuning_warnings(record) == []


@pytest.mark.skipif(not (EMPS / "DATA_EMPS_PULSES.mat").exists(),
                    reason=f"EMPS data not found at {EMPS} (the shared data folder is absent)")
def test_the_emps_pulses_causal_with_defaults():
    """The real rig, the published axis, no option: measured RMS error 5.46 % of the
    175.75 N pulse tuned to the smoother (the random walk), 13.98 % by the likelihood
    alone; mean on the pulses −0.16 %."""
    d = scipy.io.loadmat(EMPS / "DATA_EMPS_PULSES.mat")
    t, qm, vir = (d[k].ravel() for k in ("t", "qm", "vir"))
    gtau = float(d["gtau"].ravel()[0])
    pulses = d["pulses_N"].ravel()
    truth = gtau * pulses
    plant = Plant(Actuator(95.0265, gtau, 203.957, 20.3515, offset=-3.16994))
    log = Log(t, vir - pulses, qm, current_timing="sampled", truth={"tau_ext_0": truth})
    est = estimate_log(plant, log, EstimateOptions("kalman"))
    assert est.summary["tuning"]["source"] == "hindsight"
    tau = est.columns["tau_ext"]
    assert np.mean(tau[truth > 0]) == pytest.approx(175.75, rel=0.005)
    assert np.sqrt(np.mean((tau[100:-100] - truth[100:-100]) ** 2)) / 175.75 < 0.058
