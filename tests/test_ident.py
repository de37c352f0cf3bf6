"""Identification against simulator truth, closed forms, an independent solver and EMPS."""

import json

import numpy as np
import pytest
import scipy.io
import scipy.optimize
import scipy.signal
from conftest import EMPS

from flexsense import Actuator, Chain, IdentificationError, Measurement, Plant, PositionLoop, preset, simulate
from flexsense.excitation import multisine, rigid_excitation
from flexsense.ident import (
    compress,
    identify_actuator,
    identify_chain,
    identify_chain_model,
    solve_bounded,
)
from flexsense.ident.chain import chain_response
from flexsense.ident.lsq import _problem, compress_instrumented, with_residuals_of
from flexsense.io import Log, log_from_simulation
from flexsense.plant import modes, starting_guess, to_scipy
from flexsense.plant.linear import mass_damping_stiffness

FS = 1000.0


# ---------------------------------------------------------------- least squares
def test_compressed_matches_uncompressed_well_conditioned():
    rng = np.random.default_rng(0)
    a = rng.normal(size=(200_000, 4))
    x0 = np.array([1.5, -2.0, 0.3, 4.0])
    b = a @ x0 + rng.normal(0, 0.1, a.shape[0])
    ref = np.linalg.lstsq(a, b, rcond=None)[0]
    sol = solve_bounded(compress(a, b, "abcd"), [None] * 4)
    np.testing.assert_allclose(sol.x, ref, rtol=1e-8)
    assert sol.condition_number < 1.1
    assert sol.status == "optimal"


def test_compressed_stays_correct_ill_conditioned():
    # columns scaled over 8 decades and nearly collinear (equilibrated condition ~ 3e3)
    rng = np.random.default_rng(1)
    n = 100_000
    base = rng.normal(size=n)
    a = np.column_stack([base * 1e4, (base + 1e-3 * rng.normal(size=n)) * 1e-4,
                         rng.normal(size=n), np.ones(n)])
    x0 = np.array([2e-4, 3e4, 0.5, -1.0])
    b = a @ x0 + rng.normal(0, 1e-2, n)
    # reference: QR-based lstsq on equilibrated columns (unscaled lstsq would truncate
    # the small singular value at its default rcond)
    d = 1 / np.linalg.norm(a, axis=0)
    ref = np.linalg.lstsq(a * d, b, rcond=None)[0] * d
    sol = solve_bounded(compress(a, b, "abcd"), [None] * 4)
    assert sol.condition_number > 1e3
    np.testing.assert_allclose(sol.x, ref, rtol=1e-6)


def test_rank_deficient_is_refused():
    rng = np.random.default_rng(2)
    c = rng.normal(size=1000)
    a = np.column_stack([c, 2 * c, rng.normal(size=1000)])
    with pytest.raises(IdentificationError, match="rank-deficient"):
        solve_bounded(compress(a, rng.normal(size=1000), ("x", "y", "z")), [None] * 3)


def test_bounds_match_scipy_lsq_linear_and_problem_is_dpp():
    rng = np.random.default_rng(3)
    a = rng.normal(size=(5000, 3))
    b = a @ np.array([1.0, -0.5, 2.0]) + rng.normal(0, 0.1, 5000)
    sol = solve_bounded(compress(a, b, "xyz"), [0.0, 0.0, None])
    ref = scipy.optimize.lsq_linear(a, b, bounds=([0, 0, -np.inf], [np.inf] * 3), tol=1e-12)
    np.testing.assert_allclose(sol.x, ref.x, atol=1e-7)
    assert sol.x[1] == pytest.approx(0.0, abs=1e-9) and sol.active == ("y",)
    prob = _problem(3, (True, True, False))[0]
    assert prob.is_dpp()


# ---------------------------------------------------------------- experiment 1
def actuator_log(plant, seed=5, duration=20.0):
    u = multisine(duration, FS, 0.3, (1.0, 50.0))
    res = simulate(plant, u, FS, loop=PositionLoop.for_plant(plant), seed=seed)
    return Log(res.time, res.current, res.position)


def test_actuator_closed_loop_noisy_log():
    p = preset("table1-actuator")
    r = identify_actuator(p, actuator_log(p))
    a = p.actuator
    assert r.parameters["inertia"] == pytest.approx(a.inertia, rel=0.01)
    assert r.parameters["viscous_friction"] == pytest.approx(a.viscous_friction, rel=0.05)
    assert r.parameters["coulomb_friction"] == pytest.approx(a.coulomb_friction, rel=0.10)
    assert abs(r.parameters["offset"]) < 0.05 * a.coulomb_friction
    assert r.details["delta_inertia"] == pytest.approx(r.parameters["inertia"] - a.inertia)
    assert any(n.code == "torque_constant" and "anchored" in n.message for n in r.notes)


