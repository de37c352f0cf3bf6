"""The estimators on long chains (issue 19): the Riccati equation solved by doubling where
the Schur method fails, the smoother's backward pass on innovations, the sampled process
noise without overflow, detectability instead of full observability — against the
simulator's truth and the 5-mass figure at the same excitation."""

from __future__ import annotations

import dataclasses
import sys

import numpy as np
import pytest
import scipy.linalg
from conftest import REPO, SHARED

from flexsense import EstimateOptions, PositionLoop, estimate_log, log_from_simulation, multisine, preset, simulate
from flexsense.observers import TorqueModel, kalman_design
from flexsense.observers.kalman import _van_loan
from flexsense.plant import Actuator, Chain, ObserverGains, Plant

AALTO = SHARED / "data" / "aalto"


def uniform(masses: int) -> Plant:
    """The five-mass preset's shaft (1.65e-3 kg·m², compliance 5/1.2 rad/(N·m)) cut into
    ``masses`` equal pieces."""
    return dataclasses.replace(preset("table1"), chain=Chain(
        inertias=(1.64985e-3 / masses,) * masses, stiffness=1.2 * masses / 5,
        damping=0.004 * masses / 5))


def fixed_intensity(method: str) -> EstimateOptions:
    """The intensity at the torque model's default: the design on a long chain is what is
    tested here, not the search (tests/test_tuning.py), which costs 20-odd designs."""
    return EstimateOptions(method, torque_intensity="default")


def log_of(plant: Plant, amplitude: float = 0.05, n: int = 20_000):
    ext = np.zeros((n, plant.n_masses))
    ext[:, -1] = amplitude * np.sin(2e-3 * np.arange(n))
    run = simulate(plant, multisine(n / 1000.0, 1000.0, amplitude, (1.0, 30.0)), 1000.0, seed=3,
                   external=ext, loop=PositionLoop.for_plant(plant, velocity_bias=1.0))
    return log_from_simulation(run)


@pytest.fixture(scope="module")
def five_mass():
    """The 5-mass figures at the same excitation and intensity: smoother 0.00119, Kalman
    0.0381."""
    plant = uniform(5)
    log = log_of(plant)
    return {m: estimate_log(plant, log, fixed_intensity(m)).summary["nrmse"]["tau_ext"]
            for m in ("smoother", "kalman")}


@pytest.mark.parametrize("masses", [15, 30])
def test_long_chains_are_estimated_within_twice_the_five_mass_figure(five_mass, masses):
    """15 and 30 masses: the Schur method refuses them (P's condition number 2e16–6e16),
    the doubling solves them. NRMSE of τ_ext measured at the kind's default intensity:
    smoother 0.00117 and 0.00117 (5-mass 0.00119), causal filter 0.0387 and 0.0368 (5-mass
    0.0381); asserted within the issue's 2× of the 5-mass figure."""
    plant = uniform(masses)
    log = log_of(plant)
    for method in ("smoother", "kalman"):
        est = estimate_log(plant, log, fixed_intensity(method))
        assert est.design.riccati == "doubling"
        assert est.summary["nrmse"]["tau_ext"] < 2.0 * five_mass[method], method


def test_the_doubling_solves_the_riccati_equation():
    """On 30 masses: P's residual in the Riccati equation within 1e-12 of P, P and
    P[k|k] positive semi-definite to rounding, the smoother's gain stable."""
    d = kalman_design(uniform(30), 1e-3, model=TorqueModel(kind="integrated-random-walk"))
    a, c, q, r, p = d.a, d.c, d.q, d.r, d.p_pred
    resid = a @ p @ a.T - a @ p @ c.T @ np.linalg.solve(c @ p @ c.T + r, c @ p @ a.T) + q - p
    assert d.riccati == "doubling"
    assert np.max(np.abs(resid)) <= 1e-12 * np.max(np.abs(p))
    for m in (p, d.p_filt, d.p_smooth):
        assert np.linalg.eigvalsh(m).min() >= -1e-12 * np.abs(m).max()
    assert np.max(np.abs(np.linalg.eigvals(d.smoother_gain))) < 1.0


