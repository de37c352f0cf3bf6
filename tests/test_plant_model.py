"""The plant model against closed forms, and the CasADi model against its numpy twin."""

import math

import numpy as np
import pytest

from flexsense import Actuator, Chain, ConfigError, Plant, SymbolicPlant, preset
from flexsense.plant import (
    mass_damping_stiffness,
    modes,
    parameter_vector,
    quasi_static_compliance,
    state_matrices,
)


def two_mass(jm=2e-5, j1=1.6e-3, k=1.2, c=0.0):
    return Plant(Actuator(inertia=jm, torque_constant=0.04), Chain((j1,), k, c))


def test_two_mass_natural_frequencies_closed_form():
    jm, j1, k = 2.09e-5, 1.65e-3, 1.2
    p = two_mass(jm, j1, k)
    free = modes(p, boundary="free").omega
    clamped = modes(p, boundary="clamped").omega
    assert free[0] == pytest.approx(math.sqrt(k * (1 / jm + 1 / j1)), rel=1e-12)
    assert clamped[0] == pytest.approx(math.sqrt(k / j1), rel=1e-12)


def test_two_mass_frequency_sensitivity_closed_form():
    jm, j1, k = 2.09e-5, 1.65e-3, 1.2
    p = two_mass(jm, j1, k)
    w = math.sqrt(k * (1 / jm + 1 / j1))
    s = modes(p).sensitivity[0]
    # p = (J_m, k_t, B_m, J_1, k_1, c_1)
    assert s[0] == pytest.approx(-k / (2 * w * jm**2), rel=1e-10)
    assert s[3] == pytest.approx(-k / (2 * w * j1**2), rel=1e-10)
    assert s[4] == pytest.approx(w / (2 * k), rel=1e-10)
    assert s[1] == s[2] == s[5] == 0.0


def test_centre_of_inertia_factor_on_table1_matches_design_note():
    # README "What the paper leaves out", 2: factor Σ (S_l/S_1)² ≈ 1.61 on Table I; k = 1.2 gives k_fit ≈ 0.74
    p = preset("table1")
    j = np.array(p.chain.inertias)
    s = np.array([j.sum(), j[1:].sum(), j[2:].sum()])
    factor = np.sum((s / s[0]) ** 2)
    qs = quasi_static_compliance(p)
    assert qs.stiffness * 1.2 == pytest.approx(factor, rel=1e-12)
    assert factor == pytest.approx(1.61, abs=0.01)
    assert qs.equivalent_stiffness == pytest.approx(0.74, abs=0.01)


def test_quasi_static_compliance_against_static_deflection():
    # Rigid acceleration a: solve the chain's static deflection under inertial loads
    # directly and compare θ_m − θ_c per unit τ_ref with the closed form.
    p = Plant(Actuator(1e-5, 0.05), Chain((1e-3, 2e-3, 5e-4, 7e-4), (1.0, 3.0, 0.5, 2.0), 0.01))
    _, _, k = mass_damping_stiffness(p)
    j = np.array(p.chain.inertias)
    a = 1.0
    defl = np.linalg.solve(k[1:, 1:], -j * a)  # θ_i − θ_m with the motor held
    theta_c = np.sum(j * defl) / j.sum()
    tau_ref = j.sum() * a
    assert -theta_c / tau_ref == pytest.approx(quasi_static_compliance(p).stiffness, rel=1e-12)


@pytest.mark.parametrize("name", ["table1", "two-mass", "five-mass"])
def test_symbolic_matches_numpy(name):
    p = preset(name)
    sym = SymbolicPlant(p.n_masses)
    pv = parameter_vector(p)
    m, d, k = (np.asarray(x) for x in sym.matrices(pv))
    m2, d2, k2 = mass_damping_stiffness(p)
    for x, y in ((m, m2), (d, d2), (k, k2)):
        np.testing.assert_allclose(x, y, rtol=1e-10, atol=0)
    a, b = (np.asarray(x) for x in sym.state_space(pv))
    a2, b2 = state_matrices(p)
    np.testing.assert_allclose(a, a2, rtol=1e-10, atol=1e-10 * np.abs(a2).max())
    np.testing.assert_allclose(b, b2, rtol=1e-10, atol=1e-10 * np.abs(b2).max())
    ck, cc = (float(x) for x in sym.compliance(pv))
    qs = quasi_static_compliance(p)
    assert ck == pytest.approx(qs.stiffness, rel=1e-10)
    assert cc == pytest.approx(qs.damping, rel=1e-10)
    for boundary in ("free", "clamped"):
        ref = modes(p, boundary=boundary)
        # start Newton away from the answer: it must converge on its own
        rng = np.random.default_rng(3)
        guess = type(ref)(ref.omega * (1 + 0.02 * rng.standard_normal(ref.omega.size)),
                          ref.shapes * (1 + 0.02 * rng.standard_normal(ref.shapes.shape)),
                          ref.sensitivity, boundary)
        got = sym.modes(pv, guess)
        np.testing.assert_allclose(got.omega, ref.omega, rtol=1e-10)
        np.testing.assert_allclose(got.shapes, ref.shapes, rtol=1e-8,
                                   atol=1e-10 * np.abs(ref.shapes).max())
        scale = np.abs(ref.sensitivity).max(axis=1, keepdims=True)
        np.testing.assert_allclose(got.sensitivity / scale, ref.sensitivity / scale, atol=1e-10)


def test_sensitivity_matches_finite_differences():
    p = preset("table1")
    ref = modes(p)
    fields = {0: ("actuator", "inertia"), 3: ("J", 0), 5: ("J", 2), 6: ("k", 0), 8: ("k", 2)}
    for col, (kind, idx) in fields.items():
        def omega(scale, kind=kind, idx=idx):
            if kind == "actuator":
                a = Actuator(p.actuator.inertia * scale, p.actuator.torque_constant)
                return modes(Plant(a, p.chain)).omega
            j, k = list(p.chain.inertias), list(p.chain.stiffness)
            (j if kind == "J" else k)[idx] *= scale
            return modes(Plant(p.actuator, Chain(tuple(j), tuple(k), 0.0))).omega
        h = 1e-5
        value = parameter_vector(p)[col]
        fd = (omega(1 + h) - omega(1 - h)) / (2 * h * value)
        scale = np.abs(ref.sensitivity[:, col]).max()
        np.testing.assert_allclose(fd, ref.sensitivity[:, col], rtol=1e-6, atol=1e-7 * scale)


def test_mode_shapes_are_mass_normalised_eigenvectors():
    p = preset("five-mass")
    m, _, k = mass_damping_stiffness(p)
    md = modes(p)
    np.testing.assert_allclose(md.shapes.T @ m @ md.shapes, np.eye(5), atol=1e-10)
    np.testing.assert_allclose(k @ md.shapes, m @ md.shapes * md.omega**2, atol=1e-8)


def test_unloaded_actuator_has_no_modes():
    with pytest.raises(ConfigError, match=r"modal analysis needs a \[chain\]"):
        modes(preset("table1-actuator"))