def test_wrong_anchor_scales_everything_by_the_same_factor():
    # README "What the paper leaves out", 1: anchoring k_t 10 % high scales J, B, F_c by 1.1 as well
    p = preset("table1-actuator")
    run = actuator_log(p)
    good = identify_actuator(p, run)
    a = p.actuator
    high = Plant(Actuator(a.inertia, 1.1 * a.torque_constant))
    bad = identify_actuator(high, run)
    for name in ("inertia", "viscous_friction", "coulomb_friction"):
        assert bad.parameters[name] / good.parameters[name] == pytest.approx(1.1, rel=1e-6)


def test_added_inertia_run_identifies_the_torque_constant():
    true = preset("table1-actuator")
    a = true.actuator
    heavier = Plant(Actuator(2 * a.inertia, a.torque_constant, a.viscous_friction, a.coulomb_friction))
    run1 = actuator_log(true, seed=1)
    r2 = actuator_log(heavier, seed=2)
    run2 = Log(r2.time, r2.current, r2.position, added_inertia=a.inertia)
    nominal = Plant(Actuator(3e-5, 0.05))  # deliberately wrong nominal values
    r = identify_actuator(nominal, run1, second=run2)
    assert r.method == "added-inertia"
    assert r.parameters["torque_constant"] == pytest.approx(a.torque_constant, rel=0.01)
    assert r.parameters["inertia"] == pytest.approx(a.inertia, rel=0.01)


def test_constant_velocity_is_rank_deficient():
    p = preset("table1-actuator")
    res = simulate(p, np.full(5000, 0.0), FS, loop=PositionLoop.for_plant(p, velocity_bias=30.0,
                   bias_ramp=0.5), measurement=Measurement.exact())
    run = Log(res.time[2000:], res.current[2000:], res.position[2000:])
    with pytest.raises(IdentificationError, match="rank-deficient|identically zero"):
        identify_actuator(p, run)


# ---------------------------------------------------------------- experiment 2
def rigid_log(plant, noise, seed=5):
    u = multisine(23, FS, 1.0, (0.3, 1.5))
    res = simulate(plant, u, FS, loop=PositionLoop.for_plant(plant, velocity_bias=80.0), seed=seed,
                   measurement=Measurement() if noise else Measurement.exact())
    return Log(res.time[3000:], res.current[3000:], res.position[3000:])


@pytest.mark.parametrize("name", ["table1", "five-mass"])
def test_rigid_mode_fit_noise_free_paper_bias_and_correction(name):
    p = preset(name)
    run = rigid_log(p, noise=False)
    paper = identify_chain(p, run, method="paper")
    corrected = identify_chain(p, run, method="corrected")
    j = np.array(p.chain.inertias)
    s = np.cumsum(j[::-1])[::-1]
    factor = np.sum((s / s[0]) ** 2)  # README "What the paper leaves out", 2, closed form
    assert paper.parameters["stiffness"][0] == pytest.approx(1.2 / factor, rel=0.005)
    assert corrected.parameters["stiffness"][0] == pytest.approx(1.2, rel=0.005)
    assert corrected.parameters["damping"][0] == pytest.approx(0.004, rel=0.05)
    assert corrected.details["stiffness_factor"] == pytest.approx(factor, rel=1e-9)


def test_rigid_mode_fit_with_noise_stays_within_its_measured_bias():
    # 1 mA current noise: the double integral of eq. 33 makes an errors-in-variables
    # bias (see flexsense/ident/chain.py); k is still within 3 %
    p = preset("table1")
    r = identify_chain(p, rigid_log(p, noise=True), method="corrected")
    assert r.parameters["stiffness"][0] == pytest.approx(1.2, rel=0.03)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["table1", "two-mass"])
def test_model_method_on_broadband_noisy_log(name):
    p = preset(name)
    u = multisine(15, FS, 0.3, (1.0, 300.0))
    res = simulate(p, u, FS, loop=PositionLoop.for_plant(p, velocity_bias=80.0), seed=5)
    run = Log(res.time[3000:], res.current[3000:], res.position[3000:])
    start = starting_guess(p)  # 17 %, 50 % off
    r = identify_chain_model(start, run)
    assert r.parameters["stiffness"][0] == pytest.approx(1.2, rel=0.005)
    assert r.parameters["damping"][0] == pytest.approx(0.004, rel=0.05)
    assert r.solver.status == "converged"


def test_resonant_log_is_refused_by_rigid_methods():
    p = preset("table1")
    u = multisine(10, FS, 0.3, (1.0, 300.0))
    res = simulate(p, u, FS, loop=PositionLoop.for_plant(p), seed=5)
    with pytest.raises(IdentificationError, match=r"excite below .* rad/s; the log has .* % .* above"):
        identify_chain(p, Log(res.time, res.current, res.position), method="corrected")


