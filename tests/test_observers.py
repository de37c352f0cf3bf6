"""The paper's observers against simulator ground truth and closed forms."""

import math

import numpy as np
import pytest

from flexsense import (
    Actuator,
    Measurement,
    ObserverDesignError,
    Plant,
    PositionLoop,
    preset,
    simulate,
)
from flexsense.dsp import DiscreteFilter, proper_derivative, zero_phase_lowpass
from flexsense.errors import DataError
from flexsense.excitation import multisine
from flexsense.observers import (
    ActuatorVariations,
    ChainObserver,
    CompensatedDoubleIntegrator,
    DisturbanceObserver,
    PaperEstimator,
    ReflectedTorqueObserver,
    RigidMotion,
    paper_offline,
)
from flexsense.plant import interaction_run

FS = 1000.0
DT = 1 / FS


def rms(x):
    return float(np.sqrt(np.mean(np.square(x))))


@pytest.mark.parametrize("form", ["velocity", "acceleration"])
def test_dob_step_time_constant(form):
    # a step load torque τ_L from t0 on a current-free motor: d = −τ_L, and d̂ follows
    # −τ_L (1 − exp(−g (t − t0))) (eqs. 18–19)
    # (the samples describe a signal linear between them: the acceleration step is put
    # mid-interval, where its linear interpolation is centred)
    j, k, g, tau_l = 2.09e-5, 0.0406, 100.0, 0.01
    t0 = 0.1 if form == "velocity" else 0.1005
    t = np.arange(2000) * DT
    acc = np.where(t >= t0, -tau_l / j, 0.0)
    vel = np.where(t >= t0, -tau_l / j * (t - t0), 0.0)
    dob = DisturbanceObserver(j, k, g, DT, form=form)
    d = dob.run(np.zeros_like(t), vel if form == "velocity" else acc)
    frac = -d / tau_l
    k63 = np.argmax(frac >= 1 - math.exp(-1))
    # interpolate the crossing time
    t63 = t[k63 - 1] + (1 - math.exp(-1) - frac[k63 - 1]) / (frac[k63] - frac[k63 - 1]) * DT
    assert t63 - t0 == pytest.approx(1 / g, rel=0.02)
    assert frac[-1] == pytest.approx(1.0, abs=1e-9)


def test_dob_converges_to_disturbance_with_exact_parameters():
    # constant current against a constant load on a frictionless motor, noise-free:
    # d = J θ̈ − k i = −load, exactly, and d̂ → d
    act = Actuator(2.09e-5, 0.0406, offset=0.004)
    res = simulate(Plant(act), np.full(3000, 0.2), FS, measurement=Measurement.exact())
    vel = proper_derivative(1, 1000.0, 1, DT).run(res.position)
    d = DisturbanceObserver(act.inertia, act.torque_constant, 100.0, DT).run(res.current, vel)
    assert d[-1] == pytest.approx(-0.004, rel=1e-6)


def fig4_log(freq, n=30000, seed=1, noise=True):
    p = preset("table1")
    return p, interaction_run(p, freq, n_samples=n, seed=seed,
                              measurement=Measurement() if noise else Measurement.exact())


def frictionless(p):
    a = p.actuator
    return Plant(Actuator(a.inertia, a.torque_constant, a.viscous_friction), p.chain)


@pytest.mark.parametrize("friction", [False, True])
def test_reflected_torque_against_truth_below_g_ref_over_10(friction):
    """τ̂_ref against the simulator's true τ_ref, both taken below g_ref/10.

    The encoder noise in the PD loop rings the chain's resonances (45–245 rad/s): that is
    in the truth but rightly outside the estimator's band, so the comparison is made in
    the band the criterion names. With Coulomb friction, the stuck phases at velocity
    reversals add an error F_c·sign(θ̇) cannot avoid (the stuck motor's friction is
    anywhere in [−F_c, F_c]); the bound is 2 % there, 1 % for the observers alone.
    """
    p = preset("table1") if friction else frictionless(preset("table1"))
    n = 40000
    band = p.observer.g_ref / 10
    u = multisine(n / FS, FS, 0.2, (0.5, band))
    res = simulate(p, u, FS, loop=PositionLoop.for_plant(p), seed=3)
    win = slice(2000, n - 2000)
    lp = lambda x: zero_phase_lowpass(x, band, DT, order=4)  # noqa: E731
    truth = lp(res.tau_ref)[win]
    off = paper_offline(p, res.current, res.position, DT)
    assert rms(lp(off.tau_ref)[win] - truth) < (0.02 if friction else 0.01) * rms(truth)
    # the causal observers lag: two first-order filters at 100 rad/s cost ~ω/g each
    causal = PaperEstimator(p, DT).run(res.current, res.position)
    err = rms(lp(causal.tau_ref)[win] - truth) / rms(truth)
    assert 0.005 < err < 0.25


