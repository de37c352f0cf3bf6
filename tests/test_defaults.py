"""The defaults that work and say so: ``identify chain`` picks its method from the log,
``estimate`` the most accurate estimate, and each says what it picked."""

from __future__ import annotations

import json

import numpy as np
import pytest

from flexsense import EstimateOptions, IdentifyOptions, PositionLoop, preset, simulate
from flexsense.excitation import multisine, rigid_excitation
from flexsense.ident.chain import MAX_RESONANT_ENERGY, chain_method
from flexsense.io import log_from_simulation, write_log
from flexsense.pipeline import identify_log

TRUE = preset("table1")


@pytest.fixture(scope="module")
def rigid_log():
    current, _ = rigid_excitation(TRUE, 30.0, 1000.0, 2.0)
    loop = PositionLoop.for_plant(TRUE, velocity_bias=80.0)
    return log_from_simulation(simulate(TRUE, current, 1000.0, loop=loop, seed=1))[3000:]


@pytest.fixture(scope="module")
def broadband_log():
    run = simulate(TRUE, multisine(6.0, 1000.0, 0.3, (1.0, 150.0)), 1000.0, seed=2,
                   loop=PositionLoop.for_plant(TRUE, velocity_bias=5.0))
    return log_from_simulation(run)


def test_auto_takes_the_rigid_mode_fit_on_a_rigid_mode_log(rigid_log):
    method, why = chain_method(TRUE, rigid_log)
    assert method == "corrected" and why.startswith("a rigid-mode log")
    got = identify_log(TRUE, rigid_log, IdentifyOptions("chain"))
    assert got.method == "corrected" and got.notes[0].code == "method" \
        and got.notes[0].message.startswith("method auto: corrected")
    assert got.parameters["stiffness"][0] == pytest.approx(1.2, rel=0.01)


def test_auto_takes_the_model_fit_elsewhere_and_says_why(broadband_log, rigid_log):
    method, why = chain_method(TRUE, broadband_log)
    share = float(why.split(" %")[0])
    assert method == "model" and share > 100 * MAX_RESONANT_ENERGY
    got = identify_log(TRUE, broadband_log, IdentifyOptions("chain"))
    assert got.method == "model" and got.notes[0].code == "method" \
        and "not a rigid-mode log" in got.notes[0].message
    assert got.parameters["stiffness"][0] == pytest.approx(1.2, rel=0.005)
    # no motor encoder: the model fit, which anchors at a chain encoder
    chained = rigid_log.__class__(time=rigid_log.time, current=rigid_log.current,
                                  position=None, sensors={"position_3": rigid_log.position})
    assert chain_method(TRUE, chained)[0] == "model"
    # an option of the model fit alone makes auto the model fit
    assert IdentifyOptions("chain", per_spring=True).method == "model"


def test_estimate_defaults_to_the_smoother_and_says_so(cli, tmp_path, broadband_log):
    assert EstimateOptions().method == "smoother"
    causal = EstimateOptions(causal=True)
    assert causal.method == "kalman" and not causal.causal
    assert EstimateOptions("paper", causal=True).causal
    path = tmp_path / "run.csv"
    write_log(path, broadband_log)
    r = cli("estimate", "--plant", "table1", path, "--out", tmp_path / "e.csv", "--json")
    assert r.code == 0, r.err
    assert json.loads(r.out)["method"] == "smoother"
    r = cli("estimate", "--plant", "table1", path, "--out", tmp_path / "e.csv")
    assert "note: method smoother, the default: the most accurate" in r.err
    assert "not compared" not in r.err  # the simulator's own truth columns are no news
    r = cli("estimate", "--plant", "table1", path, "--causal", "--out", tmp_path / "f.csv")
    assert r.code == 0 and "(kalman, causal)" in r.err and "note: method kalman" in r.err
    r = cli("estimate", "--plant", "table1", path, "--method", "smoother", "--out",
            tmp_path / "g.csv")
    assert r.code == 0 and "note: method" not in r.err
    assert np.isfinite(np.loadtxt(tmp_path / "g.csv", delimiter=",", skiprows=1)).all()
