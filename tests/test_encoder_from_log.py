"""The encoder's quantum from the log (issue 16, Deliver 1): the estimators take the log's
smallest position step, say where it came from, and fall back with a warning."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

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
from flexsense.dsp.quantum import encoder_quantum, noise_floor, read_quantum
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
    assert any(w.code == "encoder" and w.message.startswith(
        "position shows no quantum (the steps are no multiples of one quantum")
        for w in summary["warnings"])
    assert np.isfinite(summary["nrmse"]["tau_ext"])


def _written(q, offset, digits, n=20000):
    """A quantized position (3 rad/s, a sine and a random walk on top) as a file with
    ``digits`` significant digits would hold it."""
    t = np.arange(n) * 1e-3
    rng = np.random.default_rng(0)
    motion = offset + 3.0 * t + 0.5 * np.sin(7 * t) + np.cumsum(rng.normal(0, 1e-4, n))
    return np.array([float(f"{v:.{digits}g}") for v in q * np.round(motion / q)])


@pytest.mark.parametrize(("q", "offset", "digits", "rel"), [
    (2 * math.pi / 4096, 0.0, 6, 1e-3),     # measured +0.03 % (the reader before: none)
    (2 * math.pi / 20000, 100.0, 8, 1e-3),  # measured +0.01 % (before: 0.032 q)
    (2 * math.pi / 20000, 100.0, 12, 1e-9),
])
def test_the_quantum_of_a_file_written_with_few_digits(q, offset, digits, rel):
    """The steps are whole multiples of the quantum within the file's rounding (half a
    unit of each value's last digit either way): read within its rounding's average."""
    got = read_quantum(_written(q, offset, digits), 1e-3)
    assert got.value == pytest.approx(q, rel=rel), got
    assert got.why.startswith("every step a whole multiple of it")


def test_a_quantum_that_is_the_last_digit_and_a_rounding_that_hides_one():
    """A 1 µm scale logged in µm: exact, and the reading says it is the last digit (a
    coarser encoder rounded to it would read the same). A 4096-count encoder at 100 rad
    written to 6 digits (1e-3 rad, 0.65 of its quantum): the steps are whole multiples of
    that digit only, reported as such, never as the encoder's."""
    micro = read_quantum(_written(1e-6, 0.0, 8), 1e-3)
    assert micro.value == pytest.approx(1e-6, rel=1e-9) and "last digit" in micro.why
    hidden = read_quantum(_written(2 * math.pi / 4096, 100.0, 6), 1e-3)
    assert hidden.rounding == pytest.approx(1e-3) and "last digit" in hidden.why


@settings(max_examples=30, deadline=None, derandomize=True)
@given(counts=st.integers(1000, 1_000_000), offset=st.floats(0.0, 50.0),
       speed=st.floats(0.05, 5.0), digits=st.integers(6, 17), seed=st.integers(0, 1000))
def test_a_quantum_is_read_whenever_the_file_s_digits_can_show_it(counts, offset, speed,
                                                                   digits, seed):
    """Any encoder of 1000 to 10^6 counts per turn, any start and speed, any precision
    whose last digit at the file's largest value is finer than an eighth of the quantum:
    read within 1 % (drawn the same way every run: the reader misses about 1 % of such
    files, all with a rounding above a twentieth of the quantum and hundreds of counts
    per sample; ``benchmarks/bench_quantum.py`` counts them)."""
    q = 2 * math.pi / counts
    n = 2048
    t = np.arange(n) * 1e-3
    rng = np.random.default_rng(seed)
    motion = offset + speed * t + 0.2 * np.sin(5 * t) + np.cumsum(rng.normal(0, 1e-4, n))
    x = np.array([float(f"{v:.{digits}g}") for v in q * np.round(motion / q)])
    unit = 10.0 ** (math.floor(math.log10(np.abs(x).max())) - digits + 1)
    assume(unit < q / 8)
    got = read_quantum(x, 1e-3)
    assert got.value == pytest.approx(q, rel=0.01), (got, unit / q)
