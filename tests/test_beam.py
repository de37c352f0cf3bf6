"""The cantilever of sec. II.A against an Euler–Bernoulli simulation of our own."""

import numpy as np
import pytest

from flexsense import Actuator
from flexsense.dsp import proper_derivative
from flexsense.observers import (
    CantileverObserver,
    cantilever_deflection,
    clamped_tip_deflection,
)
from flexsense.plant import discretize_state_space

# steel strip 300 × 20 × 1 mm on the Table I motor
L, E, B, H, RHO = 0.3, 200e9, 0.02, 0.001, 7850.0
EI = E * B * H**3 / 12
RHO_A = RHO * B * H
MOTOR = Actuator(2.09e-5, 0.0406)
BETA_L = np.array([1.87510407, 4.69409113, 7.85475744, 10.99554073])


def cantilever_modes(x):
    """Clamped-free mode shapes φ_j(x) and their second derivatives."""
    beta = BETA_L / L
    sig = (np.cosh(BETA_L) + np.cos(BETA_L)) / (np.sinh(BETA_L) + np.sin(BETA_L))
    bx = np.outer(x, beta)
    phi = np.cosh(bx) - np.cos(bx) - sig * (np.sinh(bx) - np.sin(bx))
    d2 = beta**2 * (np.cosh(bx) + np.cos(bx) - sig * (np.sinh(bx) + np.sin(bx)))
    return phi, d2


def hub_beam_model(kp, kd, zeta=0.01):
    """Hub (motor) + beam, w(x,t) = x θ + Σ φ_j q_j; inputs (motor torque, tip force).

    Returns continuous A, B with state (θ, q, θ̇, q̇), and the root-moment row.
    """
    x = np.linspace(0, L, 4001)
    phi, d2 = cantilever_modes(x)
    trap = lambda f: np.trapezoid(f, x, axis=0)  # noqa: E731
    nm = phi.shape[1]
    m = np.zeros((nm + 1, nm + 1))
    m[0, 0] = MOTOR.inertia + RHO_A * L**3 / 3
    m[0, 1:] = m[1:, 0] = RHO_A * trap(x[:, None] * phi)
    m[1:, 1:] = RHO_A * trap(phi[:, :, None] * phi[:, None, :])
    k = np.zeros_like(m)
    k[1:, 1:] = EI * trap(d2[:, :, None] * d2[:, None, :])
    k[0, 0] = kp  # continuous PD on the hub (the motor torque input adds to it)
    w = np.sqrt(np.diag(k[1:, 1:]) / np.diag(m[1:, 1:]))
    c = np.zeros_like(m)
    c[1:, 1:] = np.diag(2 * zeta * w * np.diag(m[1:, 1:]))
    c[0, 0] = kd
    bf = np.zeros((nm + 1, 2))
    bf[0] = [1.0, L]          # motor torque, tip force lever arm
    bf[1:, 1] = phi[-1]
    n = nm + 1
    minv = np.linalg.inv(m)
    a = np.block([[np.zeros((n, n)), np.eye(n)], [-minv @ k, -minv @ c]])
    b = np.vstack([np.zeros((n, 2)), minv @ bf])
    return a, b, phi[-1], EI * d2[0]


def test_tip_force_and_deflection_from_the_motor_side():
    dt, n = 1e-3, 30000
    jt = MOTOR.inertia + RHO_A * L**3 / 3
    kp, kd = jt * 30.0**2, 2 * 0.7 * jt * 30.0
    a, b, phi_tip, moment_row = hub_beam_model(kp, kd)
    ad, bd = discretize_state_space(a, b, dt)
    t = np.arange(n) * dt
    force = 0.1 * np.sin(0.5 * t) + 0.05 * np.sin(0.2 * t)   # slowly varying tip force [N]
    x = np.zeros(a.shape[0])
    states = np.empty((n, a.shape[0]))
    for k_ in range(n):   # the test's own simulator: an independent truth
        states[k_] = x
        x = ad @ x + bd @ np.array([0.0, force[k_]])
    nq = len(phi_tip)
    theta, q = states[:, 0], states[:, 1:1 + nq]
    motor_torque = -kp * theta - kd * states[:, 1 + nq]  # what the PD applied
    current = motor_torque / MOTOR.torque_constant
    # measured: current and motor position; velocity by a proper differentiator
    vel = proper_derivative(1, 500.0, 1, dt).run(theta)
    est = CantileverObserver(MOTOR, L, 100.0, 100.0, dt).run(current, vel)
    win = slice(5000, n)
    err = est.tip_force[win] - force[win]
    assert np.sqrt(np.mean(err**2)) < 0.02 * np.sqrt(np.mean(force[win] ** 2))
    tip_true = q @ phi_tip  # deflection of the tip relative to the hub
    tip_est = cantilever_deflection(est.tip_force, [L], L, EI)[:, 0]
    e2 = tip_est[win] - tip_true[win]
    assert np.sqrt(np.mean(e2**2)) < 0.02 * np.sqrt(np.mean(tip_true[win] ** 2))
    # the model's root moment is what the observer estimates
    root = q @ moment_row
    e3 = est.moment[win] - root[win]
    assert np.sqrt(np.mean(e3**2)) < 0.02 * np.sqrt(np.mean(root[win] ** 2))


def test_eq10_is_the_clamped_tip_beam_under_a_uniform_moment():
    # integrate EI y'' = M from the clamped tip (y(l) = y'(l) = 0) numerically
    moment = 0.02
    x = np.linspace(0, L, 20001)
    dx = x[1] - x[0]
    slope = -(moment / EI) * (L - x)                   # y'(x) = −∫_x^l M/EI
    y = np.concatenate([np.cumsum((slope[1:] + slope[:-1])[::-1] * dx / 2)[::-1], [0.0]])
    y = -y  # y(x) = −∫_x^l y'
    np.testing.assert_allclose(clamped_tip_deflection(np.array([moment]), x, L, EI)[0], y,
                               rtol=1e-6, atol=1e-12)
    assert clamped_tip_deflection(np.array([moment]), [L], L, EI)[0, 0] == pytest.approx(0.0)
