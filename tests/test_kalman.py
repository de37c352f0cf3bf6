"""Augmented-state Kalman filter and RTS smoother against simulator truth."""

import numpy as np
import pytest
import scipy.io
from conftest import EMPS

from flexsense import PositionLoop, TorqueProfile, preset, simulate
from flexsense.dsp import friction_sign
from flexsense.errors import DataError
from flexsense.excitation import multisine
from flexsense.ident import identify_actuator, identify_chain_model
from flexsense.io import Log
from flexsense.observers import (
    SteadyStateKalman,
    TorqueModel,
    kalman_design,
    kalman_filter,
    rts_smoother,
)
from flexsense.plant import interaction_run, starting_guess

FS, DT = 1000.0, 1e-3


def fig4(plant, freq, n=20000, seed=1):
    res = interaction_run(plant, freq, n_samples=n, seed=seed)
    sign = friction_sign(res.position, DT, 100.0, causal=False)
    return res, sign


def nrmse(est, truth, edge=2000):
    sl = slice(edge, truth.size - edge)
    return float(np.sqrt(np.mean((est[sl] - truth[sl]) ** 2) / np.mean(truth[sl] ** 2)))


def test_streaming_equals_batch_and_matches_the_time_varying_filter():
    p = preset("table1")
    res, sign = fig4(p, 3.0, n=10000)
    d = kalman_design(p, DT)
    f = SteadyStateKalman(p, d)
    batch = f.run(res.current, res.position, sign).states
    f.reset()
    steps = np.array([f.step(i, q, s) for i, q, s in zip(res.current, res.position, sign)])
    scale = np.abs(batch).max(axis=0)
    assert np.max(np.abs(steps - batch) / scale) < 1e-12
    tv = kalman_filter(p, d, res.current, res.position, sign).states
    # once the time-varying covariance has converged the two filters coincide
    assert np.max(np.abs(tv[5000:] - batch[5000:]) / scale) < 1e-6


@pytest.mark.parametrize("freq", [1.0, 3.0, 5.0])
def test_smoother_nrmse_true_parameters(freq):
    p = preset("table1")
    res, sign = fig4(p, freq)
    est = rts_smoother(p, kalman_design(p, DT), res.current, res.position, sign)
    # measured 0.0014-0.0028 over the three frequencies; bound the worst plus 40 %
    assert nrmse(est.tau_ext[:, 0], res.tau_ext[:, 2]) <= 0.004
    # the ±2σ band holds the truth most of the time
    inside = np.abs(est.tau_ext[2000:-2000, 0] - res.tau_ext[2000:-2000, 2]) <= 2 * est.tau_ext_std[0]
    assert inside.mean() > 0.9


@pytest.mark.slow
def test_smoother_with_identified_parameters():
    true = preset("table1")
    # experiment 1 on the unloaded motor, experiment 2 (model method) on a broadband log
    act = preset("table1-actuator")
    r1 = simulate(act, multisine(20, FS, 0.3, (1.0, 50.0)), FS, loop=PositionLoop.for_plant(act), seed=3)
    a = identify_actuator(act, Log(r1.time, r1.current, r1.position)).plant.actuator
    start = starting_guess(true, a)
    r2 = simulate(true, multisine(15, FS, 0.3, (1.0, 300.0)), FS,
                  loop=PositionLoop.for_plant(true, velocity_bias=80.0), seed=4)
    ident = identify_chain_model(start, Log(r2.time[3000:], r2.current[3000:],
                                                   r2.position[3000:])).plant
    res, sign = fig4(true, 2.0)
    est = rts_smoother(ident, kalman_design(ident, DT), res.current, res.position, sign)
    assert nrmse(est.tau_ext[:, 0], res.tau_ext[:, 2]) <= 0.0045  # measured 0.0030, +50 %


def test_smoother_torque_step_settles_fast_without_overshoot():
    # a contact: 0.05 N·m step on the last mass at t = 3 s
    p = preset("table1")
    amp, t0 = 0.05, 3.0
    res = simulate(p, np.zeros(6000), FS, loop=PositionLoop.for_plant(p), seed=1,
                   external=[TorqueProfile(3, "step", amp, t0)])
    sign = friction_sign(res.position, DT, 100.0, causal=False)
    est = rts_smoother(p, kalman_design(p, DT), res.current, res.position, sign).tau_ext[:, 0]
    after = res.time >= t0
    outside = np.flatnonzero(after & (np.abs(est - amp) > 0.02 * amp))
    settle = res.time[outside[-1]] - t0 if outside.size else 0.0
    assert settle < 0.2
    assert (est[after].max() - amp) / amp < 0.05


@pytest.mark.parametrize("freq", [1.0, 3.0, 5.0])
def test_causal_filter_with_the_double_integrated_random_walk(freq):
    # the causal filter's default model: no knowledge of the frequency
    p = preset("table1")
    res, _ = fig4(p, freq)
    sign = friction_sign(res.position, DT, 100.0, causal=True)  # causal sign
    design = kalman_design(p, DT, model=TorqueModel(kind="double-integrated-random-walk"))
    est = SteadyStateKalman(p, design).run(res.current, res.position, sign)
    # measured 0.031 / 0.034 / 0.058 at 1 / 3 / 5 rad/s (lag grows with frequency); +30 %
    assert nrmse(est.tau_ext[:, 0], res.tau_ext[:, 2]) <= 0.075