@pytest.mark.parametrize("variant", ["zero-phase", "causal"])
def test_chain_positions_noise_free_true_parameters(variant):
    p, res = fig4_log(2.0, n=20000, noise=False)
    if variant == "causal":
        est = PaperEstimator(p, DT).run(res.current, res.position)
    else:
        est = paper_offline(p, res.current, res.position, DT)
    win = slice(2000, 18000)
    for i in range(3):
        truth = res.theta[win, i + 1]
        assert rms(est.theta[win, i] - truth) < 0.005 * rms(truth), i


# measured NRMSE (seed 1; README's Fig. 4 table): zero phase, causal
FIG4_MEASURED = {2.0: (0.0068, 0.241), 4.0: (0.0077, 0.364)}


@pytest.mark.parametrize("freq", sorted(FIG4_MEASURED))
def test_fig4_scenario_nrmse(freq):
    """Bounds at the measured value plus 30 % (zero phase) and 20 % (causal: its error is
    the phase lag of the 2n + 2 proper derivatives, deterministic on this seeded log)."""
    zero_phase, causal_nrmse = FIG4_MEASURED[freq]
    p, res = fig4_log(freq)
    truth = res.tau_ext[:, 2]
    win = slice(2000, res.time.size - 2000)
    off = paper_offline(p, res.current, res.position, DT)
    nrmse = rms(off.tau_ext[win] - truth[win]) / rms(truth[win])
    assert nrmse <= 1.3 * zero_phase
    causal = PaperEstimator(p, DT).run(res.current, res.position)
    nrmse_c = rms(causal.tau_ext[win] - truth[win]) / rms(truth[win])
    assert nrmse_c <= 1.2 * causal_nrmse


def test_eq49_equals_momentum_balance():
    # τ̂_ext = Σ J_i θ̈̂_i − τ̂_ref, by construction of the recursion
    p, res = fig4_log(2.0, n=5000)
    est = PaperEstimator(p, DT).run(res.current, res.position)
    lhs = est.acceleration @ np.array(p.chain.inertias) - est.tau_ref
    np.testing.assert_allclose(est.tau_ext, lhs, rtol=1e-9, atol=1e-12)


def streaming(obj, *arrays):
    return [obj.step(*vals) for vals in zip(*arrays)]


def test_streaming_equals_batch_on_10000_samples():
    p = preset("table1")
    rng = np.random.default_rng(8)
    n = 10000
    u = rng.normal(0, 0.2, n)
    res = interaction_run(p, 3.0, n_samples=n, seed=2, current=u)
    i, q = res.current, res.position
    nominal = Actuator(2.3e-5, 0.04, 0.0, 0.0)

    est = PaperEstimator(p, DT, nominal=nominal)
    batch = est.run(i, q)
    est.reset()
    steps = streaming(est, i, q)
    for idx, name in enumerate(("disturbance", "tau_ref")):
        s = np.array([st[idx] for st in steps])
        b = getattr(batch, name)
        assert np.max(np.abs(s - b)) <= 1e-12 * np.max(np.abs(b)), name
    np.testing.assert_allclose(np.array([st[2] for st in steps]), batch.theta, rtol=0, atol=1e-12)
    ext = np.array([st[3] for st in steps])
    assert np.max(np.abs(ext - batch.tau_ext)) <= 1e-12 * np.max(np.abs(batch.tau_ext))

    # each observer alone, and a batch half followed by a streamed half
    w = rng.normal(size=n)
    parts = [
        (DisturbanceObserver(2e-5, 0.04, 100.0, DT), (i, w)),
        (DisturbanceObserver(2e-5, 0.04, 100.0, DT, form="acceleration"), (i, w)),
        (ReflectedTorqueObserver(ActuatorVariations(1e-6, -2e-3, 5e-5, 2e-3, 1e-3), 80.0, DT),
         (i, w, rng.normal(size=n))),
        (RigidMotion(1.65e-3, DT, c1=0.1, c2=-0.2), (rng.normal(size=n),)),
        (CompensatedDoubleIntegrator(1900.0, 0.5, DT), (i,)),
    ]
    for obj, args in parts:
        full = np.asarray(obj.run(*args))
        obj.reset()
        half = n // 2
        first = np.asarray(obj.run(*(a[:half] for a in args)))
        second = np.array(streaming(obj, *(a[half:] for a in args)))
        mixed = np.concatenate([first, second])
        assert np.max(np.abs(mixed - full)) <= 1e-12 * np.max(np.abs(full)), type(obj).__name__
    chain = ChainObserver(p.chain, DT, 100.0)
    full = chain.run(q, res.tau_ref)
    chain.reset()
    st = [chain.step(a, b) for a, b in zip(q, res.tau_ref)]
    np.testing.assert_allclose(np.array([s[0] for s in st]), full.theta, rtol=0, atol=1e-12)


