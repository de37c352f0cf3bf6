"""Known loads (issue 14, sixth part): a ``load_torque_i`` column is a measured torque on
chain mass i, an input of the Kalman filter and smoother, so that the estimate is the
torque nobody measured."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from flexsense import (
    EstimateOptions,
    PositionLoop,
    estimate_log,
    kalman_design,
    log_from_simulation,
    multisine,
    preset,
    simulate,
)
from flexsense.errors import ConfigError
from flexsense.ident.agreement import agreement, known_loads

PLANT = preset("table1")


def _run():
    """0.05 N m sin(2t) on mass 3, logged (a known load), and 0.03 N m sin(4t) on mass 2."""
    t = np.arange(20_000) / 1000.0
    tau = np.zeros((t.size, 3))
    tau[:, 2] = 0.05 * np.sin(2 * t)
    tau[:, 1] = 0.03 * np.sin(4 * t)
    run = simulate(PLANT, np.zeros(t.size), 1000.0, loop=PositionLoop.for_plant(PLANT),
                   external=tau, seed=1)
    return log_from_simulation(run, sensors=["load_torque_3"]), tau[:, 1]


def test_a_known_load_leaves_the_unknown_torque_to_estimate():
    """Measured NRMSE of the mass-2 torque: smoother 0.0035, Kalman 0.070 with the load as
    an input; 1.68 for both when the load column is left out (the estimate is then the sum
    of both torques, which the motor side cannot tell apart)."""
    log, unknown = _run()
    win = slice(2000, 18_000)

    def nrmse(estimate):
        return float(np.sqrt(np.mean((estimate[win] - unknown[win]) ** 2)
                             / np.mean(unknown[win] ** 2)))

    known = estimate_log(PLANT, log, EstimateOptions("smoother", ext_mass=2))
    assert known.summary["known_loads"] == ["load_torque_3"]
    assert nrmse(known.columns["tau_ext"]) < 0.006
    # the summary compares with the truth less the known load: the same figure
    assert known.summary["nrmse"]["tau_ext"] == pytest.approx(nrmse(known.columns["tau_ext"]),
                                                              rel=0.05)
    np.testing.assert_allclose(known.truth, unknown, atol=1e-15)
    blind = estimate_log(PLANT, dataclasses.replace(log, sensors={}),
                         EstimateOptions("smoother", ext_mass=2))
    assert nrmse(blind.columns["tau_ext"]) > 1.0


def test_the_design_takes_loads_on_the_plant_s_masses_only():
    """A known torque on the motor (mass 0) enters as the friction torque does: the same
    column of B, per N·m (the current's column is per A)."""
    d = kalman_design(PLANT, 1e-3, loads=(3,))
    assert d.loads == (3,) and d.b.shape[1] == 3
    motor = kalman_design(PLANT, 1e-3, loads=(0, 2))
    np.testing.assert_allclose(motor.b[:, 2], motor.b[:, 1], rtol=1e-12, atol=0)
    np.testing.assert_allclose(motor.b[:, 1] * PLANT.actuator.torque_constant, motor.b[:, 0],
                               rtol=1e-12, atol=0)
    for bad in ((4,), (2, 2), (-1,)):
        with pytest.raises(ConfigError, match=r"loads: expected distinct masses 0..3 \(0: the "
                                              r"motor\)"):
            kalman_design(PLANT, 1e-3, loads=bad)


def test_cli_simulates_a_known_load_and_estimates_the_rest(cli, tmp_path):
    log, out = tmp_path / "run.csv", tmp_path / "est.csv"
    r = cli("simulate", "--plant", "table1", "--signal", "multisine", "--duration", "12",
            "--fs", "1000", "--amplitude", "0.01", "--loop", "position", "--load-torque",
            "3:sine:0.05:2", "--ext-torque", "2:sine:0.03:4", "--out", log)
    assert r.code == 0, r.err
    r = cli("estimate", "--plant", "table1", log, "--method", "smoother", "--ext-mass", "2",
            "--out", out, "--json")
    assert r.code == 0, r.err
    doc = json.loads(r.out)
    assert doc["known_loads"] == ["load_torque_3"] and doc["nrmse"]["tau_ext"] < 0.02
    r = cli("simulate", "--plant", "table1", "--signal", "multisine", "--duration", "1",
            "--fs", "1000", "--load-torque", "4:sine:0.05:2", "--out", tmp_path / "x.csv")
    assert r.code == 3 and "--load-torque: mass 4 does not exist" in r.err
    assert not (tmp_path / "x.csv").exists()


@pytest.mark.parametrize("loop", [False, True])
def test_the_plant_s_check_takes_a_known_load_s_response_off_the_position(loop):
    """Table I under a 0.1 A multisine and a logged 0.05 N·m load on mass 3 (a sine and a
    square wave), the true plant. Open loop, the load leaves no bin coherent above 0.9
    (nothing compared); with its response taken off the position, 0.12 % off. In a
    position loop the current answers the load: the log's response read 71 % off the true
    plant (a false alarm); with the load's response off, too few bins stay coherent (the
    rigid body's drift under the load, taken off a position the loop held, leaks into the
    window), and the check is skipped."""
    t = np.arange(20_000) / 1000.0
    tau = np.zeros((t.size, 3))
    tau[:, 2] = 0.05 * np.sin(2 * t) + 0.025 * np.sign(np.sin(0.7 * t))
    run = simulate(PLANT, multisine(20.0, 1000.0, 0.1, (1.0, 60.0)), 1000.0, seed=3,
                   external=tau,
                   loop=PositionLoop.for_plant(PLANT, velocity_bias=5.0) if loop else None)
    log = log_from_simulation(run, sensors=["load_torque_3"])
    position = log.motor_position("the test")
    plain = agreement(PLANT, log.current, position, log.dt)
    loaded = agreement(PLANT, log.current, position, log.dt, loads=known_loads(log, PLANT))
    if loop:
        assert plain == pytest.approx(0.706, abs=0.05) and loaded is None
    else:
        assert plain is None and loaded == pytest.approx(0.0012, abs=0.003)
