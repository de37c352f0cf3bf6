"""``flexsense lump`` and :func:`flexsense.plant.lumping.lump_chain` against closed forms:
springs in series, inertias through gears, the rigid mode, and the low modes of a chain
described element by element."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from flexsense import Actuator, Chain, Plant
from flexsense.errors import ConfigError
from flexsense.io import load_plant, write_plant
from flexsense.plant import modes
from flexsense.plant.lumping import lump_chain, lump_command


def _hub_chain() -> Plant:
    """Motor, a 1 g·cm² hub between a soft and a stiff spring, a heavy load behind a 1:3
    gear: the hub rings at 1e5 rad/s, the chain's one slow mode near 100 rad/s."""
    return Plant(Actuator(1e-3, 0.1), Chain([1e-7, 2e-3], [20.0, 5e3], [0.01, 0.02],
                                            gear_ratios=[1.0, 3.0]))


def test_a_light_hub_is_condensed_into_springs_in_series():
    """Closed form: the hub goes, k = k_a k_b' / (k_a + k_b') with spring a taken to the
    load's units (k_a r²), the gears multiply, the hub's inertia is shared by w = k_a' /
    (k_a' + k_b) and the dampers join by c = k² (c_a'/k_a'² + c_b/k_b²)."""
    plant = _hub_chain()
    got = lump_chain(plant, 2000.0)
    c = got.plant.chain
    ka, kb, r = 20.0 * 9.0, 5e3, 3.0
    k = ka * kb / (ka + kb)
    w = ka / (ka + kb)
    assert c.n == 1
    assert c.stiffness[0] == pytest.approx(k, rel=1e-12)
    assert c.gear_ratios == (3.0,)
    assert c.damping[0] == pytest.approx(k**2 * (0.01 * 9.0 / ka**2 + 0.02 / kb**2), rel=1e-12)
    assert got.plant.actuator.inertia == pytest.approx(1e-3 + w * 1e-7, rel=1e-12)
    assert c.inertias[0] == pytest.approx(2e-3 + (1 - w) * 1e-7 * r**2, rel=1e-12)
    assert got.masses == (((0, 1.0), (1, w)), ((1, 1.0 - w), (2, 1.0)))
    assert got.springs == ((1, 2),)
    assert got.mass_of(2) == 1
    with pytest.raises(ConfigError, match="mass 1 was condensed"):
        got.mass_of(1)


def test_a_kept_hub_is_merged_across_the_stiff_spring_in_its_own_units():
    """The hub carries an encoder: the stiff geared spring is made rigid, the mass behind
    joins the hub in the hub's units, J = J_hub + J_2 / r², and the spring after it starts
    in the hub's units (its gear now r); the slow modes stay."""
    plant = Plant(Actuator(1e-3, 0.1), Chain([1e-7, 2e-3, 1e-3], [20.0, 5e3, 10.0], 0.01,
                                             gear_ratios=[1.0, 3.0, 1.0]))
    got = lump_chain(plant, 2000.0, keep_masses=(1,))
    assert got.plant.chain.inertias == pytest.approx((1e-7 + 2e-3 / 9.0, 1e-3), rel=1e-12)
    assert got.plant.chain.stiffness == (20.0, 10.0)
    assert got.plant.chain.gear_ratios == (1.0, 3.0)
    assert got.mass_of(1) == 1 and got.mass_of(2) == 1 and got.mass_of(3) == 2
    # against the full plant's eigenproblem: the rigid coupling stiffens mode 2 a little
    # (measured +0.08 % and +1.7 %)
    full = modes(plant).omega
    assert got.modes_lumped[0] == pytest.approx(full[0], rel=3e-3)
    assert got.modes_lumped[1] == pytest.approx(full[1], rel=0.02)


def test_a_long_chain_keeps_its_low_modes_and_its_rigid_inertia():
    """Twelve masses, every other one a 2 g·cm² hub on a stiff coupling, two gears: lumped
    at 1 kHz, the six modes below Nyquist are kept to 1e-6 (measured 4e-8), the sensor
    masses stay whole, and the rigid inertia seen at the motor is the full plant's to
    rounding."""
    rng = np.random.default_rng(3)
    heavy = rng.uniform(2e-4, 2e-3, 6)
    inertias = [float(x) for pair in zip(heavy, [2e-8] * 6) for x in pair]
    stiffness = [float(x) for pair in zip(rng.uniform(20, 80, 6), [4e4] * 6) for x in pair]
    ratios = [1.0] * 12
    ratios[4], ratios[9] = 2.0, 3.0
    plant = Plant(Actuator(5e-4, 0.2), Chain(inertias, stiffness, 0.01, gear_ratios=ratios))
    got = lump_chain(plant, math.pi * 1000.0, keep_masses=(3, 7))
    assert got.modes_lumped[-1] <= math.pi * 1000.0
    assert len(got.modes_full) == 6 and got.worst_mode_error < 1e-6
    assert got.plant.chain.n == 6
    assert got.mass_of(3) != got.mass_of(7)

    def at_motor(p: Plant) -> float:
        return math.fsum(j / p.gear_product(i) ** 2 for i, j in enumerate(p.inertias))

    assert at_motor(got.plant) == pytest.approx(at_motor(plant), rel=1e-12)


def test_what_cannot_be_kept_is_refused_by_name():
    plant = _hub_chain()
    with pytest.raises(ConfigError, match=r"spring 2 rings at .* \(kept: mass 1 and mass 2\)"):
        lump_chain(plant, 2000.0, keep_masses=(1, 2))
    with pytest.raises(ConfigError, match="keep mass 5: the plant has masses 0..2"):
        lump_chain(plant, 2000.0, keep_masses=(5,))
    with pytest.raises(ConfigError, match="limit: expected a positive frequency"):
        lump_chain(plant, -1.0)


def test_the_command_writes_the_plant_and_names_the_columns(cli, tmp_path):
    full = tmp_path / "full.toml"
    write_plant(full, _hub_chain())
    out = tmp_path / "lumped.toml"
    r = cli("lump", full, "--fs", "1000", "--keep", "load_torque_2", "--out", out, "--json")
    assert r.code == 0, r.err
    doc = json.loads(r.out)
    assert doc["columns"] == {"load_torque_2": "load_torque_1"}
    assert doc["columns_option"] == "load_torque_1=load_torque_2"
    lumped = load_plant(out)
    assert lumped.chain.n == 1 and out.read_text().startswith("# lumped by `flexsense lump`")
    # a kept pair the rate cannot hold apart: one line, exit 3, nothing written
    bad = tmp_path / "bad.toml"
    r = cli("lump", full, "--fs", "1000", "--keep", "position_1,position_2", "--out", bad)
    assert r.code == 3 and len(r.err.strip().splitlines()) == 1 and not bad.exists()
    assert "no lumping keeps" in r.err
    r = cli("lump", full, "--fs", "1000", "--keep", "position_9", "--out", bad)
    assert r.code == 3 and "'position_9' is not an encoder" in r.err and not bad.exists()
    r = cli("lump", full, "--fs", "1000", "--out", full)
    assert r.code == 3 and not bad.exists()
    assert load_plant(full) == _hub_chain()  # the input is never replaced


def test_the_advice_is_a_command():
    assert lump_command("rig.toml", 1000.0, ["position_7", "load_torque_21"]) == (
        "run `flexsense lump rig.toml --fs 1000 --keep load_torque_21,position_7 "
        "--out rig_lumped.toml`")
