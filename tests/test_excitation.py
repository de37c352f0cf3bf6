"""Excitation designs against closed forms, the simulator and seeded identifications."""

import dataclasses
import math

import numpy as np
import pytest

from flexsense import Actuator, Chain, DesignError, Measurement, PositionLoop, preset, simulate
from flexsense.excitation import (
    METHODS,
    band_energy_db,
    crest_factor,
    flexible_content,
    multisine,
    optimal_excitation,
    resonance_bands,
    rigid_excitation,
)
from flexsense.ident import identify_actuator, identify_chain_model
from flexsense.io import Log
from flexsense.plant import modes, starting_guess

FS = 1000.0


def frictionless(p):
    a = p.actuator
    return dataclasses.replace(p, actuator=Actuator(a.inertia, a.torque_constant, a.viscous_friction))


def test_bands_hold_the_resonances_of_the_stiffness_range():
    # ±20 % on k: the modes recomputed at 0.8 k and 1.2 k must lie inside the bands.
    # First order says ±10 % in ω; the exact shift down is √0.8 − 1 = −10.6 %, so a small
    # margin (2 %) is needed on top of the sensitivity widening (the default is 10 %).
    p = preset("table1")
    bands = resonance_bands(p, uncertainty={"stiffness": 0.2}, margin=0.02)
    for scale in (0.8, 1.2):
        q = dataclasses.replace(p, chain=Chain(p.chain.inertias, 1.2 * scale, 0.004))
        for boundary in ("free", "clamped"):
            for w in modes(q, boundary=boundary).omega:
                assert any(b.low * 0.999 <= w <= b.high * 1.001 for b in bands), (scale, w)


@pytest.mark.parametrize("name", ["table1", "five-mass"])
@pytest.mark.parametrize("method", METHODS)
def test_rigid_designs_keep_out_of_every_resonance(name, method):
    p = preset(name)
    x, design = rigid_excitation(p, 30, FS, 0.5, method=method)
    assert np.max(np.abs(x)) == pytest.approx(0.5)
    for boundary in ("free", "clamped"):
        for w in modes(p, boundary=boundary).omega:
            assert band_energy_db(x, FS, w, width=0.1) < -40, (boundary, w)
    assert design.crest_factor == pytest.approx(crest_factor(x))
    if method == "fourier":
        fc = flexible_content(p, x, FS)
        assert fc.to_rigid < 0.01


@pytest.mark.slow
@pytest.mark.parametrize("name", ["table1", "five-mass"])
def test_identification_from_the_rigid_design_meets_its_bounds(name):
    """The rigid design run on the rig (closed loop, constant speed, encoder and current
    noise), then the chain's output-error fit from a 17 % / 50 % wrong start: the
    identification issue's bounds, k within 0.5 %, c within 5 % (measured 0.01 %, 2 %)."""
    p = preset(name)
    x, _ = rigid_excitation(p, 30, FS, 1.0)
    res = simulate(p, x, FS, loop=PositionLoop.for_plant(p, velocity_bias=80.0), seed=1)
    start = starting_guess(p)
    r = identify_chain_model(start, Log(res.time[3000:], res.current[3000:],
                                               res.position[3000:]))
    assert r.parameters["stiffness"][0] == pytest.approx(1.2, rel=0.005)
    assert r.parameters["damping"][0] == pytest.approx(0.004, rel=0.05)


def test_shapers_cancel_residual_vibration_of_a_step():
    # a step of current on the two-mass rig rings at its free mode; a ZV/ZVD/EI-shaped
    # step (built here by its own definition: Σ w_j step(t − t_j)) leaves almost none
    from flexsense.excitation.shaping import _free_modes, shaper_impulses
    base = frictionless(preset("two-mass"))
    p = dataclasses.replace(base, chain=Chain(base.chain.inertias, 1.2, 0.0005))  # ζ ≈ 0.05
    wd, zeta = _free_modes(p)[0]
    assert wd == pytest.approx(float(modes(p).omega[0]) * math.sqrt(1 - zeta**2), rel=1e-3)
    n = np.arange(3000)

    def shaped(impulses):
        # each delayed step rises linearly over the sample it falls in (exact for the ZOH)
        return sum(w * 0.2 * np.clip(n - (100 + t * FS) + 1, 0, 1) for t, w in impulses)

    def ring(current):
        # residual oscillation of the twist after the shaper, its quasi-static trend removed
        res = simulate(p, current, FS, measurement=Measurement.exact())
        twist = (res.theta[:, 0] - res.theta[:, 1])[200:600]
        t = np.arange(twist.size)
        return np.ptp(twist - np.polyval(np.polyfit(t, twist, 2), t))

    ring0 = ring(shaped([(0.0, 1.0)]))
    for kind in ("ZV", "ZVD", "EI"):
        imp = shaper_impulses(kind, wd, zeta)
        assert sum(w for _, w in imp) == pytest.approx(1.0)
        assert ring(shaped(imp)) < 0.1 * ring0, kind


def test_min_crest_phases_keep_the_lines_and_lower_the_crest():
    a = multisine(10, FS, 1.0, (1.0, 60.0), phases="schroeder")
    b = multisine(10, FS, 1.0, (1.0, 60.0), phases="min-crest")
    assert crest_factor(b) < crest_factor(a)
    sa, sb = np.abs(np.fft.rfft(a)), np.abs(np.fft.rfft(b))
    lines = sa > 1e-6 * sa.max()
    np.testing.assert_array_equal(lines, sb > 1e-6 * sb.max())
    # flat amplitudes on the lines, before and after
    assert np.ptp(sb[lines]) < 1e-9 * sb.max()


