"""A drive that logs its torque (issue 14, fifth part): a ``torque`` column [N·m at the
motor] in place of ``current``; k_t is then not used, and everything computes what it
computes from the equivalent current log."""

from __future__ import annotations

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
from flexsense.dsp import chunked
from flexsense.errors import ConfigError, DataError
from flexsense.io import open_log, read_log, write_log, write_table
from flexsense.plant import interaction_run

ACT = preset("table1-actuator")
KT = ACT.actuator.torque_constant


def _both(tmp_path, log, name="run"):
    """The log as a current file and as a torque file (k_t i)."""
    cur, tor = tmp_path / f"{name}_current.csv", tmp_path / f"{name}_torque.csv"
    write_log(cur, log)
    cols = {"time": log.time, "torque": KT * log.current, "position": log.position}
    cols.update(log.truth)
    write_table(tor, cols)
    return cur, tor


def test_a_torque_column_is_the_motor_input(tmp_path, monkeypatch):
    log = log_from_simulation(simulate(ACT, multisine(5, 1000.0, 0.5, (2.0, 200.0)), 1000.0,
                                       loop=PositionLoop.for_plant(ACT), seed=0))
    _, tor = _both(tmp_path, log)
    got = read_log(tor)
    assert got.input == "torque" and np.array_equal(got.current, KT * log.current)
    again = tmp_path / "again.csv"
    write_log(again, got)
    assert "torque" in again.read_text().splitlines()[0].split(",")
    monkeypatch.setattr(chunked, "SPILL_ROWS", 64)
    with open_log(tor) as spooled:
        assert spooled.input == "torque" and spooled[0:10].input == "torque"
        assert np.array_equal(spooled[0:spooled.n_samples].current, got.current)


def test_a_log_with_neither_current_nor_torque_is_one_line(tmp_path):
    path = tmp_path / "x.csv"
    write_table(path, {"time": np.arange(200) * 1e-3, "position": np.zeros(200)})
    with pytest.raises(DataError, match=r"missing required column 'current' \(current\) or "
                                        r"'torque'; found columns: time, position"):
        read_log(path)


def test_identify_actuator_from_torque_equals_from_current(tmp_path, cli):
    log = log_from_simulation(simulate(ACT, multisine(30, 1000.0, 0.5, (2.0, 200.0)), 1000.0,
                                       loop=PositionLoop.for_plant(ACT), seed=0))
    cur, tor = _both(tmp_path, log)
    a = identify_log(ACT, read_log(cur), IdentifyOptions("actuator"))
    b = identify_log(ACT, read_log(tor), IdentifyOptions("actuator"))
    for name in ("inertia", "viscous_friction", "coulomb_friction", "offset"):
        # the same fit, its right-hand side k_t i rounded once more: measured 2e-16 (J, F_c),
        # 8e-15 (B), 6e-10 (the offset, a small number near the solver's tolerance)
        assert b.parameters[name] == pytest.approx(a.parameters[name], rel=1e-8, abs=1e-15), name
    assert b.parameters["torque_constant"] == KT
    assert any(n.code == "input" and "motor torque" in n.message and "k_t is not used" in n.message
               for n in b.notes)
    assert not any(n.code == "torque_constant" for n in b.notes)
    r = cli("identify", "actuator", "--plant", "table1-actuator", tor, "--second", cur,
            "--added-inertia", "1e-5")
    assert r.code == 3 and "does not use" in r.err


def test_estimate_from_torque_equals_from_current(tmp_path):
    plant = preset("table1")
    log = log_from_simulation(interaction_run(plant, 2.0, n_samples=10_000))
    cur, tor = _both(tmp_path, log, "fig4")
    a = estimate_log(plant, read_log(cur, truth=True), EstimateOptions("smoother"))
    # the current sensor's noise becomes a torque noise: k_t σ_i
    b = estimate_log(plant, read_log(tor, truth=True),
                     EstimateOptions("smoother", current_noise=KT * 1e-3))
    for name, values in a.columns.items():  # measured 4.4e-11 of the column's range
        assert np.max(np.abs(b.columns[name] - values)) <= 1e-9 * np.max(np.abs(values)), name
    assert b.summary["motor_input"].startswith("torque")
    assert json.dumps(b.summary)  # JSON-ready


def test_chain_model_fit_from_torque_equals_from_current(tmp_path):
    from flexsense.plant import starting_guess

    true = preset("table1")
    log = log_from_simulation(simulate(true, multisine(10.0, 1000.0, 0.3, (1.0, 300.0)), 1000.0,
                                       loop=PositionLoop.for_plant(true, velocity_bias=80.0),
                                       seed=1))[3000:]
    cur, tor = _both(tmp_path, log, "chain")
    opts = IdentifyOptions("chain", method="model")
    a = identify_log(starting_guess(true), read_log(cur), opts)
    b = identify_log(starting_guess(true), read_log(tor), opts)
    assert b.parameters["stiffness"][0] == pytest.approx(a.parameters["stiffness"][0], rel=1e-6)
    assert b.plant.actuator.torque_constant == KT


def test_a_second_run_is_refused_for_a_torque_log():
    log = log_from_simulation(simulate(ACT, multisine(5, 1000.0, 0.5, (2.0, 200.0)), 1000.0,
                                       seed=0))
    from dataclasses import replace

    tor = replace(log, current=KT * log.current, input="torque")
    with pytest.raises(ConfigError, match="does not use"):
        identify_log(ACT, tor, IdentifyOptions("actuator"), second=log, added_inertia=1e-5)
