"""Named checks on every identification result (issue 15, Deliver 4): a result the tool
cannot stand behind is exit 4 or a ``warning:`` line naming the failed check."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

import flexsense.ident.model as model_fit
from flexsense import (
    PositionLoop,
    identify_chain_model,
    log_from_simulation,
    multisine,
    preset,
    rigid_excitation,
    simulate,
)
from flexsense.ident.diagnostics import FitFigures, diagnose
from flexsense.io import write_log, write_plant, write_table

TRUE = preset("table1")


@pytest.fixture(scope="module")
def broadband():
    run = simulate(TRUE, multisine(10.0, 1000.0, 0.3, (1.0, 300.0)), 1000.0, seed=1,
                   loop=PositionLoop.for_plant(TRUE, velocity_bias=80.0))
    return log_from_simulation(run)[3000:]


def test_every_result_carries_its_checks_in_the_json(broadband, cli, tmp_path):
    plant, path = tmp_path / "p.toml", tmp_path / "run.csv"
    write_plant(plant, TRUE)
    write_log(path, broadband)
    r = cli("identify", "chain", "--plant", plant, path, "--method", "model", "--json")
    assert r.code == 0, r.err
    diag = json.loads(r.out)["diagnostics"]
    names = [c["name"] for c in diag["checks"]]
    assert names[:3] == ["excitation_lines", "fit_variation", "residual_information"]
    assert "condition" in names and "frf_agreement" in names
    fit = next(c for c in diag["checks"] if c["name"] == "fit_variation")
    assert fit["status"] == "ok" and fit["value"] > 95.0  # measured 96.5 (band 628 rad/s)
    assert diag["failed"] == [] and "warning:" not in r.err


def test_a_plant_ten_times_too_heavy_is_not_a_quiet_ok(broadband, cli, tmp_path):
    """Chain inertias 10× the truth. From the frequency-response start (the default) the
    fit puts the stiffness where the heavy masses need it and explains 34.1 % of the
    reflected torque's variation (a fit_variation warning); its residual holds 6
    independent samples for 8 unknowns (residual_information failed) and its response is
    9 % off the log's (a warning). From the plant's values the same: under 40 %, failed,
    off the log. Either way exit 4, nothing written (0.6 % off and 96.5 % with the right
    plant)."""
    wrong = dataclasses.replace(TRUE, chain=dataclasses.replace(
        TRUE.chain, inertias=tuple(10 * j for j in TRUE.chain.inertias)))
    default = {c.name: c for c in identify_chain_model(wrong, broadband).diagnostics.checks}
    assert default["fit_variation"].status == "warning" and default["fit_variation"].value < 40
    assert default["residual_information"].status == "failed"
    assert default["frf_agreement"].status == "warning"
    gate = model_fit.FRF_START_ERROR
    try:
        model_fit.FRF_START_ERROR = -1.0
        got = identify_chain_model(wrong, broadband)
    finally:
        model_fit.FRF_START_ERROR = gate
    checks = {c.name: c for c in got.diagnostics.checks}
    assert checks["fit_variation"].status == "warning" and checks["fit_variation"].value < 40.0
    assert checks["residual_information"].status == "failed"
    assert checks["frf_agreement"].status == "warning" and checks["frf_agreement"].value > 0.08
    right = {c.name: c for c in identify_chain_model(TRUE, broadband).diagnostics.checks}
    assert right["frf_agreement"].status == "ok" and right["frf_agreement"].value < 0.02
    plant, path = tmp_path / "p.toml", tmp_path / "run.csv"
    write_plant(plant, wrong)
    write_log(path, broadband)
    r = cli("identify", "chain", "--plant", plant, path, "--method", "model",
            "--out", tmp_path / "o.toml")
    assert r.code == 4 and "residual_information: the residual's spectrum holds" in r.err
    assert len(r.err.strip().splitlines()) == 1 and not (tmp_path / "o.toml").exists()


def test_a_narrower_bandwidth_does_not_step_around_the_rigid_mode_refusal(broadband, cli,
                                                                          tmp_path):
    plant, path = tmp_path / "p.toml", tmp_path / "run.csv"
    write_plant(plant, TRUE)
    write_log(path, broadband)
    for extra in ([], ["--bandwidth", "10"]):
        r = cli("identify", "chain", "--plant", plant, path, "--method", "corrected", *extra,
                "--out", tmp_path / "o.toml")
        assert r.code == 4 and "of its reflected-torque energy above the first resonance" in r.err
        assert len(r.err.strip().splitlines()) == 1 and not (tmp_path / "o.toml").exists()


def test_the_checks_against_closed_cases():
    rng = np.random.default_rng(0)
    y = np.sin(np.linspace(0, 20, 2000))
    good = diagnose({"stiffness": (1.2,)}, {"stiffness": (1.2,)},
                    FitFigures(y, y + 0.01 * rng.standard_normal(y.size), 10.0, 2))
    assert not good.failed and not good.warnings
    # a constant model explains nothing of the variation: failed; a lost spring: failed
    bad = diagnose({"stiffness": (2.34e-19,), "damping": (0.0,)}, {"stiffness": (1.2,)},
                   FitFigures(y, np.full_like(y, y.mean()), 1e9, 2), bounded=("damping",))
    status = {c.name: c.status for c in bad.checks}
    assert status == {"fit_variation": "failed", "residual_information": "warning",
                      "negligible": "failed", "at_bound": "warning", "condition": "warning"}
    # the residual is one slow sine: a few independent samples (its window's main lobe),
    # where N = 2000 would be white
    assert {c.name: c for c in bad.checks}["residual_information"].value < 5.0
    assert "stiffness[0] = 2.34e-19 (the plant's 1.2) is negligible" in bad.failed[1].message
    # white residuals: about N independent samples; a fit that did not move is doubtful
    # only when it also fits badly
    noise = rng.standard_normal(y.size)
    for scale, status in ((0.01, "ok"), (0.5, "warning")):
        still = diagnose({"stiffness": (1.2,)}, {"stiffness": (1.2,)},
                         FitFigures(y, y + scale * noise, 1.0, 2),
                         start={"stiffness": (1.2000001,)})
        checks = {c.name: c for c in still.checks}
        assert checks["residual_information"].value > 0.9 * y.size / 2  # per parameter
        assert checks["start_distance"].status == status


def test_a_single_frequency_is_refused_by_every_fit(cli, tmp_path):
    """A 2 Hz sine, open loop for the actuator and in a position loop for the chain: the
    fits came out right (corrected k −0.14 %, J within 0.1 %) but exactly determined, with
    nothing in the log to show a wrong model: exit 4 naming excitation_lines, nothing
    written. A square wave of one frequency has 17 lines and passes."""
    from flexsense.ident.frf import spectral_lines

    t = np.arange(20_000) / 1000.0
    sine = 0.3 * np.sin(2 * np.pi * 2.0 * t)
    assert spectral_lines(sine) == 1 and spectral_lines(np.sign(np.sin(np.pi * t))) > 10
    chain = log_from_simulation(simulate(TRUE, sine, 1000.0, seed=1, loop=PositionLoop.for_plant(
        TRUE, velocity_bias=20.0)))[3000:]
    motor = log_from_simulation(simulate(preset("table1-actuator"), sine, 1000.0, seed=1))
    write_log(tmp_path / "chain.csv", chain)
    write_log(tmp_path / "motor.csv", motor)
    for args in (["chain", "--plant", "table1", tmp_path / "chain.csv", "--method", "corrected"],
                 ["chain", "--plant", "table1", tmp_path / "chain.csv", "--method", "model"],
                 ["actuator", "--plant", "table1-actuator", tmp_path / "motor.csv"]):
        r = cli("identify", *args, "--out", tmp_path / "o.toml")
        assert r.code == 4 and r.err.startswith("flexsense identify: error: excitation_lines: "
                                                "the current excites 1 frequency"), r.err
        assert len(r.err.strip().splitlines()) == 1 and not (tmp_path / "o.toml").exists()


@pytest.mark.parametrize(("seed", "warned"), [(0, True), (5, False)])
def test_a_friction_run_towards_zero_with_an_interval_that_reaches_it_is_named(
        cli, tmp_path, bench, seed, warned):
    """An axis (the corpus's rig: J 1.67e-3, B 5e-5, F_c 2 mN m) under 8 s of a rigid-mode
    current: the output-error fit, holding B positive through a logarithm, ran B to
    1-2e-8 ± 1.1e-6 and took F_c +7.5 % instead on this stretch (4 of 6 tried), an
    interval 45 standard errors from the rig's B; the warning names it. Where B is found
    (4.96e-5 ± 2.3e-7, within 1 %) nothing is said."""
    rigs = bench("rig")
    axis = rigs.Rig(j_m=1.6695e-3, k_t=0.0406, b_m=5e-5, f_c=0.002)
    u, _ = rigid_excitation(preset("table1"), 8.0, 1000.0, 0.4)
    write_table(tmp_path / "axis.csv", rigs.run(axis, np.roll(u, 97 * seed), 1000.0, seed=seed))
    (tmp_path / "axis.toml").write_text("[actuator]\ninertia = 1.6695e-3\ntorque_constant = 0.0406\n"
                                       "viscous_friction = 5e-5\ncoulomb_friction = 0.002\n")
    r = cli("identify", "actuator", "--plant", tmp_path / "axis.toml", tmp_path / "axis.csv",
            "--json", "--out", tmp_path / "out.toml")
    doc = json.loads(r.out)
    assert doc["method"] == "model"
    b = doc["parameters"]["viscous_friction"]
    assert b < 1e-6 if warned else b == pytest.approx(5e-5, rel=0.01)
    assert ("warning: at_bound: viscous_friction at the bound 0, or run towards it" in r.err) is warned
