"""The encoder's quantum from the log (issue 16, Deliver 1): the estimators take the log's
smallest position step, say where it came from, and fall back with a warning."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from flexsense import (
    EstimateOptions,
    Measurement,
    PositionLoop,
    estimate_log,
    log_from_simulation,
    multisine,
    preset,
    simulate,
)
from flexsense.dsp import zero_phase_lowpass
from flexsense.dsp.quantum import encoder_quantum, noise_floor
from flexsense.plant import TorqueProfile

TRUE = preset("table1")


@pytest.fixture(scope="module")
def coarse():
    """A 4096-count encoder, 0.05 N·m sin(3t) on mass 3, 10 rad/s."""
    q = 2 * math.pi / 4096
    run = simulate(TRUE, multisine(12.0, 1000.0, 0.1, (1.0, 30.0)), 1000.0, seed=2,
                   external=[TorqueProfile(3, "sine", 0.05, 3.0)],
                   measurement=Measurement(encoder_resolution=q),
                   loop=PositionLoop.for_plant(TRUE, velocity_bias=10.0))
    return log_from_simulation(run, encoder_resolution=q), q


def test_the_estimators_take_the_log_s_quantum(coarse):
    """The smoother with the log's quantum equals it given exactly (τ_ext NRMSE 0.00183,
    τ_ref 0.0081); the old default 2π/16384 weighs the encoder 16× too much: τ_ref 0.0201
    (τ_ext 0.00185)."""
    log, q = coarse
    # the intensity untuned: its search would amplify the quantum's last digits
    auto = estimate_log(TRUE, log, EstimateOptions("smoother", torque_intensity="default")).summary
    assert auto["encoder_quantum"]["value"] == pytest.approx(q, rel=1e-9)
    assert auto["encoder_quantum"]["source"].startswith("the log")
    told = estimate_log(TRUE, log, EstimateOptions("smoother", encoder_resolution=q,
                                                   torque_intensity="default")).summary
    assert told["encoder_quantum"] == {"value": q, "source": "option"}
    assert auto["nrmse"]["tau_ext"] == pytest.approx(told["nrmse"]["tau_ext"], rel=1e-9)
    wrong = estimate_log(TRUE, log, EstimateOptions(
        "smoother", encoder_resolution=2 * math.pi / 16384, torque_intensity="default")).summary
    assert auto["nrmse"]["tau_ref"] < 0.5 * wrong["nrmse"]["tau_ref"]
    assert auto["nrmse"]["tau_ext"] <= wrong["nrmse"]["tau_ext"]


def test_a_filtered_position_has_no_quantum_and_says_so(coarse):
    """Low-passed, the steps are no multiples of one quantum: the noise floor of the top
    octave stands in for it, with a warning naming the column."""
    log, _ = coarse
    smooth = dataclasses.replace(log, position=zero_phase_lowpass(log.position, 300.0, log.dt,
                                                                            order=4))
    assert encoder_quantum(smooth.position, smooth.dt) == 0.0
    assert noise_floor(smooth.position, smooth.dt) > 0
    summary = estimate_log(TRUE, smooth, EstimateOptions("smoother")).summary
    assert summary["encoder_quantum"]["source"].startswith("the log (position shows no quantum")
    assert any(w.startswith("encoder: position's steps are no multiples of one quantum")
               for w in summary["warnings"])
    assert np.isfinite(summary["nrmse"]["tau_ext"])