def test_rigid_motion_double_integral_closed_form():
    # constant τ on ΣJ: θ = τ t² / (2 ΣJ) + c1 t + c2 (trapezoid is exact for constants,
    # up to the half-sample start)
    rm = RigidMotion(2.0, DT, c1=0.3, c2=0.1)
    t = np.arange(1000) * DT
    th = rm.run(np.full(1000, 0.5))
    c = 0.5 / 2.0
    np.testing.assert_allclose(th, c * (t**2 / 2 + DT * t / 2 + DT**2 / 4) + 0.3 * t + 0.1, rtol=1e-12)


def test_compensation_bounds_the_drift_fig1():
    # J θ̈ = k_t i with Γ off by 10 % and a 1 mA current offset: the double integral
    # diverges, the compensated one stays bounded (growth of the error RMS over time)
    gamma0 = 0.0406 / 2.09e-5
    t = np.arange(60000) * DT
    theta = 0.5 * (1 - np.cos(2.0 * t)) + 0.2 * np.sin(5.0 * t)        # bounded motion
    acc = 0.5 * 4.0 * np.cos(2.0 * t) - 0.2 * 25.0 * np.sin(5.0 * t)
    i_true = acc / gamma0
    rng = np.random.default_rng(0)
    i_meas = i_true + 1e-3 + rng.normal(0, 1e-3, t.size)
    v0 = 0.2 * 5.0  # θ̇(0): give the integrators the true initial velocity
    i_meas[0] += v0 / gamma0 / DT
    q = t.size // 4

    def growth(lam):
        est = CompensatedDoubleIntegrator(1.1 * gamma0, lam, DT).run(i_meas)
        err = est - theta
        return rms(err[-q:]) / rms(err[q: 2 * q])

    assert growth(0.0) > 2.0  # drifts: quadratic in t from the offset
    assert growth(2.0) < 1.3  # bounded


def test_bad_gains_raise_observer_design_error():
    with pytest.raises(ObserverDesignError, match=r"g_dist.*too fast.*at most 1000"):
        DisturbanceObserver(2e-5, 0.04, 5000.0, DT)
    with pytest.raises(ObserverDesignError, match=r"g_ref: must be > 0"):
        ReflectedTorqueObserver(ActuatorVariations(), -1.0, DT)
    with pytest.raises(ObserverDesignError, match="order"):
        proper_derivative(2, 100.0, 1, DT)


def test_every_observer_s_step_refuses_a_sample_that_is_not_finite():
    """``step(nan)`` put NaN in a filter's state for good; every estimator's step refuses
    it (DataError, the input named) before any state moves, and goes on equal to one that
    never saw it."""
    plant = preset("table1")
    make = lambda: PaperEstimator(plant, 1e-3)  # noqa: E731
    est, ref = make(), make()
    for k in range(20):
        est.step(0.1, 1e-3 * k)
        ref.step(0.1, 1e-3 * k)
    with pytest.raises(DataError, match="^position: expected a finite sample"):
        est.step(0.1, float("nan"))
    with pytest.raises(DataError, match="^current: expected a finite sample"):
        est.step(float("inf"), 0.02)
    a, b = est.step(0.1, 0.02), ref.step(0.1, 0.02)
    assert all(np.array_equal(x, y) for x, y in zip(a, b))
    with pytest.raises(DataError, match="^x: expected a finite sample"):
        DiscreteFilter.from_tf([1.0], [1.0, 1.0], 1e-3, "zoh").step(float("nan"))
