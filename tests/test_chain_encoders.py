"""Encoders on chain masses as measurements of the Kalman filter and smoother (issue 14,
fourth part): ``position_i`` log columns, written by ``simulate --sensors position_i``."""

from __future__ import annotations

import json

import numpy as np
import pytest

from flexsense import (
    EstimateOptions,
    SteadyStateKalman,
    estimate_log,
    kalman_design,
    log_from_simulation,
    preset,
    rts_smoother,
)
from flexsense.dsp import friction_sign
from flexsense.errors import ConfigError
from flexsense.observers import smoother_chunks
from flexsense.plant import DEFAULT_ENCODER_RESOLUTION, interaction_run

PLANT = preset("table1")
DT = 1e-3


def test_the_design_measures_each_encoder_s_mass():
    d = kalman_design(PLANT, DT, encoders=(0, 3))
    assert d.c.shape[0] == 2 and d.gain.shape[1] == 2
    assert d.c[1, 3] == 1.0 and d.c[1].sum() == 1.0
    assert d.r[1, 1] == pytest.approx(DEFAULT_ENCODER_RESOLUTION**2 / 12, rel=1e-12)
    for bad in ((3, 0), (0, 4), (0, 2, 2), ()):
        with pytest.raises(ConfigError, match="encoders: expected the motor"):
            kalman_design(PLANT, DT, encoders=bad)


def _run():
    run = interaction_run(PLANT, 5.0, n_samples=20_000)
    log = log_from_simulation(run, sensors=["position_1", "position_3"])
    y = np.column_stack([log.position, log.sensors["position_1"], log.sensors["position_3"]])
    return run, log, y, friction_sign(log.position, DT, 100.0, causal=False)


def test_step_run_and_chunks_agree_with_three_encoders():
    run, log, y, sign = _run()
    d = kalman_design(PLANT, DT, encoders=(0, 1, 3))
    kf = SteadyStateKalman(PLANT, d)
    whole = kf.run(log.current[:3000], y[:3000], sign[:3000]).states
    kf2 = SteadyStateKalman(PLANT, d)
    stepped = np.array([kf2.step(i, yk, s) for i, yk, s in zip(log.current[:3000], y[:3000],
                                                               sign[:3000])])
    scale = np.max(np.abs(whole), axis=0)
    # step forms each sample's modal products alone, run goes through lfilter: measured
    # 2.5e-12 of the torque state's range (1e-12 with the motor encoder alone, test_kalman)
    assert np.max(np.abs(stepped - whole) / scale) < 1e-11
    smooth = rts_smoother(PLANT, d, log.current, y, sign).states
    parts = np.empty_like(smooth)

    def put(a, x):
        parts[a:a + len(x)] = x

    smoother_chunks(PLANT, d, y.shape[0], lambda a, b: (log.current[a:b], y[a:b], sign[a:b]),
                    put, chunk=997)
    assert np.max(np.abs(parts - smooth) / np.max(np.abs(smooth), axis=0)) <= 1e-12


def test_an_encoder_on_the_last_mass_takes_the_lag_out_of_the_causal_filter():
    """0.05 N m sin(5t) on mass 3. Measured τ̂_ext NRMSE, Kalman filter: motor encoder only
    0.0588, with position_3 0.0061, with position_1 and position_3 0.0057; smoother
    0.0023 / 0.0031 / 0.0029 (its torque model was tuned for the motor encoder alone)."""
    run, log, _, _ = _run()
    only_motor = log_from_simulation(run)
    with_last = log_from_simulation(run, sensors=["position_3"])
    k0 = estimate_log(PLANT, only_motor, EstimateOptions("kalman")).summary
    k3 = estimate_log(PLANT, with_last, EstimateOptions("kalman")).summary
    assert k3["encoders"] == ["position", "position_3"]
    assert k3["nrmse"]["tau_ext"] < 0.008 and k0["nrmse"]["tau_ext"] > 5 * k3["nrmse"]["tau_ext"]
    s13 = estimate_log(PLANT, log, EstimateOptions("smoother")).summary
    assert s13["nrmse"]["tau_ext"] < 0.004


def test_cli_simulates_and_uses_a_chain_encoder(cli, tmp_path):
    log, out = tmp_path / "run.csv", tmp_path / "est.csv"
    r = cli("simulate", "--plant", "table1", "--signal", "multisine", "--duration", "8",
            "--fs", "1000", "--amplitude", "0.05", "--loop", "position", "--ext-torque",
            "3:sine:0.05:2", "--sensors", "position_3", "--out", log)
    assert r.code == 0, r.err
    r = cli("estimate", "--plant", "table1", log, "--method", "kalman", "--out", out, "--json")
    assert r.code == 0, r.err
    assert json.loads(r.out)["encoders"] == ["position", "position_3"]
    r = cli("simulate", "--plant", "table1", "--signal", "multisine", "--duration", "1",
            "--fs", "1000", "--sensors", "position_4", "--out", tmp_path / "x.csv")
    assert r.code == 3 and "'position_4' is not an encoder on a chain mass of this plant" in r.err
    assert len(r.err.strip().splitlines()) == 1 and not (tmp_path / "x.csv").exists()


def test_the_paper_method_says_it_uses_the_motor_encoder_only():
    run = interaction_run(PLANT, 2.0, n_samples=6000)
    est = estimate_log(PLANT, log_from_simulation(run, sensors=["position_2"]),
                       EstimateOptions("paper"))
    assert any(w.code == "sensors" and "position_2 not used" in w.message
               for w in est.summary["warnings"])


def test_a_log_needs_the_motor_s_encoder_or_a_chain_encoder(cli, tmp_path):
    """Without ``position``, a ``position_i`` stands in (the motor-side methods then refuse
    by name); with neither, one line naming both, exit 3 — for a short and a spooled file."""
    import flexsense.dsp.chunked as chunked

    t = [k / 1000.0 for k in range(3000)]
    path = tmp_path / "run.csv"
    path.write_text("time,current\n" + "".join(f"{x!r},0.1\n" for x in t))
    for spill in (chunked.SPILL_ROWS, 1000):
        old, chunked.SPILL_ROWS = chunked.SPILL_ROWS, spill
        try:
            r = cli("validate", path)
        finally:
            chunked.SPILL_ROWS = old
        assert r.code == 3 and ("missing required column 'position' (position) or an encoder "
                                "on a chain mass ('position_1', …)") in r.err, r.err
    path.write_text("time,current,position_2\n" + "".join(f"{x!r},0.1,{x!r}\n" for x in t))
    r = cli("validate", path, "--json")
    assert r.code == 0 and '"motor_encoder": false' in r.out
    r = cli("estimate", "--plant", "table1", path, "--method", "paper", "--out", tmp_path / "e.csv")
    assert r.code == 3 and "the paper's method needs the motor's encoder" in r.err
    assert not (tmp_path / "e.csv").exists()
