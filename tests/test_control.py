"""Sensorless torque control: step tracking against a contact with the estimate as the only
torque feedback, robustness to ±20 % errors in the model's stiffness and inertias, and
the same controller fed by an ideal sensor; the closed-loop halves of the estimators."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from flexsense.control import (
    Contact,
    SensorlessTorqueLoop,
    TorqueController,
    simulate_torque_control,
    step_response_figures,
)
from flexsense.observers import DisturbanceObserver, SteadyStateKalman, kalman_design
from flexsense.plant import Chain, preset

FS = 1000.0
CONTACT = Contact(stiffness=5.0, damping=0.01, position=0.0)
TAU = 0.1  # N m, the step asked at the last mass (2.5 A of the 5 A limit)
T_STEP = 0.5


def _reference(duration: float = 6.0) -> np.ndarray:
    t = np.arange(int(duration * FS)) / FS
    return np.where(t >= T_STEP, TAU, 0.0)


def _perturbed(plant, k_scale: float, j_scale: float):
    ch = plant.chain
    return dataclasses.replace(plant, chain=Chain(tuple(j * j_scale for j in ch.inertias),
                                                   tuple(k * k_scale for k in ch.stiffness),
                                                   ch.damping))


def _run(truth, model, sensor=False, seed=0):
    ctrl = TorqueController.for_plant(model)
    loop = SensorlessTorqueLoop(model, ctrl, 1.0 / FS)
    return simulate_torque_control(truth, loop, CONTACT, _reference(), FS, sensor=sensor,
                                   seed=seed)


def test_sensorless_step_on_table1():
    plant = preset("table1")
    res = _run(plant, plant)
    fig = res.step_figures(T_STEP)
    # measured: error 3e-7, overshoot 1.15 %, settling 0.67 s
    assert abs(fig["steady_state_error"]) < 0.001, fig
    assert fig["overshoot"] < 0.015, fig
    assert fig["settling_time"] < 0.85, fig
    # the estimate it ran on agrees with the true contact torque once settled
    tail = slice(-1000, None)
    assert np.mean(res.estimate[tail]) == pytest.approx(np.mean(res.contact_torque[tail]),
                                                        rel=0.02)


@pytest.mark.parametrize("rig", ["table1", "five-mass"])
@pytest.mark.parametrize("k_scale, j_scale", [(0.8, 1.0), (1.2, 1.0), (1.0, 0.8), (1.0, 1.2),
                                              (0.8, 1.2), (1.2, 0.8)])
def test_robust_to_stiffness_and_inertia_errors(rig, k_scale, j_scale):
    """The controller and its estimators use the nominal model; the rig differs by ±20 %."""
    model = preset(rig)
    truth = _perturbed(model, k_scale, j_scale)
    fig = _run(truth, model, seed=1).step_figures(T_STEP)
    # measured over the 12 rigs: |error| <= 0.47 %, overshoot <= 3.9 %; bounds +50 %, +30 %
    assert abs(fig["steady_state_error"]) < 0.007, fig
    assert fig["overshoot"] < 0.05, fig
    assert np.isfinite(fig["settling_time"]), fig


def test_ideal_sensor_feedback_tracks_too():
    plant = preset("table1")
    fig = _run(plant, plant, sensor=True).step_figures(T_STEP)
    # measured: error 3.7e-7, overshoot 2.2 %
    assert abs(fig["steady_state_error"]) < 0.001 and fig["overshoot"] < 0.03, fig


def test_step_figures_on_a_first_order_response():
    t = np.arange(0, 10, 1e-3)
    y = np.where(t >= 1, 1 - np.exp(-(t - 1) / 0.5), 0.0)
    fig = step_response_figures(t, y, 1.0, 1.0)
    assert fig["settling_time"] == pytest.approx(0.5 * np.log(50), abs=2e-3)  # closed form
    assert fig["overshoot"] == 0.0 and abs(fig["steady_state_error"]) < 1e-6


def test_closed_loop_halves_equal_the_step():
    plant = preset("table1")
    rng = np.random.default_rng(0)
    i, y, s = rng.normal(size=(3, 500))
    design = kalman_design(plant, 1e-3)
    a, b = SteadyStateKalman(plant, design), SteadyStateKalman(plant, design)
    for k in range(500):
        xa = a.step(i[k], y[k], np.sign(s[k]))
        xb = b.correct(y[k])
        b.advance(i[k], np.sign(s[k]))
        assert np.array_equal(xa, xb)
    d1 = DisturbanceObserver(2.09e-5, 0.0406, 100.0, 1e-3)
    d2 = DisturbanceObserver(2.09e-5, 0.0406, 100.0, 1e-3)
    for k in range(500):
        v1 = d1.step(i[k], y[k])
        v2 = d2.update(y[k])
        d2.hold(i[k])
        assert abs(v1 - v2) <= 1e-12 * max(1.0, abs(v1))
