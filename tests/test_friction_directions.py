"""Friction per direction of motion (issue 14, first part): the plant, its files, the
simulator, ``identify actuator --friction asymmetric`` against simulator truth and the
published EMPS values, and the estimators that use it."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
import scipy.io
from conftest import EMPS

from flexsense import (
    Actuator,
    EstimateOptions,
    Plant,
    PositionLoop,
    estimate_log,
    identify_actuator,
    log_from_simulation,
    multisine,
    preset,
    simulate,
)
from flexsense.errors import ConfigError, IdentificationError
from flexsense.io import load_plant, plant_to_toml, read_plant, write_log, write_plant
from flexsense.plant import Directional, interaction_run

BASE = preset("table1-actuator")
A = BASE.actuator
#: B_m 30 % higher forwards, F_c 25 % higher backwards (of the Table I motor's values).
ASYM = Actuator.with_directions(A.inertia, A.torque_constant,
                                viscous=(1.3 * A.viscous_friction, 0.7 * A.viscous_friction),
                                coulomb=(0.8 * A.coulomb_friction, 1.25 * A.coulomb_friction))


def test_per_direction_values_are_a_mean_and_a_half_difference():
    assert ASYM.viscous == Directional(1.3 * A.viscous_friction, 0.7 * A.viscous_friction)
    assert ASYM.viscous_friction == pytest.approx(A.viscous_friction, rel=1e-15)
    assert ASYM.coulomb_asymmetry == pytest.approx(-0.225 * A.coulomb_friction, rel=1e-12)
    assert not ASYM.is_symmetric and A.is_symmetric
    s = np.array([1.0, -1.0, 0.0, 0.5])
    assert np.allclose(ASYM.coulomb_torque(s), [0.8 * A.coulomb_friction,
                                                -1.25 * A.coulomb_friction, 0.0,
                                                0.5 * ASYM.coulomb_friction
                                                + 0.5 * ASYM.coulomb_asymmetry], rtol=1e-14)
    v = np.array([2.0, -3.0])
    expect = ASYM.coulomb_torque(np.sign(v)) + ASYM.viscous_asymmetry * np.abs(v)
    assert np.allclose(ASYM.friction_torque(v), expect, rtol=1e-14)


def test_per_direction_values_are_checked():
    with pytest.raises(ConfigError, match=r"viscous_friction\.negative: must be >= 0"):
        Actuator.with_directions(1.0, 1.0, viscous=(1.0, -0.1))
    with pytest.raises(ConfigError, match="given twice"):
        dataclasses.replace(ASYM, viscous_friction=1.0)
    with pytest.raises(ConfigError, match=r"expected a number or \(positive, negative\)"):
        Actuator.with_directions(1.0, 1.0, coulomb=(1.0, 2.0, 3.0))


def test_plant_files_round_trip_per_direction_values_exactly(tmp_path):
    plant = Plant(Actuator.with_directions(95.15, 35.15, viscous=(166.7061, 240.4236),
                                           coulomb=20.4))
    path = tmp_path / "rig.toml"
    write_plant(path, plant)
    assert "viscous_friction = { positive = 166.7061, negative = 240.4236 }" in path.read_text()
    assert read_plant(path) == plant
    assert read_plant(path).actuator.viscous.negative == 240.4236  # the same float, not a mean ± half


@pytest.mark.parametrize("value, message", [
    ("{ positive = 1.0 }", r"expected a number or \{ positive = …, negative = … \}, found the keys \['positive'\]"),
    ("{ positive = 1.0, negative = -2.0 }", r"viscous_friction\.negative: must be >= 0, found -2\.0"),
    ("{ positive = 1.0, negative = 2.0, other = 3 }", "found the keys"),
])
def test_bad_per_direction_values_in_a_plant_file(tmp_path, value, message):
    path = tmp_path / "rig.toml"
    path.write_text(f"[actuator]\ninertia = 1.0\ntorque_constant = 1.0\nviscous_friction = {value}\n")
    with pytest.raises(ConfigError, match=message) as info:
        load_plant(path)
    assert str(path) in str(info.value)


def _both_ways(plant: Plant, seed: int) -> object:
    """A closed-loop run that moves both ways: a multisine with a slow 0.2 A, 0.2 Hz sine,
    its reference's drift cancelled (the loop's velocity bias from a first run)."""
    t = np.arange(30_000) / 1000.0
    cur = multisine(30, 1000.0, 0.5, (2.0, 200.0)) + 0.2 * np.sin(2 * np.pi * 0.2 * t)
    first = simulate(plant, cur, 1000.0, loop=PositionLoop.for_plant(plant), seed=seed)
    bias = -float(np.mean(first.omega[:, 0]))
    return simulate(plant, cur, 1000.0, seed=seed,
                    loop=PositionLoop.for_plant(plant, velocity_bias=bias))


def test_asymmetric_fit_recovers_the_simulated_friction_per_direction():
    """Measured over seeds 0-2: J <= 0.006 %, B_m± <= 0.05 %, F_c± <= 0.34 %; bounds at
    about 3x. The symmetric model on the same logs gets B_m's mean but not the sides."""
    true = dataclasses.replace(BASE, actuator=ASYM)
    nominal = Plant(Actuator(A.inertia, A.torque_constant))
    for seed in range(3):
        log = log_from_simulation(_both_ways(true, seed))
        got = identify_actuator(nominal, log, friction="asymmetric")
        p = got.parameters
        assert p["inertia"] == pytest.approx(A.inertia, rel=2e-4)
        for name, bound in (("viscous_friction", 2e-3), ("coulomb_friction", 1e-2)):
            for side in ("positive", "negative"):
                assert getattr(p[name], side) == pytest.approx(
                    getattr(getattr(ASYM, name.split("_")[0]), side), rel=bound), (name, side)
        assert p["offset"] == 0.0 and any(n.code == "offset" and "absorbed" in n.message
                                             for n in got.notes)
        # the identified plant carries the directions on to the estimators
        assert got.plant.actuator.viscous == p["viscous_friction"]
        doc = got.to_dict()
        assert set(doc["parameters"]["coulomb_friction"]) == {"positive", "negative"}
        lo, hi = doc["interval95"]["viscous_friction"]["negative"]
        assert lo < hi


