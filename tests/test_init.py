"""The chain's structure from the data (issue 30, Deliver 3): the inverse eigenvalue problem
against chains it must give back, the rational model against the plant's own modes, and
``flexsense init`` on simulated broadband logs (the simulator's chain as the truth; the
full table over rigs and seeds: ``python benchmarks/bench_init.py``)."""

from __future__ import annotations

import dataclasses
import json
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from flexsense import Chain, Plant, log_from_simulation, multisine, preset, simulate
from flexsense.errors import ConfigError
from flexsense.ident.frf import model_response
from flexsense.ident.rational import fit_rational
from flexsense.ident.structure import initial_plant
from flexsense.io import load_plant, write_log, write_plant
from flexsense.plant import modes
from flexsense.plant.inverse_modes import chain_from_modes

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from bench_init import MOTOR, broadband_log  # noqa: E402

sys.path.pop(0)


def _undamped(plant: Plant) -> Plant:
    chain = plant.chain
    return dataclasses.replace(plant, chain=dataclasses.replace(
        chain, damping=tuple(0.0 for _ in chain.damping)))


@settings(max_examples=30, deadline=None)
@given(st.lists(st.tuples(st.floats(1e-4, 1e-2), st.floats(0.1, 100.0)), min_size=1,
                max_size=6))
def test_the_inverse_problem_gives_back_the_chain_of_its_modes(elements):
    """Any free chain's resonances and anti-resonances at the motor, with the motor's
    inertia, give back its inertias and springs (to 1e-5 relative), where every mode moves
    the motor (a resonance 0.1 % or more from every anti-resonance: a mode that hardly
    moves the motor is hardly in its response, and the problem is ill-posed there)."""
    inertias, stiffness = zip(*elements)
    plant = _undamped(Plant(MOTOR, Chain(inertias, stiffness, 0.001)))
    free, clamped = modes(plant).omega, modes(plant, boundary="clamped").omega
    assume(np.min(np.abs(free[:, None] / clamped[None, :] - 1)) > 1e-3)
    got_j, got_k = chain_from_modes(MOTOR.inertia, free, clamped)
    assert np.allclose(got_j, inertias, rtol=1e-5) and np.allclose(got_k, stiffness, rtol=1e-5)


def test_frequencies_that_do_not_interlace_are_refused():
    with pytest.raises(ConfigError, match=r"interlace.*30 < 20"):
        chain_from_modes(1e-4, [20.0, 50.0], [30.0, 40.0])
    with pytest.raises(ConfigError, match="as many anti-resonances"):
        chain_from_modes(1e-4, [20.0], [10.0, 30.0])


def test_the_rational_model_finds_table_i_s_damped_modes():
    """The Table I plant's own response (held input, 1–400 rad/s): its three resonances and
    anti-resonances — the second and third heavily damped, no peak in |H| ω² — within
    0.3 % of the undamped chain's (the damping moves them by up to 0.25 %), and the
    gain far above the modes 1/J_m within 0.1 %."""
    plant = preset("table1")
    w = np.linspace(1.0, 400.0, 800)
    g = -(w**2) * model_response(plant, w) / plant.actuator.torque_constant
    fit = fit_rational(w, g, np.gradient(w) / w, 3)
    undamped = _undamped(plant)
    assert np.allclose(fit.resonances, modes(undamped).omega, rtol=3e-3)
    assert np.allclose(fit.anti_resonances, modes(undamped, boundary="clamped").omega, rtol=3e-3)
    assert 1 / (fit.high_gain * plant.actuator.inertia) == pytest.approx(1.0, abs=1e-3)


@pytest.fixture(scope="module")
def three_mass(tmp_path_factory):
    folder = tmp_path_factory.mktemp("init")
    plant = Plant(MOTOR, Chain((8e-4, 6e-4), (1.5, 0.9), 0.002))
    write_log(folder / "broad.csv", broadband_log(plant, 1))
    write_plant(folder / "act.toml", preset("table1-actuator"))
    return folder, plant