def test_statespace_export_poles_are_the_modes():
    p = Plant(preset("table1").actuator, Chain(preset("table1").chain.inertias, 1.2, 0.0))
    a0 = Plant(Actuator(p.actuator.inertia, p.actuator.torque_constant), p.chain)
    ss = to_scipy(a0)
    w = np.sort(np.abs(np.linalg.eigvals(ss.A).imag))[::2][1:]
    np.testing.assert_allclose(w, modes(a0).omega, rtol=1e-9)
    control = pytest.importorskip("control")
    from flexsense.plant import to_control
    sys = to_control(a0)
    np.testing.assert_allclose(np.asarray(control.evalfr(sys, 3j))[0, 0],
                               (ss.C @ np.linalg.solve(3j * np.eye(8) - ss.A, ss.B))[0, 0], rtol=1e-12)


# ---------------------------------------------------------------- command line and EMPS
def test_cli_identify_chain_then_estimate(cli, tmp_path):
    log = tmp_path / "broad.csv"
    assert cli("simulate", "--plant", "two-mass", "--signal", "multisine", "--amplitude", "0.3",
               "--band", "1:300", "--duration", "8", "--fs", "1000", "--loop", "position",
               "--out", log).code == 0
    start = tmp_path / "start.toml"
    start.write_text("[actuator]\ninertia = 2.09e-5\ntorque_constant = 0.0406\n"
                     "viscous_friction = 5e-5\ncoulomb_friction = 2e-3\n"
                     "[chain]\ninertias = [1.64985e-3]\nstiffness = 1.0\ndamping = 0.006\n")
    out = tmp_path / "ident.toml"
    r = cli("identify", "chain", "--plant", start, log, "--method", "model", "--json", "--out", out)
    assert r.code == 0, r.err
    doc = json.loads(r.out)
    assert doc["schema_version"] == 1 and doc["kind"] == "chain" and doc["method"] == "model"
    assert set(doc["fit"]) == {"rms_residual", "fit_percent", "condition_number", "n_samples"}
    assert set(doc["solver"]) == {"name", "status", "solve_time"}
    assert doc["parameters"]["stiffness"] == pytest.approx(1.2, rel=0.01)
    r = cli("estimate", "--plant", out, log, "--json", "--out", tmp_path / "est.csv")
    assert r.code == 0, r.err


def test_cli_too_short_log_exit_4(cli, tmp_path):
    log = tmp_path / "short.csv"
    assert cli("simulate", "--plant", "table1-actuator", "--signal", "multisine", "--duration",
               "0.15", "--fs", "1000", "--band", "10:100", "--out", log).code == 0
    r = cli("identify", "actuator", "--plant", "table1-actuator", log, "--bandwidth", "20")
    assert r.code == 4 and "too few for a 20 rad/s band" in r.err
    assert len(r.err.strip().splitlines()) == 1


@pytest.mark.skipif(not (EMPS / "DATA_EMPS.mat").exists(),
                    reason=f"EMPS data not found at {EMPS} (the shared data folder is absent)")
def test_emps_reference_values(cli, tmp_path):
    d = scipy.io.loadmat(EMPS / "DATA_EMPS.mat")
    t, qm, vir = (d[k].ravel() for k in ("t", "qm", "vir"))
    gtau = float(d["gtau"].ravel()[0])
    log = tmp_path / "emps.csv"
    np.savetxt(log, np.column_stack([t, vir, qm]), delimiter=",", header="t,vir,qm",
               comments="", fmt="%.17g")
    plant = tmp_path / "emps.toml"
    plant.write_text(f"[actuator]\ninertia = 90.0\ntorque_constant = {gtau!r}\n")
    r = cli("identify", "actuator", "--plant", plant, log, "--columns",
            "time=t,current=vir,position=qm", "--current-timing", "sampled", "--json")
    assert r.code == 0, r.err
    # the delay check on a real log: its residual least at -0.33 samples, no warning
    assert "input_delay" not in r.err
    got = json.loads(r.out)["parameters"]
    assert got["inertia"] == pytest.approx(95.1089, rel=0.01)
    assert got["viscous_friction"] == pytest.approx(203.5034, rel=0.01)
    assert got["coulomb_friction"] == pytest.approx(20.3935, rel=0.01)
    assert got["offset"] == pytest.approx(-3.1648, rel=0.02)
    # the output-error fit (position matched, nothing differentiated), started from the
    # regression, on the same real log: measured J −1.0 %, B_m −2.5 %, F_c +2.3 % from the
    # published IDIM-LS values, its J interval (± 0.85) covering them
    r = cli("identify", "actuator", "--plant", plant, log, "--columns",
            "time=t,current=vir,position=qm", "--current-timing", "sampled", "--json",
            "--method", "model")
    assert r.code == 0, r.err
    doc = json.loads(r.out)
    got = doc["parameters"]
    assert got["inertia"] == pytest.approx(95.1089, rel=0.02)
    assert got["viscous_friction"] == pytest.approx(203.5034, rel=0.04)
    assert got["coulomb_friction"] == pytest.approx(20.3935, rel=0.04)
    assert abs(got["inertia"] - 95.1089) < 2 * doc["stderr"]["inertia"]
    # the Coulomb friction left out: B_m comes out twice the published value (+101 %); the
    # residual steps with the direction of motion (2.7 standard errors, 0.006 fitted right)
    r = cli("identify", "actuator", "--plant", plant, log, "--columns",
            "time=t,current=vir,position=qm", "--current-timing", "sampled", "--no-coulomb")
    assert r.code == 0 and "warning: direction_residual: the residual is" in r.err, r.err