def test_a_per_direction_fit_of_a_log_moving_one_way_is_refused():
    """The multisine alone drifts: 2 % of the samples move backwards, which gave B_m− 37 %
    off with an interval excluding the truth before this check."""
    run = simulate(BASE, multisine(30, 1000.0, 0.5, (2.0, 200.0)), 1000.0,
                   loop=PositionLoop.for_plant(BASE), seed=0)
    with pytest.raises(IdentificationError, match=r"negative direction in 2\.\d+ % of the log"):
        identify_actuator(BASE, log_from_simulation(run), friction="asymmetric")


def test_a_log_without_motion_is_refused_not_crashed():
    run = simulate(BASE, multisine(30, 1000.0, 0.05, (2.0, 200.0)), 1000.0, seed=0)
    for friction, message in (("symmetric", "identically zero"),
                              ("asymmetric", "positive direction in 0 % of the log")):
        with pytest.raises(IdentificationError, match=message):
            identify_actuator(BASE, log_from_simulation(run), friction=friction)


def test_the_smoother_uses_the_coulomb_friction_per_direction():
    """Table I chain with F_c± = 0.6 / 1.4 of the motor's F_c, a slow 0.5 Hz current moving
    it both ways: the smoother with the per-direction model against the same smoother given
    the mean (the old structure). Measured NRMSE 0.0012 against 0.0226 (19x; the Kalman
    filter 0.0283 against 0.0362)."""
    chain = preset("table1")
    act = Actuator.with_directions(A.inertia, A.torque_constant, viscous=A.viscous_friction,
                                   coulomb=(0.6 * A.coulomb_friction, 1.4 * A.coulomb_friction))
    plant = dataclasses.replace(chain, actuator=act)
    t = np.arange(20_000) / 1000.0
    log = log_from_simulation(interaction_run(plant, 2.0, n_samples=t.size,
                                              current=0.05 * np.sin(2 * np.pi * 0.5 * t)))
    mean = dataclasses.replace(plant, actuator=Actuator(A.inertia, A.torque_constant,
                                                        act.viscous_friction, act.coulomb_friction))
    with_directions = estimate_log(plant, log, EstimateOptions("smoother")).summary
    with_mean = estimate_log(mean, log, EstimateOptions("smoother")).summary
    assert with_directions["nrmse"]["tau_ext"] < 0.002
    assert with_mean["nrmse"]["tau_ext"] > 10 * with_directions["nrmse"]["tau_ext"]
    assert "warnings" not in with_directions