def test_a_design_the_schur_method_takes_is_as_it_was():
    """The presets are solved as before: SciPy's Schur solution, the gain from it."""
    for name in ("table1", "five-mass", "two-mass"):
        d = kalman_design(preset(name), 1e-3)
        assert d.riccati == "schur"
        p = scipy.linalg.solve_discrete_are(d.a.T, d.c.T, d.q, d.r)
        np.testing.assert_array_equal(d.p_pred, p)
        np.testing.assert_array_equal(d.gain, p @ d.c.T @ np.linalg.inv(d.c @ p @ d.c.T + d.r))


def test_the_sampled_process_noise_doubles_back_exactly():
    """Van Loan's exponential over dt/8 doubled three times equals it over dt (Table I's
    augmented model, where one exponential does not overflow): 1e-12 relative."""
    plant = preset("table1")
    d = kalman_design(plant, 1e-3)
    rng = np.random.default_rng(0)
    a = scipy.linalg.logm(d.a).real / 1e-3
    g = rng.standard_normal((a.shape[0], 2))
    qc = g @ g.T
    direct = _van_loan(a, qc, 1e-3)
    half = _van_loan(a, qc, 1e-3 / 8)
    phi = scipy.linalg.expm(a * 1e-3 / 8)
    for _ in range(3):
        half, phi = half + phi @ half @ phi.T, phi @ phi
    assert np.max(np.abs(half - direct)) <= 1e-12 * np.max(np.abs(direct))


def _aalto_unlumped() -> Plant:
    sys.path.insert(0, str(REPO / "examples"))
    from aalto_bench import read_bench_data

    b = read_bench_data(AALTO / "TestBenchData.m")
    ratios = [1.0 / g for g in b["GearRatios"][:len(b["StiffnessK"])]]
    return Plant(Actuator(b["inertias"][0], 1.0),
                 Chain(b["inertias"][1:], b["StiffnessK"], b["DampingC"], gear_ratios=ratios),
                 ObserverGains(100.0, 100.0))


@pytest.mark.skipif(not (AALTO / "TestBenchData.m").exists(),
                    reason=f"the Aalto bench's data are not in {AALTO}")
def test_the_unlumped_aalto_bench_is_estimated():
    """22 masses from TestBenchData.m's nominal values (gears 3 and 4, springs of
    30 N·m/rad to 190 kN·m/rad, overdamped modes up to 4e5 rad/s at 1 kHz): refused
    before (an overflowing process noise, a mode the motor cannot see); NRMSE of τ_ext
    measured smoother 0.0021, causal filter 0.0064 (1 N·m of torque and excitation:
    the rig is 40× the 5-mass one's inertia); asserted 0.003 and 0.009."""
    plant = _aalto_unlumped()
    assert plant.n_masses == 21
    log = log_of(plant, amplitude=1.0)
    smooth = estimate_log(plant, log, EstimateOptions("smoother"))
    causal = estimate_log(plant, log, EstimateOptions("kalman"))
    assert smooth.summary["nrmse"]["tau_ext"] < 0.003
    assert causal.summary["nrmse"]["tau_ext"] < 0.009


def test_a_long_chain_is_fitted_though_the_log_does_not_show_its_whole_initial_state():
    """identify_chain_model on 15 uniform masses (k = 1.2 each), a broadband log at 80
    rad/s: 4 of the 30 initial twist directions (far, fast-decaying modes) are not
    determined by the log — refused before, as if k were not — and are now left at the
    log's first twist while the other 26 and k, c are fitted: measured k +0.006 %,
    c −0.22 % (20 k samples); asserted 0.05 % and 1 %."""
    from flexsense import identify_chain_model
    from flexsense.plant import starting_guess

    true = dataclasses.replace(preset("table1"), chain=Chain(
        inertias=(1.64985e-3 / 15,) * 15, stiffness=1.2, damping=0.004))
    loop = PositionLoop.for_plant(true, velocity_bias=80.0)
    log = log_from_simulation(simulate(true, multisine(23.0, 1000.0, 0.3, (1.0, 300.0)), 1000.0,
                                       loop=loop, seed=1))[3000:]
    got = identify_chain_model(starting_guess(true), log)
    assert abs(got.parameters["stiffness"][0] / 1.2 - 1) < 5e-4
    assert abs(got.parameters["damping"][0] / 0.004 - 1) < 0.01
    assert any(note.code == "initial_state" and "determines 26 of the 30 directions" in note.message
               for note in got.notes)
