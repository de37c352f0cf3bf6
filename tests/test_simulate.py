"""The simulator against python-control, conservation of energy and closed forms."""

import importlib
import math

import control
import numpy as np
import pytest

from flexsense import (
    Actuator,
    Chain,
    ConfigError,
    DataError,
    Measurement,
    Plant,
    PositionLoop,
    TorqueProfile,
    multisine,
    preset,
    simulate,
)
from flexsense.plant import mass_damping_stiffness, state_matrices

FS = 1000.0


def frictionless(plant: Plant) -> Plant:
    a = plant.actuator
    return Plant(Actuator(a.inertia, a.torque_constant, a.viscous_friction), plant.chain)


def test_open_loop_matches_python_control_forced_response():
    p = frictionless(preset("table1"))
    rng = np.random.default_rng(7)
    n = 5000
    current = rng.normal(0, 0.3, n)
    ext = rng.normal(0, 0.01, (n, 3))
    res = simulate(p, current, FS, external=ext, measurement=Measurement.exact())
    a, b = state_matrices(p)
    dsys = control.c2d(control.ss(a, b, np.eye(a.shape[0]), 0), 1 / FS, "zoh")
    t = np.arange(n) / FS
    out = control.forced_response(dsys, T=t, U=np.vstack([current, ext.T]))
    states = out.states.T
    ours = np.hstack([res.theta, res.omega])
    scale = np.abs(states).max(axis=0)
    np.testing.assert_allclose(ours / scale, states / scale, atol=1e-9)
    np.testing.assert_array_equal(res.position, res.theta[:, 0])
    np.testing.assert_array_equal(res.current, current)


def test_free_undamped_chain_conserves_energy():
    p = Plant(Actuator(2e-5, 0.04), Chain((1e-3, 5e-4, 8e-4, 3e-4), (1.0, 2.0, 0.7, 1.5), 0.0))
    m, _, k = mass_damping_stiffness(p)
    rng = np.random.default_rng(1)
    x0 = rng.normal(size=10) * np.r_[np.full(5, 0.1), np.full(5, 1.0)]
    res = simulate(p, np.zeros(20000), FS, measurement=Measurement.exact(), x0=x0)
    q, v = res.theta, res.omega
    energy = 0.5 * np.einsum("ti,ij,tj->t", v, m, v) + 0.5 * np.einsum("ti,ij,tj->t", q, k, q)
    assert np.max(np.abs(energy / energy[0] - 1)) < 1e-10
    # the free chain's momentum is conserved too
    mom = v @ np.diag(m)
    assert np.max(np.abs(mom - mom[0])) < 1e-12 * np.abs(v @ np.diag(m)).max() + 1e-15


def test_zoh_step_response_of_rigid_motor_is_exact():
    # unloaded frictionless motor: θ(t) = k_t i t² / (2 J) exactly at the samples
    p = Plant(Actuator(2e-5, 0.04))
    res = simulate(p, np.full(1000, 0.1), FS, measurement=Measurement.exact())
    t = res.time
    np.testing.assert_allclose(res.theta[:, 0], 0.04 * 0.1 * t**2 / (2 * 2e-5), rtol=1e-12)


def test_coulomb_friction_sticks_below_and_slides_above_breakaway():
    fc = 2e-3
    p = Plant(Actuator(2e-5, 0.04, coulomb_friction=fc))
    below = simulate(p, np.full(2000, 0.9 * fc / 0.04), FS, measurement=Measurement.exact())
    assert np.max(np.abs(below.theta)) < 1e-12
    np.testing.assert_allclose(below.friction, -0.9 * fc, rtol=1e-9)
    i = 2 * fc / 0.04
    above = simulate(p, np.full(2000, i), FS, measurement=Measurement.exact())
    acc = (0.04 * i - fc) / 2e-5
    np.testing.assert_allclose(above.omega[1:, 0], acc * above.time[1:], rtol=1e-9)


def test_position_loop_static_stiffness_closed_form():
    # PD loop holding θ_ref = 0 against a constant torque on the last mass:
    # k_t·kp·θ_m = τ (no friction), and the chain twists by τ Σ 1/k_l.
    p = frictionless(preset("table1"))
    loop = PositionLoop.for_plant(p, bandwidth=8.0)
    tau = 0.02
    res = simulate(p, np.zeros(40000), FS, loop=loop,
                   external=[TorqueProfile(3, "step", tau, 0.0)], measurement=Measurement.exact())
    theta_m = tau / (p.actuator.torque_constant * loop.kp)
    assert res.theta[-1, 0] == pytest.approx(theta_m, rel=1e-6)
    twist = res.theta[-1, 3] - res.theta[-1, 0]
    assert twist == pytest.approx(tau * 3 / 1.2, rel=1e-6)
    assert res.tau_ref[-1] == pytest.approx(-tau, rel=1e-6)


def test_current_saturation_and_quantization():
    p = preset("table1")
    loop = PositionLoop.for_plant(p, bandwidth=30.0, i_max=0.2)
    res = simulate(p, np.zeros(3000), FS, loop=loop,
                   external=[TorqueProfile(1, "step", 0.05, 0.1)], seed=4)
    assert np.max(np.abs(res.true_current)) == pytest.approx(0.2, rel=1e-12)
    q = 2 * math.pi / 16384
    np.testing.assert_allclose(res.position / q, np.round(res.position / q), atol=1e-6)
    assert np.max(np.abs(res.position - res.theta[:, 0])) <= q / 2 + 1e-15
    noise = res.current - res.true_current
    assert np.std(noise) == pytest.approx(1e-3, rel=0.1)