def test_the_smoother_and_filter_use_the_viscous_friction_per_direction():
    """Table I chain with B_m± = 1.6 / 0.4 of the motor's B_m, a 0.5 Hz current of 0.2 A:
    the part ``−ΔB_m |θ̇_m|`` a known torque on the motor against the mean alone (the
    structure before). Measured smoother NRMSE 0.00101 against 0.00272; the causal
    filter's error is its lag (0.01295 against 0.01251: the speed it takes lags too)."""
    act = Actuator.with_directions(A.inertia, A.torque_constant, coulomb=A.coulomb_friction,
                                   viscous=(1.6 * A.viscous_friction, 0.4 * A.viscous_friction))
    plant = dataclasses.replace(preset("table1"), actuator=act)
    t = np.arange(20_000) / 1000.0
    log = log_from_simulation(interaction_run(plant, 2.0, n_samples=t.size,
                                              current=0.2 * np.sin(2 * np.pi * 0.5 * t)))
    mean = dataclasses.replace(plant, actuator=Actuator(A.inertia, A.torque_constant,
                                                        act.viscous_friction, act.coulomb_friction))
    smooth = estimate_log(plant, log, EstimateOptions("smoother"))
    assert smooth.summary["nrmse"]["tau_ext"] < 0.0012
    assert estimate_log(mean, log, EstimateOptions("smoother")).summary["nrmse"]["tau_ext"] > 0.0025
    assert "warnings" not in smooth.summary
    assert smooth.design is not None and smooth.design.loads == (0,)  # a known motor torque
    causal = estimate_log(plant, log, EstimateOptions("kalman")).summary
    assert causal["nrmse"]["tau_ext"] < 0.0142 and "warnings" not in causal


def test_estimate_warns_of_the_viscous_asymmetry_without_the_motor_s_speed(cli, tmp_path):
    """Without a motor encoder (a chain encoder gives the direction, not the motor's
    speed), the mean is used and said."""
    plant = dataclasses.replace(preset("table1"), actuator=ASYM)
    path = tmp_path / "p.toml"
    write_plant(path, plant)
    log = tmp_path / "run.csv"
    sim = log_from_simulation(interaction_run(plant, 2.0, n_samples=6000), sensors=("position_3",))
    write_log(log, dataclasses.replace(sim, position=None))
    r = cli("estimate", "--plant", path, log, "--method", "smoother", "--out", tmp_path / "e.csv",
            "--json")
    assert r.code == 0, r.err
    assert ("warning: model: smoother does not model the direction-dependent viscous friction "
            "(B_m+ = ") in r.err and "the log has no motor encoder to take the motor's speed" in r.err
    first = json.loads(r.out)["warnings"][0]
    assert first["code"] == "model" and first["message"].startswith("smoother")


@pytest.mark.skipif(not (EMPS / "DATA_EMPS.mat").exists(),
                    reason=f"EMPS data not found at {EMPS} (the shared data folder is absent)")
def test_emps_asymmetric_reference_values(cli, tmp_path):
    """Published (Janot et al.): M = 95.1540, Fv+ = 166.7061, Fc+ = 20.1440, Fv− = 240.4236,
    Fc− = 20.6277. Measured: −0.09 %, +0.34 %, −0.28 %, +0.20 %, −0.22 % (bound 2 %, the
    issue's)."""
    d = scipy.io.loadmat(EMPS / "DATA_EMPS.mat")
    t, qm, vir = (d[k].ravel() for k in ("t", "qm", "vir"))
    log = tmp_path / "emps.csv"
    np.savetxt(log, np.column_stack([t, vir, qm]), delimiter=",", header="time,current,position",
               comments="", fmt="%.17g")
    plant = tmp_path / "emps.toml"
    plant.write_text(f"[actuator]\ninertia = 90.0\ntorque_constant = {float(d['gtau'].ravel()[0])!r}\n")
    out = tmp_path / "identified.toml"
    r = cli("identify", "actuator", "--plant", plant, log, "--current-timing", "sampled",
            "--friction", "asymmetric", "--json", "--out", out)
    assert r.code == 0, r.err
    got = json.loads(r.out)["parameters"]
    assert got["inertia"] == pytest.approx(95.1540, rel=0.02)
    assert got["viscous_friction"]["positive"] == pytest.approx(166.7061, rel=0.02)
    assert got["viscous_friction"]["negative"] == pytest.approx(240.4236, rel=0.02)
    assert got["coulomb_friction"]["positive"] == pytest.approx(20.1440, rel=0.02)
    assert got["coulomb_friction"]["negative"] == pytest.approx(20.6277, rel=0.02)
    assert got["offset"] == 0.0
    back = read_plant(out).actuator
    assert back.viscous.negative == got["viscous_friction"]["negative"]
    r = cli("identify", "actuator", "--plant", plant, log, "--current-timing", "sampled",
            "--friction", "asymmetric")
    assert r.code == 0 and "viscous_friction  + 167" in r.out and ", - 240" in r.out
    # the force pulses estimated from the per-direction axis, defaults only: measured mean
    # on the pulses 175.37 N (−0.22 %), RMS error 4.07 % of the 175.75 N pulse (with the
    # viscous friction's mean alone: +1.42 %, 4.52 %)
    d = scipy.io.loadmat(EMPS / "DATA_EMPS_PULSES.mat")
    t, qm, vir = (d[k].ravel() for k in ("t", "qm", "vir"))
    truth = float(d["gtau"].ravel()[0]) * d["pulses_N"].ravel()
    pulses = tmp_path / "pulses.csv"
    np.savetxt(pulses, np.column_stack([t, vir - d["pulses_N"].ravel(), qm, truth]),
               delimiter=",", header="time,current,position,true_tau_ext_0", comments="",
               fmt="%.17g")
    r = cli("estimate", "--plant", out, pulses, "--current-timing", "sampled", "--method",
            "smoother", "--out", tmp_path / "est.csv")
    assert r.code == 0 and "warning: model" not in r.err, r.err
    est = np.loadtxt(tmp_path / "est.csv", delimiter=",", skiprows=1)[:, -3]
    assert np.mean(est[truth > 0]) == pytest.approx(175.75, abs=0.005 * 175.75)
    assert np.sqrt(np.mean((est[100:-100] - truth[100:-100]) ** 2)) / 175.75 < 0.043


