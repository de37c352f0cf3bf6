"""A log that opens with the rig moving (issue 16, Deliver 1, the start state): the Kalman
filter and the smoother start from the state of the log's first samples."""

from __future__ import annotations

import numpy as np
import pytest

import flexsense.pipeline.estimation as estimation
from flexsense import (
    EstimateOptions,
    PositionLoop,
    TorqueModel,
    estimate_log,
    kalman_design,
    kalman_filter,
    log_from_simulation,
    multisine,
    preset,
    simulate,
)
from flexsense.dsp import friction_sign
from flexsense.errors import DataError
from flexsense.observers.start import start_state
from flexsense.plant import Chain, TorqueProfile

TRUE = preset("table1")


@pytest.fixture(scope="module")
def logs():
    """20 s at 30 rad/s (reached along the loop's 2 s ramp), 0.05 N·m sin(3t) on mass 3; the
    same log cut at 4 s, where it opens at 30.7 rad/s."""
    run = simulate(TRUE, multisine(20.0, 1000.0, 0.1, (1.0, 30.0)), 1000.0, seed=0,
                   external=[TorqueProfile(3, "sine", 0.05, 3.0)],
                   loop=PositionLoop.for_plant(TRUE, velocity_bias=30.0))
    full = log_from_simulation(run)
    return full, full[4000:]


def _nrmse(estimate, start, end):
    """NRMSE over the rows [start, end) of the estimate's own log."""
    err = estimate.columns["tau_ext"][start:end] - estimate.truth[start:end]
    return float(np.sqrt(np.mean(err**2)) / np.sqrt(np.mean(estimate.truth[start:end] ** 2)))


@pytest.mark.parametrize("method, edge", [("smoother", 200), ("kalman", 500)])
def test_a_log_opening_at_speed_is_estimated_as_one_from_rest(logs, method, edge,
                                                              monkeypatch):
    """Over the cut log but its first ``edge`` samples and last 0.2 s, against the same
    samples of the log from rest: smoother 0.0016 vs 0.0015 from 0.2 s on (the issue's
    bound: 1.5×); the causal filter 0.0140 vs 0.0130 from 0.5 s on, but 0.0534 vs 0.0131
    from 0.2 s on (it has to learn the torque already acting: its steady-state gain settles
    in about 0.5 s). Started at rest instead: 0.34 and 12.0."""
    full, cut = logs
    rest = estimate_log(TRUE, full, EstimateOptions(method))
    moving = estimate_log(TRUE, cut, EstimateOptions(method))
    reference = _nrmse(rest, 4000 + edge, full.n_samples - 200)
    got = _nrmse(moving, edge, cut.n_samples - 200)
    assert got < 1.5 * reference, (got, reference)
    monkeypatch.setattr(estimation, "start_state",
                        lambda plant, design, position, dt: np.zeros(design.a.shape[0]))
    before = _nrmse(estimate_log(TRUE, cut, EstimateOptions(method)), edge,
                    cut.n_samples - 200)
    assert before > 20 * got


def test_the_start_state_follows_the_gears_and_the_encoders():
    """A 1:4 gear at spring 2: masses 2 and 3 turn at a quarter of the motor's speed; with
    an encoder on mass 3 its own line sets masses 2 and 3."""
    geared = preset("table1")
    geared = type(geared)(geared.actuator, Chain(geared.chain.inertias, 1.2, 0.004,
                                                 gear_ratios=(1.0, 4.0, 1.0)))
    t = np.arange(40) * 1e-3
    x0 = start_state(geared, kalman_design(geared, 1e-3), 1.0 + 40.0 * t, 1e-3)
    np.testing.assert_allclose(x0[:4], [1.0, 1.0, 0.25, 0.25], rtol=1e-12)
    np.testing.assert_allclose(x0[4:8], [40.0, 40.0, 10.0, 10.0], rtol=1e-12)
    design = kalman_design(geared, 1e-3, encoders=(0, 3))
    x0 = start_state(geared, design, np.column_stack([1.0 + 40.0 * t, 0.3 + 9.0 * t]), 1e-3)
    np.testing.assert_allclose(x0[:4], [1.0, 1.0, 0.3, 0.3], rtol=1e-12)
    np.testing.assert_allclose(x0[4:8], [40.0, 40.0, 9.0, 9.0], rtol=1e-12)
    assert not x0[8:].any()
    with pytest.raises(DataError, match="at least 3 samples"):
        start_state(geared, design, np.zeros((2, 2)), 1e-3)


def test_the_time_varying_filter_takes_the_start_state_too(logs):
    """kalman_filter(..., x0=): over the cut log's first 2 s, measured τ̂_ext RMS error
    0.0036 N·m from the start state against 1.38 from rest. A wide initial covariance on
    the torque states as well (p0) was measured to bring the filter's NRMSE from 0.2 s on
    only from 0.053 to 0.033: the rest is the time the encoder needs to show a torque."""
    _, cut = logs
    rows = slice(0, 2000)
    design = kalman_design(TRUE, cut.dt, model=TorqueModel(kind="double-integrated-random-walk"))
    sign = friction_sign(cut.position[rows], cut.dt, TRUE.observer.g_ref, causal=True)
    truth = cut.truth["true_tau_ext_3"][rows]
    x0 = start_state(TRUE, design, cut.position[:20], cut.dt)
    errors = []
    for start in (x0, None):
        est = kalman_filter(TRUE, design, cut.current[rows], cut.position[rows], sign, x0=start)
        errors.append(float(np.sqrt(np.mean((est.tau_ext[:, 0] - truth) ** 2))))
    assert errors[0] < 0.006 and errors[1] > 100 * errors[0], errors