def test_seed_reproducibility():
    p = preset("two-mass")
    u = np.random.default_rng(0).normal(0, 0.2, 500)
    a = simulate(p, u, FS, seed=11)
    b = simulate(p, u, FS, seed=11)
    c = simulate(p, u, FS, seed=12)
    np.testing.assert_array_equal(a.current, b.current)
    assert not np.array_equal(a.current, c.current)


def test_reflected_torque_balances_chain_momentum():
    # Σ J_i θ̈_i = τ_ref + Σ τ_ext (eq. 37): check via the momentum change over a sample
    # (frictionless, so that τ_ref is smooth and the trapezoid rule is accurate)
    p = frictionless(preset("table1"))
    t = np.arange(4000) / FS
    u = 0.2 * np.sin(3 * t) + 0.1 * np.sin(11 * t)
    ext = np.column_stack([0.01 * np.sin(2 * t), np.zeros_like(t), 0.02 * np.cos(5 * t)])
    res = simulate(p, u, FS, external=ext, measurement=Measurement.exact())
    j = np.array(p.chain.inertias)
    mom = res.omega[:, 1:] @ j
    dmom = np.diff(mom) * FS
    # momentum change over a sample = mean of τ_ref over the interval + held τ_ext
    tau_mid = 0.5 * (res.tau_ref[1:] + res.tau_ref[:-1])
    err = dmom - tau_mid - ext[:-1].sum(axis=1)
    assert np.max(np.abs(err)) < 5e-4 * np.max(np.abs(res.tau_ref))  # trapezoid-limited; a sign error gives O(1)


def test_bad_simulation_inputs():
    p = preset("table1")
    with pytest.raises(DataError, match=r"expected shape \(N,\)"):
        simulate(p, np.zeros((10, 2)), FS)
    with pytest.raises(DataError, match="NaN"):
        simulate(p, np.array([0.0, np.nan, 0.0]), FS)
    with pytest.raises(DataError, match=r"expected shape \(10, 3\)"):
        simulate(p, np.zeros(10), FS, external=np.zeros((10, 2)))


def test_the_compiled_simulator_is_the_virtual_machine_s(monkeypatch):
    """Issue 19: the block function compiled by CasADi's JIT (forced here on a short run)
    against the virtual machine: the same encoder counts over 20 s of the closed loop at
    5 rad/s with Coulomb friction (measured: identical), the states to 1e-9 of their
    range; the compiled function is kept for the same rig."""
    sim_module = importlib.import_module("flexsense.plant.simulate")  # the module, not the function
    plant = preset("table1")
    current = multisine(20.0, 1000.0, 0.3, (1.0, 20.0))
    loop = PositionLoop.for_plant(plant, velocity_bias=5.0)
    monkeypatch.setattr(sim_module, "COMPILE_ABOVE", float("inf"))
    vm = simulate(plant, current, 1000.0, loop=loop, seed=1)
    monkeypatch.setattr(sim_module, "COMPILE_ABOVE", 0.0)
    sim_module._COMPILED.clear()
    fast = simulate(plant, current, 1000.0, loop=loop, seed=1)
    runners = list(sim_module._COMPILED.values())
    assert len(runners) == 1 and runners[0].compiled
    np.testing.assert_array_equal(fast.position, vm.position)
    span = np.ptp(vm.theta, axis=0)
    assert np.all(np.max(np.abs(fast.theta - vm.theta), axis=0) <= 1e-9 * span)
    again = simulate(plant, current, 1000.0, loop=loop, seed=1)
    assert list(sim_module._COMPILED.values()) == runners  # kept, not compiled again
    np.testing.assert_array_equal(again.position, fast.position)


def test_without_a_compiler_the_virtual_machine_runs(tmp_path):
    """No C compiler on PATH: the JIT fails and the simulation runs in the virtual machine,
    with the same result (a subprocess with an empty PATH)."""
    import subprocess
    import sys

    code = ("import numpy as np\n"
            "from flexsense import PositionLoop, preset, simulate, multisine\n"
            "import importlib\n"
            "s = importlib.import_module('flexsense.plant.simulate')\n"
            "s.COMPILE_ABOVE = 0.0\n"
            "p = preset('table1')\n"
            "r = simulate(p, multisine(2.0, 1000.0, 0.3, (1.0, 20.0)), 1000.0, "
            "loop=PositionLoop.for_plant(p), seed=1)\n"
            "print([v.compiled for v in s._COMPILED.values()], repr(float(r.position.sum())))\n")
    env = {"PATH": str(tmp_path), "HOME": str(tmp_path)}
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                          cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    compiled, total = done.stdout.split("] ")
    assert compiled == "[False"
    plant = preset("table1")
    ref = simulate(plant, multisine(2.0, 1000.0, 0.3, (1.0, 20.0)), 1000.0,
                   loop=PositionLoop.for_plant(plant), seed=1)
    assert float(total) == float(ref.position.sum())


def test_external_none_is_no_torque_and_a_callable_is_one_line():
    """``external=None`` is the default (no torque: the same log as without it); a
    function of time, which the API does not take, is a ConfigError naming what it does."""
    plant = preset("table1")
    u = multisine(1.0, 1000.0, 0.1, (1.0, 30.0))
    a, b = simulate(plant, u, 1000.0, seed=0), simulate(plant, u, 1000.0, seed=0, external=None)
    assert np.array_equal(a.theta, b.theta) and not np.any(b.tau_ext)
    with pytest.raises(ConfigError, match=r"external: expected an array of shape \(1000, 3\) "
                       r"or a sequence of TorqueProfile, found function"):
        simulate(plant, u, 1000.0, external=lambda t: 0.0)