def test_symmetric_plants_write_and_read_as_before():
    text = plant_to_toml(preset("table1"))
    assert "viscous_friction = 5e-05" in text and "positive" not in text


def test_batch_jobs_fit_friction_per_direction_like_the_command(cli, tmp_path):
    true = dataclasses.replace(BASE, actuator=ASYM)
    log = tmp_path / "both.csv"
    write_log(log, log_from_simulation(_both_ways(true, 0)))
    jobs = tmp_path / "jobs.toml"
    jobs.write_text(f'plant = "table1-actuator"\nsteps = ["identify-actuator"]\n'
                    f'[identify-actuator]\nfriction = "asymmetric"\n[job.a]\nlog = "{log}"\n')
    r = cli("batch", "--jobs", jobs, "--out", tmp_path / "out", "--workers", "1")
    assert r.code == 0, r.err
    single = cli("identify", "actuator", "--plant", "table1-actuator", log, "--friction",
                 "asymmetric", "--json")
    want = json.loads(single.out)["parameters"]
    got = json.loads((tmp_path / "out" / "a.json").read_text())["result"]["identify-actuator"]
    # the same to the solver's last digits (its state differs between processes: 1e-15)
    for name, value in want.items():
        assert got["parameters"][name] == pytest.approx(value, rel=1e-9), name


def test_validate_shows_the_friction_per_direction(cli, tmp_path):
    path = tmp_path / "rig.toml"
    write_plant(path, Plant(ASYM))
    r = cli("validate", path)
    assert r.code == 0 and f"B_m positive {ASYM.viscous.positive:.6g} / negative" in r.out
    doc = json.loads(cli("validate", path, "--json").out)
    assert doc["actuator"]["coulomb_friction"] == ASYM.coulomb.to_dict()


def test_the_chain_fit_uses_the_actuator_s_friction_per_direction():
    """The reflected torque of the chain fits takes B_m± and F_c± on the actuator fit's
    regressors. Broadband run at 80 rad/s: measured k −0.012 %, c −0.098 % ± 0.055 % (the
    band is the log's 628 rad/s since the start no longer sets it; at the old 489 rad/s
    c −0.019 %; with the means: k −0.035 %, c +0.23 %)."""
    from flexsense import identify_chain_model
    from flexsense.plant import starting_guess

    true = dataclasses.replace(preset("table1"), actuator=ASYM)
    run = simulate(true, multisine(15, 1000.0, 0.3, (1.0, 300.0)), 1000.0, seed=1,
                   loop=PositionLoop.for_plant(true, velocity_bias=80.0))
    got = identify_chain_model(starting_guess(true), log_from_simulation(run)[3000:]).parameters
    assert got["stiffness"][0] == pytest.approx(1.2, rel=5e-4)
    assert got["damping"][0] == pytest.approx(0.004, rel=2e-3)  # 3.6 standard errors


def test_a_friction_given_twice_in_a_plant_file_is_one_line(cli, tmp_path):
    path = tmp_path / "rig.toml"
    path.write_text("[actuator]\ninertia = 1.0\ntorque_constant = 1.0\nviscous_friction = 1.0\n"
                    "viscous_friction = { positive = 1.0, negative = 2.0 }\n")
    r = cli("validate", path)
    assert r.code == 3 and len(r.err.strip().splitlines()) == 1
    assert str(path) in r.err and "line 5" in r.err
    table = tmp_path / "table.toml"  # the table form of the same key is accepted
    table.write_text("[actuator]\ninertia = 1.0\ntorque_constant = 1.0\n"
                     "[actuator.viscous_friction]\npositive = 1.0\nnegative = 2.0\n")
    assert load_plant(table).actuator.viscous == Directional(1.0, 2.0)