def test_init_writes_the_chain_the_log_shows(three_mass, cli):
    """3 masses (c = 0.002): the count right, every spring within 0.45 % and every inertia
    within 0.6 % (measured 0.41 %, 0.53 %; the issue's bound 20 %), the file's comments
    saying where each value came from and the log's J_m within 1 % of the actuator's."""
    folder, plant = three_mass
    out = folder / "start.toml"
    r = cli("init", folder / "broad.csv", "--plant", folder / "act.toml", "--out", out, "--json")
    assert r.code == 0, r.err
    got = load_plant(out)
    assert got.chain.n == 2 and got.actuator == MOTOR
    assert np.allclose(got.chain.stiffness, plant.chain.stiffness, rtol=0.0045)
    assert np.allclose(got.chain.inertias, plant.chain.inertias, rtol=0.006)
    assert json.loads(r.out)["motor_inertia_ratio"] == pytest.approx(1.0, abs=0.01)
    text = out.read_text()
    assert "rational models by springs, BIC" in text and "undamped chain" in text


def test_init_refuses_what_the_log_does_not_resolve(three_mass, cli, tmp_path):
    """More masses than the log shows (exit 4, the counts it resolves named), a log whose
    band ends below the first mode (exit 4), a count below two (exit 2, a usage error); nothing written."""
    folder, plant = three_mass
    out = tmp_path / "start.toml"
    r = cli("init", folder / "broad.csv", "--plant", folder / "act.toml", "--masses", "5",
            "--out", out)
    assert r.code == 4 and "does not resolve 5 masses" in r.err and not out.exists()
    r = cli("init", folder / "broad.csv", "--plant", folder / "act.toml", "--masses", "1",
            "--out", out)
    assert r.code == 2 and "--masses" in r.err and not out.exists()
    slow = 0.12 + multisine(30.0, 1000.0, 0.05, (1.0, 40.0), n_periods=3)
    write_log(tmp_path / "slow.csv", log_from_simulation(simulate(plant, slow, 1000.0,
                                                                  seed=2))[10000:])
    r = cli("init", tmp_path / "slow.csv", "--plant", folder / "act.toml", "--out", out)
    assert r.code == 4 and "shows no resonance" in r.err and not out.exists(), r.err


def test_init_finds_five_masses_where_the_motor_sees_every_mode():
    """A 5-mass chain whose every resonance lies at least 10.8 % from the nearest
    anti-resonance of the motor's response (c = 0.002): five masses, every spring within
    2.2 % and every inertia within 2 % (measured 1.9 %, 1.7 %; the issue's bound 20 %).
    Where a pair lies within 3.2 % or 0.8 % (the benchmark's other 5-mass rigs) the mode
    barely shows from the motor and ``init`` finds four: ``python benchmarks/bench_init.py``."""
    plant = Plant(MOTOR, Chain((4e-4, 4e-4, 4e-4, 4e-4), (2.0, 1.5, 1.0, 0.5), 0.002))
    found = initial_plant(plant, broadband_log(plant, 0)).plant.chain
    assert found.n == 4
    assert np.allclose(found.stiffness, plant.chain.stiffness, rtol=0.022, atol=0)
    assert np.allclose(found.inertias, plant.chain.inertias, rtol=0.02, atol=0)


def test_a_weak_mode_s_pair_two_percent_apart_is_not_taken_for_a_spare_order():
    """The benchmark's 5-mass chain whose pair at 114/118 rad/s lies 3.2 % apart (c =
    0.002), seed 3: the 5-spring model puts that pair 1.9 % apart (117.9/120.1 rad/s)
    and its spare order's pair 0.0 % apart; with pairs within 1 % taken as cancelling, not
    2 %, five masses are found, where four were: every spring within 2 % and every inertia
    within 1.5 % (measured 1.8 % and 1.2 %)."""
    plant = Plant(MOTOR, Chain((4e-4, 4e-4, 3e-4, 5e-4), (1.2, 2.0, 1.0, 1.5), 0.002))
    found = initial_plant(plant, broadband_log(plant, 3)).plant.chain
    assert found.n == 4
    assert np.allclose(found.stiffness, plant.chain.stiffness, rtol=0.02, atol=0)
    assert np.allclose(found.inertias, plant.chain.inertias, rtol=0.015, atol=0)