@pytest.mark.parametrize("freq", [1.0, 3.0, 5.0])
def test_causal_filter_with_a_harmonic_model_at_the_known_frequency(freq):
    p = preset("table1")
    res, _ = fig4(p, freq)
    sign = friction_sign(res.position, DT, 100.0, causal=True)  # causal sign
    design = kalman_design(p, DT, model=TorqueModel(kind="harmonic", frequency=freq))
    est = SteadyStateKalman(p, design).run(res.current, res.position, sign)
    # measured 0.0093-0.0119 over the three frequencies; bound the worst plus 35 %
    assert nrmse(est.tau_ext[:, 0], res.tau_ext[:, 2]) <= 0.016


def test_cli_torque_model_option(cli, tmp_path):
    log = tmp_path / "f.csv"
    assert cli("simulate", "--plant", "table1", "--signal", "multisine", "--amplitude", "0.01",
               "--band", "1:5", "--duration", "12", "--fs", "1000", "--loop", "position",
               "--ext-torque", "3:sine:0.05:4", "--out", log).code == 0
    r = cli("estimate", "--plant", "table1", log, "--method", "kalman", "--torque-model",
            "harmonic:4", "--json", "--out", tmp_path / "e.csv")
    assert r.code == 0, r.err
    import json
    assert json.loads(r.out)["nrmse"]["tau_ext"] <= 0.08
    r = cli("estimate", "--plant", "table1", log, "--method", "kalman", "--torque-model",
            "harmonic:-1", "--out", tmp_path / "e2.csv")
    assert r.code == 2 and "harmonic:FREQ_RAD_S" in r.err


@pytest.mark.slow
@pytest.mark.skipif(not (EMPS / "DATA_EMPS_PULSES.mat").exists(),
                    reason=f"EMPS data not found at {EMPS} (the shared data folder is absent)")
def test_emps_force_pulses_from_identified_parameters(cli, tmp_path):
    """The real rig: identify the axis from DATA_EMPS.mat, then estimate the 175.75 N
    pulses of DATA_EMPS_PULSES.mat from the force gtau (vir - pulses) and the position
    alone (the README's inverse-dynamics baseline: RMS error 6.4 % of the pulse)."""
    def csv(name, with_pulses):
        d = scipy.io.loadmat(EMPS / name)
        t, qm, vir = (d[k].ravel() for k in ("t", "qm", "vir"))
        gtau = float(d["gtau"].ravel()[0])
        cols, head = [t, vir, qm], "t,vir,qm"
        if with_pulses:
            pulses = d["pulses_N"].ravel()
            cols = [t, vir - pulses, qm, gtau * pulses]
            head += ",true_tau_ext_0"
        path = tmp_path / name.replace(".mat", ".csv")
        np.savetxt(path, np.column_stack(cols), delimiter=",", header=head, comments="",
                   fmt="%.17g")
        dq = np.abs(np.diff(qm))
        return path, gtau, float(dq[dq > 0].min())

    ident_log, gtau, quantum = csv("DATA_EMPS.mat", False)
    pulse_log, _, _ = csv("DATA_EMPS_PULSES.mat", True)
    nominal = tmp_path / "emps.toml"
    nominal.write_text(f"[actuator]\ninertia = 90.0\ntorque_constant = {gtau!r}\n")
    mapping = "time=t,current=vir,position=qm"
    r = cli("identify", "actuator", "--plant", nominal, ident_log, "--columns", mapping,
            "--current-timing", "sampled", "--out", tmp_path / "emps_identified.toml")
    assert r.code == 0, r.err
    out = tmp_path / "est.csv"
    r = cli("estimate", "--plant", tmp_path / "emps_identified.toml", pulse_log, "--columns",
            mapping, "--method", "smoother", "--ext-mass", "0", "--torque-model", "random-walk",
            "--torque-intensity", "1e6", "--encoder-resolution", repr(quantum),
            "--current-noise", "0", "--out", out)
    assert r.code == 0, r.err
    est = np.loadtxt(out, delimiter=",", skiprows=1)[:, -3]  # tau_ext (before lo, hi)
    truth = np.loadtxt(pulse_log, delimiter=",", skiprows=1)[:, 3]
    on = truth > 0
    assert np.mean(est[on]) == pytest.approx(175.75, rel=0.03)  # measured -0.1 %
    keep = slice(100, -100)
    rms = np.sqrt(np.mean((est[keep] - truth[keep]) ** 2)) / 175.75
    assert rms < 0.064, rms  # measured 3.6 %


def test_a_sample_that_is_not_finite_is_refused_and_the_state_kept():
    """``step(nan)`` used to put NaN in the state for good: it is refused (DataError, the
    argument named) and the filter goes on from where it was, equal to one that never saw
    the sample."""
    plant = preset("table1")
    design = kalman_design(plant, 1e-3)
    kf, ref = SteadyStateKalman(plant, design), SteadyStateKalman(plant, design)
    for k in range(5):
        kf.step(0.1, 1e-3 * k, 1.0)
        ref.step(0.1, 1e-3 * k, 1.0)
    for args, name in (((float("nan"), 0.005, 1.0), "current"),
                       ((0.1, float("inf"), 1.0), "position"),
                       ((0.1, 0.005, float("nan")), "friction_sign")):
        with pytest.raises(DataError, match=f"^{name}: expected a finite sample"):
            kf.step(*args)
    assert np.array_equal(kf.step(0.1, 0.005, 1.0), ref.step(0.1, 0.005, 1.0))