def test_instrumental_variables_remove_the_errors_in_variables_bias():
    """Synthetic errors in variables: the regressor is observed with noise that also
    enters b. 2SLS through compress_instrumented equals the closed form (ZᵀA)⁻¹Zᵀb,
    its residual is b − A x, and it is unbiased where least squares is not."""
    rng = np.random.default_rng(3)
    n = 400_000
    s = rng.normal(size=n)                    # the true regressor
    z = s + 0.5 * rng.normal(size=n)          # an instrument: correlated with s, not the noise
    e = rng.normal(size=n)
    a = np.column_stack([s - 0.8 * e, np.ones(n)])  # observed with noise ...
    b = 2.0 * s + 0.3 + 0.2 * e + 0.1 * rng.normal(size=n)  # ... that b carries too
    zz = np.column_stack([z, np.ones(n)])
    inst, plain = compress_instrumented(a, b, zz, ("k", "c"))
    sol = with_residuals_of(solve_bounded(inst, [0.0, None]), plain)
    closed = np.linalg.solve(zz.T @ a, zz.T @ b)
    np.testing.assert_allclose(sol.x, closed, rtol=1e-8)
    assert sol.rss == pytest.approx(float(np.sum((b - a @ sol.x) ** 2)), rel=1e-8)
    assert sol.x[0] == pytest.approx(2.0, rel=0.01)
    ls = np.linalg.lstsq(a, b, rcond=None)[0]
    assert ls[0] < 1.5  # least squares: attenuated by the regressor noise


@pytest.mark.parametrize("name", ["table1", "five-mass"])
def test_corrected_fit_on_the_rigid_design(name):
    """flexsense's rigid-mode design (Fourier synthesis below the first band, 2 A peak) at
    constant speed, with encoder and current noise: the corrected fit (centre-of-inertia
    and dynamic corrections, instrumental variables) meets the identification bounds,
    k within 0.5 %, c within 5 % (without the dynamic correction the 5-mass rig's k came
    out −0.6 %; at 1 A peak the 5-mass damping spreads ±4 % over seeds)."""
    p = preset(name)
    x, _ = rigid_excitation(p, 30, FS, 2.0)
    res = simulate(p, x, FS, loop=PositionLoop.for_plant(p, velocity_bias=80.0), seed=2)
    r = identify_chain(p, log_from_simulation(res)[3000:], method="corrected")
    assert r.parameters["stiffness"][0] == pytest.approx(1.2, rel=0.005)
    assert r.parameters["damping"][0] == pytest.approx(0.004, rel=0.05)
    assert abs(r.details["dynamic_stiffness_factor"] - 1) < 0.02


def test_chain_response_equals_lsim():
    """The modal first-order-hold chain response against scipy.signal.lsim (which also
    interpolates the input linearly) on the 5-mass chain."""
    ch = preset("five-mass").chain
    t = np.arange(6000) * 1e-3
    acc = np.sin(3 * t) + 0.3 * np.sin(17 * t) + 0.5
    n = ch.n
    _, d, k = mass_damping_stiffness(Plant(Actuator(1.0, 1.0), ch))
    kc, dc = k[1:, 1:], d[1:, 1:]
    jinv = 1.0 / np.asarray(ch.inertias)
    a = np.block([[np.zeros((n, n)), np.eye(n)], [-jinv[:, None] * kc, -jinv[:, None] * dc]])
    b = np.concatenate([np.zeros(n), -np.ones(n)])[:, None]
    c = np.zeros((1, 2 * n))
    c[0, 0], c[0, n] = -ch.stiffness[0], -ch.damping[0]
    x0 = np.concatenate([-np.linalg.solve(kc, np.asarray(ch.inertias)) * acc[0], np.zeros(n)])
    _, ref, _ = scipy.signal.lsim(scipy.signal.StateSpace(a, b, c, np.zeros((1, 1))), acc, t,
                                  X0=x0)
    got = chain_response(ch, acc, 1e-3)
    assert np.max(np.abs(got - ref)) <= 1e-9 * np.max(np.abs(ref))
