"""Gears in the chain (issue 14, seventh part): ``gear_ratios`` per spring, every parameter
and signal in its own mass's units, referred inside the models; checked against the gear's
kinematics (closed form), the CasADi model, a simulated rigid-body acceleration and the
smoother's estimate on a geared rig."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from flexsense import (
    Actuator,
    Chain,
    EstimateOptions,
    Measurement,
    Plant,
    estimate_log,
    log_from_simulation,
    preset,
    simulate,
)
from flexsense.errors import ConfigError, IdentificationError
from flexsense.io import load_plant, read_plant, write_log, write_plant
from flexsense.plant import (
    SymbolicPlant,
    interaction_run,
    mass_damping_stiffness,
    parameter_vector,
    state_matrices,
)

BASE = preset("table1")
C = BASE.chain
GEARED = dataclasses.replace(BASE, chain=Chain(C.inertias, C.stiffness, C.damping,
                                               gear_ratios=(1.0, 4.0, 1.0)))


def test_the_rigid_motion_follows_the_gear_and_reflects_its_inertia():
    m, _, k = mass_damping_stiffness(GEARED)
    v = np.array([1.0, 1.0, 0.25, 0.25])  # masses 2 and 3 turn 4 times slower
    np.testing.assert_allclose(k @ v, 0.0, atol=1e-12)
    reflected = BASE.actuator.inertia + C.inertias[0] + (C.inertias[1] + C.inertias[2]) / 16
    assert v @ m @ v == pytest.approx(reflected, rel=1e-14)


def test_the_casadi_model_and_its_numpy_twin_agree_with_gears():
    a_sym, b_sym = SymbolicPlant(3, GEARED.chain.gear_ratios).state_space(parameter_vector(GEARED))
    a, b = state_matrices(GEARED)
    np.testing.assert_allclose(np.asarray(a_sym), a, rtol=1e-13, atol=1e-9)
    np.testing.assert_allclose(np.asarray(b_sym), b, rtol=1e-13, atol=0)


def test_a_constant_torque_accelerates_the_reflected_inertia():
    """No friction, open loop, 0.1 A: the motor's mean acceleration over 10 s is
    k_t i / (J_m + J_1 + (J_2 + J_3)/16) (the springs' oscillation averages out)."""
    plant = dataclasses.replace(GEARED, actuator=Actuator(2.09e-5, 0.0406))
    fs, n = 1000.0, 10_000
    run = simulate(plant, np.full(n, 0.1), fs, seed=0, measurement=Measurement.exact())
    w = run.omega[:, 0]
    mean_acc = (w[-1] - w[0]) / (run.time[-1] - run.time[0])
    reflected = plant.actuator.inertia + C.inertias[0] + (C.inertias[1] + C.inertias[2]) / 16
    # measured 1.1e-10 relative (the chain's damping settles the oscillation)
    assert mean_acc == pytest.approx(0.0406 * 0.1 / reflected, rel=1e-8)
    # the shaft beyond the gear turns 4 times slower: measured 3.9e-5 (its twist)
    assert run.theta[-1, 3] / run.theta[-1, 0] == pytest.approx(0.25, rel=2e-4)


@pytest.mark.parametrize("frequency", [1.0, 2.0, 5.0])
def test_the_smoother_on_a_geared_chain(frequency):
    """0.05 N m sin(ωt) on mass 3 (beyond the 1:4 stage). Measured τ̂_ext NRMSE: 0.043 /
    0.013 / 0.0042 at 1 / 2 / 5 rad/s (the issue's bound 0.05); the gear shrinks the
    torque the motor feels by 4, hence the weaker low end. The transducer on spring 2:
    0.049 / 0.022 / 0.0067."""
    log = log_from_simulation(interaction_run(GEARED, frequency, n_samples=20_000),
                              sensors=["shaft_torque_2"])
    est = estimate_log(GEARED, log, EstimateOptions("smoother")).summary
    assert est["nrmse"]["tau_ext"] < {1.0: 0.05, 2.0: 0.02, 5.0: 0.006}[frequency]
    assert est["sensors"]["shaft_torque_2"]["nrmse"] < {1.0: 0.06, 2.0: 0.03, 5.0: 0.01}[frequency]


def test_plant_files_carry_gears_and_refuse_a_zero_ratio(tmp_path):
    path = tmp_path / "rig.toml"
    write_plant(path, GEARED)
    assert "gear_ratios = [1.0, 4.0, 1.0]" in path.read_text()
    assert read_plant(path) == GEARED
    text = path.read_text().replace("gear_ratios = [1.0, 4.0, 1.0]", "gear_ratios = [1.0, 0.0, 1.0]")
    path.write_text(text)
    with pytest.raises(ConfigError, match=r"chain\.gear_ratios\[1\]: must be > 0"):
        load_plant(path)
    with pytest.raises(ConfigError, match=r"gear_ratios: expected one value or a list of 3"):
        Chain(C.inertias, 1.2, 0.004, gear_ratios=[1.0, 2.0])


def _geared_log(counts: int, seed: int = 1):
    from flexsense import Measurement, PositionLoop, multisine

    q = 2 * math.pi / counts
    run = simulate(GEARED, multisine(15, 1000.0, 0.3, (1.0, 300.0)), 1000.0, seed=seed,
                   measurement=Measurement(encoder_resolution=q),
                   loop=PositionLoop.for_plant(GEARED, velocity_bias=80.0))
    return log_from_simulation(run, encoder_resolution=q)[3000:]


HALF = dataclasses.replace(GEARED, chain=dataclasses.replace(
    GEARED.chain, stiffness=tuple(0.5 * k for k in GEARED.chain.stiffness)))


def test_the_output_error_fit_identifies_a_geared_chain_from_half_its_stiffness():
    """Broadband run at 80 rad/s, 1:4 stage at spring 2, uniform fit started from k at
    half the truth: measured k +0.04 %, c −0.02 %."""
    from flexsense import identify_chain_model

    got = identify_chain_model(HALF, _geared_log(16384))
    assert got.parameters["stiffness"][0] == pytest.approx(1.2, rel=1e-3)
    assert got.parameters["damping"][0] == pytest.approx(0.004, rel=5e-3)
    assert any(n.code == "gears" for n in got.notes)


def test_per_spring_behind_a_gear_the_encoder_s_quantum_decides():
    """Per spring, motor side only, from half the stiffness. With exact data the fit
    recovers every spring (k within 0.07 %); what biases the spring behind the gear is the
    motor encoder's quantum in the motion that drives the model (errors in variables):
    at 65,536 counts k within 2 % and c within 10 % (measured +0.18 % and −1.4 %); at
    16,384, k_2 +13 % and c_2 +57 %, but the quantum's allowance (the fit again with the
    encoder √2 coarser) widens their intervals to hold the truth (measured 1.66 and 1.58
    standard errors); at 8,192 the coarser quantum moves k_2 by a factor 1.83: refused."""
    from flexsense import identify_chain_model

    fine = identify_chain_model(HALF, _geared_log(65536), per_spring=True)
    assert fine.parameters["stiffness"] == pytest.approx((1.2,) * 3, rel=0.02)
    assert fine.parameters["damping"] == pytest.approx((0.004,) * 3, rel=0.10)
    coarse = identify_chain_model(HALF, _geared_log(16384), per_spring=True)
    k2, s2 = coarse.parameters["stiffness"][1], coarse.stderr["stiffness"][1]
    assert k2 == pytest.approx(1.36, rel=0.02) and abs(k2 - 1.2) < 2 * s2
    assert any(n.code == "quantum" and "the quantum's allowance" in n.message
               for n in coarse.notes)
    with pytest.raises(IdentificationError, match="the encoder's quantum decides stiffness 2"):
        identify_chain_model(HALF, _geared_log(8192), per_spring=True)


def test_what_does_not_model_gears_refuses_them(cli, tmp_path):
    plant, log = tmp_path / "p.toml", tmp_path / "run.csv"
    write_plant(plant, GEARED)
    write_log(log, log_from_simulation(interaction_run(GEARED, 2.0, n_samples=6000)))
    r = cli("estimate", "--plant", plant, log, "--method", "paper", "--out",
            tmp_path / "e.csv")
    assert r.code == 3 and "the paper's method models a chain without gears" in r.err
    assert not (tmp_path / "e.csv").exists()
    r = cli("identify", "chain", "--plant", plant, log, "--method", "corrected")
    assert r.code == 4 and "has gears" in r.err and "use --method model" in r.err
    # the paper's chain observer exported as C (it had been written, gears left out); its
    # motor-side observers alone (dob) model no spring, and are
    r = cli("export", "--plant", plant, "--fs", "1000", "--method", "paper", "--out",
            tmp_path / "c")
    assert r.code == 3 and "the paper's method models a chain without gears" in r.err
    assert not (tmp_path / "c").exists()
    assert cli("export", "--plant", plant, "--fs", "1000", "--method", "dob", "--out",
               tmp_path / "d").code == 0
    # and in the API: the chain observer's two faces and the offline chain (they had run,
    # the gears left out)
    from flexsense.observers.paper import PaperEstimator, paper_offline

    chain = PaperEstimator(GEARED, 1e-3)
    for run in (lambda: chain.run(np.zeros(100), np.zeros(100)),
                lambda: chain.step(0.0, 0.0),
                lambda: paper_offline(GEARED, np.zeros(100), np.zeros(100), 1e-3)):
        with pytest.raises(ConfigError, match="the paper's method models a chain without gears"):
            run()
    r = cli("validate", plant)
    assert r.code == 0 and "gears       1, 4, 1" in r.out
    assert Plant(BASE.actuator, GEARED.chain).chain.is_geared and not BASE.chain.is_geared


def test_identify_out_keeps_the_gears_for_estimate(cli, tmp_path):
    from flexsense import PositionLoop, multisine

    plant, log, out = tmp_path / "p.toml", tmp_path / "run.csv", tmp_path / "identified.toml"
    write_plant(plant, GEARED)
    write_log(log, log_from_simulation(simulate(
        GEARED, multisine(15, 1000.0, 0.3, (1.0, 300.0)), 1000.0, seed=1,
        loop=PositionLoop.for_plant(GEARED, velocity_bias=80.0)))[3000:])
    r = cli("identify", "chain", "--plant", plant, log, "--method", "model", "--out", out)
    assert r.code == 0, r.err
    assert read_plant(out).chain.gear_ratios == (1.0, 4.0, 1.0)
    r = cli("estimate", "--plant", out, log, "--method", "smoother", "--out", tmp_path / "e.csv")
    assert r.code == 0, r.err