@pytest.mark.slow
def test_optimal_chain_design_beats_plain_and_predicts_the_errors():
    p = frictionless(preset("table1"))
    x, d = optimal_excitation(p, "chain", 20, FS, 0.3)
    ps = d.predicted_std
    assert ps["plain:stiffness"] >= 2 * ps["stiffness"]
    assert ps["plain:damping"] >= 2 * ps["damping"]
    assert np.max(np.abs(x)) == pytest.approx(0.3)
    start = dataclasses.replace(p, chain=Chain(p.chain.inertias, 1.1, 0.005))
    errs = []
    for seed in range(1, 6):
        res = simulate(p, x, FS, seed=seed, measurement=Measurement(0.0, 1e-3))
        r = identify_chain_model(start, Log(res.time[2000:], res.current[2000:],
                                                   res.position[2000:]))
        errs.append((r.parameters["stiffness"][0] - 1.2, r.parameters["damping"][0] - 0.004))
    rms = np.sqrt(np.mean(np.square(errs), axis=0))
    for value, name in zip(rms, ("stiffness", "damping")):
        assert 0.5 <= value / ps[name] <= 2.0, (name, value, ps[name])


@pytest.mark.slow
def test_optimal_actuator_design_predicts_the_errors():
    p = frictionless(preset("table1-actuator"))
    x, d = optimal_excitation(p, "actuator", 20, FS, 0.5)
    errs = []
    for seed in range(1, 13):
        res = simulate(p, x, FS, seed=seed, measurement=Measurement(0.0, 1e-3))
        r = identify_actuator(p, Log(res.time, res.current, res.position))
        errs.append([r.parameters[k] - getattr(p.actuator, k)
                     for k in ("inertia", "viscous_friction", "coulomb_friction")])
    rms = np.sqrt(np.mean(np.square(errs), axis=0))
    for value, name in zip(rms, ("inertia", "viscous_friction", "coulomb_friction")):
        assert 0.5 <= value / d.predicted_std[name] <= 2.0, name


@pytest.mark.slow
def test_actuator_design_stays_above_the_closed_form_information_bound():
    # for any current with |i| <= i_max, a parameter known alone cannot be found better than
    # σ/(√N max|regressor|): |sign θ̇| = 1, |θ̇| <= k_t i_max/B, |θ̈| <= 2 k_t i_max/J
    p = preset("table1-actuator")
    a, i_max, duration = p.actuator, 0.5, 10.0
    x, d = optimal_excitation(p, "actuator", duration, FS, i_max)
    sigma, root_n = a.torque_constant * 1e-3, math.sqrt(duration * FS)
    bound = {"inertia": sigma * a.inertia / (2 * a.torque_constant * i_max * root_n),
             "viscous_friction": sigma * a.viscous_friction / (a.torque_constant * i_max * root_n),
             "coulomb_friction": sigma / root_n, "offset": sigma / root_n}
    ps = d.predicted_std
    for name, low in bound.items():
        assert ps[name] >= low * (1 - 1e-9), name
        assert ps["plain:" + name] >= low * (1 - 1e-9), name
    assert ps["plain:viscous_friction"] >= 2 * ps["viscous_friction"]
    assert ps["plain:inertia"] > ps["inertia"] and ps["plain:coulomb_friction"] > ps["coulomb_friction"]
    # the offset's regressor is 1 on every sample: the plain multisine is already at the bound
    assert ps["offset"] == pytest.approx(bound["offset"], rel=0.05)


def test_bad_designs(cli, tmp_path):
    with pytest.raises(DesignError, match="i_max"):
        optimal_excitation(preset("table1"), "chain", 10, FS, 0.0)
    with pytest.raises(DesignError, match="speed limit"):
        optimal_excitation(preset("table1-actuator"), "actuator", 10, FS, 1.0, velocity_limit=0.01)
    out = tmp_path / "e.csv"
    r = cli("excite", "--plant", "table1", "--kind", "rigid", "--duration", "0.5", "--fs", "1000",
            "--amplitude", "0.5", "--out", out)
    assert r.code == 3 and "too short" in r.err and "lengthen the duration" in r.err
    assert not out.exists()
    r = cli("excite", "--plant", "table1", "--kind", "rigid", "--duration", "20", "--fs", "1000",
            "--amplitude", "0.5", "--json", "--out", out)
    assert r.code == 0, r.err
    import json
    doc = json.loads(r.out)
    assert doc["schema_version"] == 1 and doc["flexible_content"]["to_rigid"] < 0.01
    t, i = np.loadtxt(out, delimiter=",", skiprows=1, unpack=True)
    assert np.max(np.abs(i)) == pytest.approx(0.5) and t[1] - t[0] == pytest.approx(1e-3)


def test_the_crest_factor_of_a_sine_is_root_two_at_any_scale():
    """A sine's crest factor is √2 (here to 1e-6 over 1000 periods); at 1e300 A its square
    overflowed and the command printed "crest factor 0". A signal of zeros has none."""
    x = np.sin(2 * np.pi * np.arange(100_000) / 100)
    assert crest_factor(x) == pytest.approx(np.sqrt(2), rel=1e-6)
    assert crest_factor(1e300 * x) == pytest.approx(np.sqrt(2), rel=1e-6)
    assert np.isnan(crest_factor(np.zeros(10)))
