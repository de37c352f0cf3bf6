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
    identify_chain_model,
    log_from_simulation,
    preset,
    simulate,
)
from flexsense.errors import ConfigError, IdentificationError
from flexsense.io import load_plant, read_plant, write_log, write_plant
from flexsense.plant import SymbolicPlant, parameter_vector, state_matrices

BASE = preset("table1")
G = (1e-3, 1.5e-3, 2e-3)
GROUNDED = dataclasses.replace(BASE, chain=Chain(BASE.chain.inertias, BASE.chain.stiffness,
                                                 BASE.chain.damping, ground_damping=G))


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


def test_ground_coulomb_is_refused_until_it_is_modelled(tmp_path):
    path = tmp_path / "rig.toml"
    path.write_text("[actuator]\ninertia = 2e-5\ntorque_constant = 0.04\n[chain]\n"
                    "inertias = [5e-4]\nstiffness = 1.2\ndamping = 0.004\nground_coulomb = 0.01\n")
    with pytest.raises(ConfigError, match=r"ground_coulomb: Coulomb friction of the chain "
                                          r"masses to the frame is not modelled yet") as info:
        load_plant(path)
    assert str(path) in str(info.value)
    path.write_text(path.read_text().replace("ground_coulomb = 0.01", "ground_coulomb = 0.0"))
    assert load_plant(path).chain.is_free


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


def test_chain_identification_refuses_a_chain_with_ground_friction(cli, tmp_path):
    log = log_from_simulation(simulate(GROUNDED, np.zeros(5000), 1000.0, seed=0,
                                       loop=PositionLoop.for_plant(GROUNDED)))
    with pytest.raises(IdentificationError, match="friction to the frame"):
        identify_chain_model(GROUNDED, log)
    plant, path = tmp_path / "p.toml", tmp_path / "run.csv"
    write_plant(plant, GROUNDED)
    write_log(path, log)
    for method in ("corrected", "model"):
        r = cli("identify", "chain", "--plant", plant, path, "--method", method,
                "--out", tmp_path / "out.toml")
        assert r.code == 4 and "friction to the frame" in r.err
        assert len(r.err.strip().splitlines()) == 1 and not (tmp_path / "out.toml").exists()


def test_the_paper_method_warns_that_its_chain_is_free(cli, tmp_path):
    plant, path = tmp_path / "p.toml", tmp_path / "run.csv"
    write_plant(plant, GROUNDED)
    write_log(path, log_from_simulation(simulate(GROUNDED, np.zeros(6000), 1000.0, seed=0,
                                                 loop=PositionLoop.for_plant(GROUNDED))))
    r = cli("estimate", "--plant", plant, path, "--out", tmp_path / "e.csv")
    assert r.code == 0, r.err
    assert "warning: model: paper does not model the chain's friction to the frame" in r.err


def test_validate_shows_the_ground_damping(cli, tmp_path):
    path = tmp_path / "rig.toml"
    write_plant(path, GROUNDED)
    r = cli("validate", path)
    assert r.code == 0 and "to frame    0.001, 0.0015, 0.002 N m s/rad" in r.out
    assert json.loads(cli("validate", path, "--json").out)["chain"]["ground_damping"] == list(G)
