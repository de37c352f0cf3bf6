"""Viscous friction of the chain masses to the frame (issue 14, second part): the plant,
its files, the two models (CasADi and numpy), the simulator against a closed form, and the
Kalman smoother that removes the phantom external torque a free-chain model reports."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from flexsense import (
    Chain,
    EstimateOptions,
    PositionLoop,
    estimate_log,
    log_from_simulation,
    preset,
    simulate,
)
from flexsense.errors import ConfigError
from flexsense.io import load_plant, read_plant, write_log, write_plant
from flexsense.plant import SymbolicPlant, parameter_vector, state_matrices

BASE = preset("table1")
G = (1e-3, 1.5e-3, 2e-3)
GROUNDED = dataclasses.replace(BASE, chain=Chain(BASE.chain.inertias, BASE.chain.stiffness,
                                                 BASE.chain.damping, ground_damping=G))
#: friction to the frame a drive's current can pay at 20 rad/s (with G the loop saturates)
GROUNDED_SOFT = dataclasses.replace(BASE, chain=Chain(BASE.chain.inertias, 1.2, 0.004,
                                                      ground_damping=(1.6e-4, 1.8e-4, 2e-4)))


def test_ground_damping_is_per_mass_and_checked():
    assert GROUNDED.chain.ground_damping == G and not GROUNDED.chain.is_free
    assert BASE.chain.ground_damping == (0.0, 0.0, 0.0) and BASE.chain.is_free
    with pytest.raises(ConfigError, match=r"ground_damping: expected one value or a list of 3 "
                                          r"\(one per mass"):
        Chain(BASE.chain.inertias, 1.2, 0.004, ground_damping=[1e-3, 1e-3])
    with pytest.raises(ConfigError, match=r"ground_damping\[1\]: must be >= 0"):
        Chain(BASE.chain.inertias, 1.2, 0.004, ground_damping=[1e-3, -1e-3, 0.0])


def test_the_casadi_model_and_its_numpy_twin_agree_with_ground_damping():
    a_sym, b_sym = SymbolicPlant(3).state_space(parameter_vector(GROUNDED))
    a, b = state_matrices(GROUNDED)
    np.testing.assert_allclose(np.asarray(a_sym), a, rtol=1e-14, atol=0)
    np.testing.assert_allclose(np.asarray(b_sym), b, rtol=1e-14, atol=0)
    size = GROUNDED.n_dof
    for i, g in enumerate(G, start=1):  # −g_i θ̇_i / J_i on mass i's acceleration
        free = state_matrices(BASE)[0][size + i, size + i]
        assert a[size + i, size + i] - free == pytest.approx(-g / BASE.chain.inertias[i - 1],
                                                             rel=1e-12)


def test_plant_files_carry_ground_damping(tmp_path):
    path = tmp_path / "rig.toml"
    write_plant(path, GROUNDED)
    assert "ground_damping = [0.001, 0.0015, 0.002]" in path.read_text()
    assert read_plant(path) == GROUNDED
    write_plant(path, BASE)
    assert "ground_damping" not in path.read_text()  # old files stay as they were


def test_ground_coulomb_is_per_mass_checked_and_round_trips(tmp_path):
    path = tmp_path / "rig.toml"
    path.write_text("[actuator]\ninertia = 2e-5\ntorque_constant = 0.04\n[chain]\n"
                    "inertias = [5e-4, 6e-4]\nstiffness = 1.2\ndamping = 0.004\n"
                    "ground_coulomb = [0.01, 0.02]\n")
    plant = load_plant(path)
    assert plant.chain.ground_coulomb == (0.01, 0.02) and not plant.chain.is_free
    write_plant(tmp_path / "out.toml", plant)
    assert "ground_coulomb = [0.01, 0.02]" in (tmp_path / "out.toml").read_text()
    assert read_plant(tmp_path / "out.toml") == plant
    for bad, message in (("[0.01]", r"ground_coulomb: expected one value or a list of 2 \(one "
                                    r"per mass"),
                         ("[0.01, -0.02]", r"ground_coulomb\[1\]: must be >= 0")):
        path.write_text(path.read_text().replace("ground_coulomb = [0.01, 0.02]",
                                                 f"ground_coulomb = {bad}"))
        with pytest.raises(ConfigError, match=message) as info:
            load_plant(path)
        assert str(path) in str(info.value)
        path.write_text(path.read_text().replace(f"ground_coulomb = {bad}",
                                                 "ground_coulomb = [0.01, 0.02]"))


def test_at_constant_speed_the_drive_pays_every_mass_s_coulomb_friction_to_the_frame():
    """Closed form: at a steady speed v the mean motor torque is B_m v + F_c + Σ f_i
    (measured 3e-6 relative: the loop's ripple on the quantized encoder)."""
    f = (0.01, 0.02, 0.015)
    plant = dataclasses.replace(BASE, chain=Chain(BASE.chain.inertias, 1.2, 0.004,
                                                  ground_coulomb=f))
    run = simulate(plant, np.zeros(10_000), 1000.0, seed=0,
                   loop=PositionLoop.for_plant(plant, velocity_bias=10.0))
    act = plant.actuator
    torque = act.torque_constant * float(np.mean(run.true_current[5000:]))
    assert torque == pytest.approx(act.viscous_friction * 10.0 + act.coulomb_friction + sum(f),
                                   rel=2e-5)


@pytest.mark.parametrize("method", ["smoother", "kalman"])
def test_the_estimators_model_coulomb_friction_to_the_frame(method):
    """0.05 N m sin(3 t) on mass 3 of a chain turning one way (10 rad/s plus a
    multisine) with Coulomb friction to the frame on every mass. Measured NRMSE with the
    term: smoother 0.0029, Kalman 0.043; with the free-chain model 1.28 for both."""
    from flexsense import multisine
    from flexsense.plant import TorqueProfile

    f = (0.01, 0.02, 0.015)
    plant = dataclasses.replace(BASE, chain=Chain(BASE.chain.inertias, 1.2, 0.004,
                                                  ground_coulomb=f))
    run = simulate(plant, multisine(10.0, 1000.0, 0.2, (1.0, 30.0)), 1000.0, seed=0,
                   external=[TorqueProfile(3, "sine", 0.05, 3.0)],
                   loop=PositionLoop.for_plant(plant, velocity_bias=10.0))
    log = log_from_simulation(run)
    with_term = estimate_log(plant, log, EstimateOptions(method)).summary["nrmse"]["tau_ext"]
    free = estimate_log(BASE, log, EstimateOptions(method)).summary["nrmse"]["tau_ext"]
    assert with_term < {"smoother": 0.004, "kalman": 0.055}[method]
    assert free > 1.0


def test_at_constant_speed_the_drive_pays_every_mass_s_ground_friction():
    """Closed form: at a steady speed v the mean motor torque is (B_m + Σ g_i) v + F_c."""
    v = 20.0
    run = simulate(GROUNDED, np.zeros(20_000), 1000.0, seed=0,
                   loop=PositionLoop.for_plant(GROUNDED, velocity_bias=v, bias_ramp=2.0))
    act = GROUNDED.actuator
    steady = slice(10_000, None)
    torque = act.torque_constant * float(np.mean(run.true_current[steady]))
    assert float(np.mean(run.omega[steady, -1])) == pytest.approx(v, rel=1e-6)  # 7e-9
    # measured 3.6e-7 relative (the loop's ripple on the quantized encoder)
    assert torque == pytest.approx((act.viscous_friction + sum(G)) * v + act.coulomb_friction,
                                   rel=5e-6)


@pytest.mark.parametrize("method", ["smoother", "kalman"])
def test_the_estimators_remove_the_phantom_torque_of_ground_friction(method):
    """0.05 N m sin(2t) on mass 3 of a chain moving at 5 rad/s with friction to the frame.
    Measured NRMSE with the term: smoother 0.0010, Kalman 0.0102; with the free-chain model
    0.651 for both (a phantom torque of 13 times the true one's RMS)."""
    t = np.arange(20_000) / 1000.0
    tau = np.zeros((t.size, 3))
    tau[:, 2] = 0.05 * np.sin(2.0 * t)
    log = log_from_simulation(simulate(GROUNDED, np.zeros(t.size), 1000.0, external=tau, seed=1,
                                       loop=PositionLoop.for_plant(GROUNDED, velocity_bias=5.0)))
    with_term = estimate_log(GROUNDED, log, EstimateOptions(method)).summary["nrmse"]["tau_ext"]
    free = estimate_log(BASE, log, EstimateOptions(method)).summary["nrmse"]["tau_ext"]
    assert with_term < {"smoother": 0.002, "kalman": 0.015}[method]
    assert free > 0.5


def test_only_the_output_error_fit_identifies_a_chain_with_ground_friction(cli, tmp_path):
    """The corrected fit (eq. 33–35) models a free chain: refused with exit 4. The model
    fit takes the ground damping as known: from k at half the truth, measured k −0.059 %,
    c +0.03 % on this log."""
    from flexsense import multisine

    run = simulate(GROUNDED_SOFT, multisine(8.0, 1000.0, 0.3, (1.0, 300.0)), 1000.0, seed=1,
                   loop=PositionLoop.for_plant(GROUNDED_SOFT, velocity_bias=20.0))
    log = log_from_simulation(run)[3000:]
    plant, path = tmp_path / "p.toml", tmp_path / "run.csv"
    half = dataclasses.replace(GROUNDED_SOFT, chain=dataclasses.replace(
        GROUNDED_SOFT.chain, stiffness=(0.6, 0.6, 0.6)))
    write_plant(plant, half)
    write_log(path, log)
    r = cli("identify", "chain", "--plant", plant, path, "--method", "corrected",
            "--out", tmp_path / "out.toml")
    assert r.code == 4 and "friction to the frame" in r.err and "use --method model" in r.err
    assert len(r.err.strip().splitlines()) == 1 and not (tmp_path / "out.toml").exists()
    r = cli("identify", "chain", "--plant", plant, path, "--method", "model", "--json")
    assert r.code == 0, r.err
    doc = json.loads(r.out)
    assert doc["parameters"]["stiffness"] == pytest.approx(1.2, rel=1.5e-3)
    assert doc["parameters"]["damping"] == pytest.approx(0.004, rel=3e-3)
    assert any(n["code"] == "unknowns" and "taken from the plant: ground_damping" in n["message"]
               for n in doc["notes"])


def test_the_paper_method_warns_that_its_chain_is_free(cli, tmp_path):
    plant, path = tmp_path / "p.toml", tmp_path / "run.csv"
    write_plant(plant, GROUNDED)
    write_log(path, log_from_simulation(simulate(GROUNDED, np.zeros(6000), 1000.0, seed=0,
                                                 loop=PositionLoop.for_plant(GROUNDED))))
    r = cli("estimate", "--plant", plant, path, "--method", "paper", "--out",
            tmp_path / "e.csv")
    assert r.code == 0, r.err
    assert "warning: model: paper does not model the chain's friction to the frame" in r.err


def test_validate_shows_the_ground_damping(cli, tmp_path):
    path = tmp_path / "rig.toml"
    write_plant(path, GROUNDED)
    r = cli("validate", path)
    assert r.code == 0 and "to frame    0.001, 0.0015, 0.002 N m s/rad" in r.out
    assert json.loads(cli("validate", path, "--json").out)["chain"]["ground_damping"] == list(G)
