"""A delay between the input column and the encoder (issue 16, Deliver 3): ``--delay
SECONDS|auto`` undoes it before the Kalman filter or the smoother."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from flexsense import (
    EstimateOptions,
    IdentifyOptions,
    PositionLoop,
    estimate_log,
    identify_log,
    log_from_simulation,
    multisine,
    preset,
    simulate,
)
from flexsense.errors import ConfigError
from flexsense.io import write_log
from flexsense.plant import TorqueProfile

TRUE = preset("table1")


@pytest.fixture(scope="module")
def logs():
    """0.05 N·m sin(2t) on mass 3 at 5 rad/s, and the same log with its current column 2 ms
    late."""
    run = simulate(TRUE, multisine(20.0, 1000.0, 0.1, (1.0, 30.0)), 1000.0, seed=3,
                   external=[TorqueProfile(3, "sine", 0.05, 2.0)],
                   loop=PositionLoop.for_plant(TRUE, velocity_bias=5.0))
    log = log_from_simulation(run)
    late = np.concatenate([np.full(2, log.current[0]), log.current[:-2]])
    return log, dataclasses.replace(log, current=late)


@pytest.fixture(scope="module")
def actuator_logs():
    """The Table I actuator in its position loop, 10 s of multisine, and the same log with
    its current column 2 ms (2 samples) late."""
    plant = preset("table1-actuator")
    run = simulate(plant, multisine(10.0, 1000.0, 0.5, (2.0, 200.0)), 1000.0, seed=0,
                   loop=PositionLoop.for_plant(plant))
    log = log_from_simulation(run)
    late = dataclasses.replace(log, current=np.concatenate([np.full(2, log.current[0]),
                                                            log.current[:-2]]))
    return log, late


@pytest.mark.parametrize("method", ["smoother", "kalman"])
def test_auto_finds_the_delay_and_undoes_it(logs, method):
    """Measured: 2.000 ms found (goal within 0.25 ms), NRMSE 0.0010 / 0.0101 (smoother /
    filter) as on the undelayed log (delayed and not undone: 0.0056 / 0.0115); 0 ms found on
    the undelayed log."""
    log, late = logs
    base = estimate_log(TRUE, log, EstimateOptions(method)).summary["nrmse"]["tau_ext"]
    got = estimate_log(TRUE, late, EstimateOptions(method, delay="auto")).summary
    assert got["delay"]["seconds"] == pytest.approx(0.002, abs=2.5e-4)
    assert got["delay"]["source"] == "likelihood" and not got["delay"]["at_search_edge"]
    assert got["nrmse"]["tau_ext"] < 1.2 * base
    given = estimate_log(TRUE, late, EstimateOptions(method, delay=0.002)).summary
    assert given["delay"] == {"seconds": 0.002, "source": "option"}
    assert given["nrmse"]["tau_ext"] == pytest.approx(got["nrmse"]["tau_ext"], rel=1e-3)
    none = estimate_log(TRUE, log, EstimateOptions(method, delay="auto")).summary
    assert abs(none["delay"]["seconds"]) < 2.5e-4


def test_bad_delays_are_refused(logs, cli, tmp_path):
    log, _ = logs
    path = tmp_path / "run.csv"
    write_log(path, log[:3000])
    for value, code, message in (("soon", 2, "expected seconds or 'auto'"),
                                 ("5", 2, "expected seconds within +-1 s")):
        r = cli("estimate", "--plant", "table1", path, "--method", "smoother", "--delay", value,
                "--out", tmp_path / "e.csv")
        assert r.code == code and message in r.err, r.err
        assert not (tmp_path / "e.csv").exists()
    with pytest.raises(ConfigError, match="delay: applies to methods kalman and smoother"):
        EstimateOptions("paper", delay=0.001)
    r = cli("estimate", "--plant", "table1", path, "--method", "kalman", "--delay", "auto",
            "--json", "--out", tmp_path / "e.csv")
    assert r.code == 0 and "delay" in json.loads(r.out)


def test_the_identifications_undo_a_given_delay(actuator_logs, cli, tmp_path):
    """The actuator from a closed-loop log whose current column is 2 ms late: B_m +53.5 %
    and F_c +28.4 % (J −3.3 %) without a word; with --delay 0.002 the clean log's values to
    1e-9 (J +0.05 %, B_m +0.15 %)."""
    plant = preset("table1-actuator")
    log, late = actuator_logs
    clean = identify_log(plant, log, IdentifyOptions("actuator")).parameters
    wrong = identify_log(plant, late, IdentifyOptions("actuator")).parameters
    assert wrong["viscous_friction"] / clean["viscous_friction"] > 1.4
    path = tmp_path / "late.csv"
    write_log(path, late)
    r = cli("identify", "actuator", "--plant", "table1-actuator", path, "--delay", "0.002",
            "--json")
    assert r.code == 0, r.err
    got = json.loads(r.out)["parameters"]
    for name in ("inertia", "viscous_friction", "coulomb_friction"):
        assert got[name] == pytest.approx(clean[name], rel=1e-9)


def test_the_actuator_finds_a_delay_and_every_fit_checks_for_one(actuator_logs, cli, tmp_path):
    """The regression's residual against the current's shift (flexsense.ident.input_delay):
    measured 2.0016 ms found on a log whose current is 2 ms (2 samples) late (goal 0.25 ms),
    J, B_m, F_c then within 0.02 % of the clean log's; 0.0013 ms on the clean log. Without
    --delay the late log's fit warns (its residual 169× smaller 2 ms on); the clean one
    does not; the chain refuses 'auto'."""
    plant = preset("table1-actuator")
    log, late = actuator_logs
    clean = identify_log(plant, log, IdentifyOptions("actuator"))
    found = identify_log(plant, late, IdentifyOptions("actuator", delay="auto"))
    assert found.details["delay"] == pytest.approx(0.002, abs=2.5e-4)
    for name in ("inertia", "viscous_friction", "coulomb_friction"):
        assert found.parameters[name] == pytest.approx(clean.parameters[name], rel=5e-4)
    assert abs(identify_log(plant, log, IdentifyOptions("actuator", delay="auto"))
               .details["delay"]) < 1e-4
    checks = {c.name: c for c in clean.diagnostics.checks}
    assert checks["input_delay"].status == "ok"
    path = tmp_path / "late.csv"
    write_log(path, late)
    r = cli("identify", "actuator", "--plant", "table1-actuator", path, "--out",
            tmp_path / "p.toml")
    assert r.code == 0
    assert "warning: input_delay: the residual is 169 times smaller with the current taken " \
           "2 ms later" in r.err, r.err
    r = cli("identify", "actuator", "--plant", "table1-actuator", path, "--delay", "auto",
            "--json")
    assert r.code == 0 and "input_delay" not in r.err
    assert json.loads(r.out)["details"]["delay"] == pytest.approx(0.002, abs=2.5e-4)
    with pytest.raises(ConfigError, match="delay: 'auto' is the actuator's"):
        IdentifyOptions("chain", delay="auto")
