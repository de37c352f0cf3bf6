"""``flexsense frf`` (issue 15, Deliver 1, the nonparametric part): the measured frequency
response against the plant's, coherence, the closed-loop-aware estimate, bad input."""

from __future__ import annotations

import dataclasses
import json

import control
import numpy as np
import pytest
import scipy.signal

from flexsense import (
    PositionLoop,
    log_from_simulation,
    multisine,
    preset,
    rigid_excitation,
    simulate,
)
from flexsense.errors import DataError
from flexsense.ident import agreement as agreement_module
from flexsense.ident.agreement import agreement
from flexsense.ident.frf import frequency_response, model_response, weighted_median
from flexsense.ident.frf_fit import fit_frequency_response
from flexsense.ident.regressors import QUANTUM_ROWS
from flexsense.io import write_log, write_table
from flexsense.plant import modes
from flexsense.plant.linear import (
    discretize_state_space,
    held_response,
    output_matrix,
    shaft_torque_row,
    state_matrices,
)

TRUE = preset("table1")


@pytest.fixture(scope="module")
def closed_loop():
    current = multisine(40.0, 1000.0, 0.3, (1.0, 300.0))
    run = simulate(TRUE, current, 1000.0, seed=1,
                   loop=PositionLoop.for_plant(TRUE, velocity_bias=20.0))
    log = log_from_simulation(run, sensors=("position_3", "shaft_torque_1"))
    return log[3000:], current[3000:]  # past the speed ramp


def _scaled(factor):
    return dataclasses.replace(TRUE, chain=dataclasses.replace(
        TRUE.chain, stiffness=tuple(factor * k for k in TRUE.chain.stiffness)))


def test_the_measured_response_is_the_plant_s(closed_loop):
    """Position loop at 20 rad/s, 1–300 rad/s multisine: over the excited, coherent bins
    (182 of the band's 196) the magnitude agrees with the plant's held-input response to
    0.37 % and the phase to 0.19° (median); the continuous model is off by the hold's half
    sample (8.6° at 300 rad/s). Peak picking at 1.53 rad/s resolution puts the first
    resonance 4.0 % (H1) and 1.2 % (reference) from the first free mode; the heavily
    damped higher modes show no peak (the parametric fit is the tool for them: next test).
    The coherence exceeds 0.9 on 182 of the 185 excited bins (H1; 183 through the
    reference); below it are the two lowest (1.5 and 3.1 rad/s, inside the position loop's
    band) and, for H1, one on the first resonance (window leakage of a sharp peak)."""
    log, current = closed_loop
    for reference in (None, current):
        frf = frequency_response(log.current, log.position, log.fs, reference=reference)
        good = frf.excited & (frf.coherence > 0.9)
        assert good.sum() > 150 and np.median(frf.coherence[good]) > 0.999  # of 196 in 1-300
        assert (frf.excited & (frf.coherence <= 0.9)).sum() <= 4  # measured 3 (H1) of 185
        model = model_response(TRUE, frf.frequency, dt=log.dt)
        ratio = frf.response[good] / model[good]
        assert np.median(np.abs(np.abs(ratio) - 1)) < 0.005
        assert np.median(np.abs(np.angle(ratio, deg=True))) < 0.5
        first = modes(TRUE).omega[0]
        assert min(abs(w / first - 1) for w in frf.resonances) < 0.05
    held = model_response(TRUE, np.array([300.0]), dt=log.dt)
    continuous = model_response(TRUE, np.array([300.0]))
    assert np.angle(held / continuous, deg=True)[0] == pytest.approx(-8.59, abs=0.05)


def test_the_command_writes_and_refuses(closed_loop, cli, tmp_path):
    log, current = closed_loop
    path, exc = tmp_path / "run.csv", tmp_path / "exc.csv"
    write_log(path, log)
    write_table(exc, {"time": np.arange(current.size) / 1000.0, "current": current})
    r = cli("frf", "--plant", "table1", path, "--reference", exc, "--json",
            "--out", tmp_path / "frf.csv")
    assert r.code == 0, r.err
    doc = json.loads(r.out)
    assert doc["method"] == "reference" and doc["agreement"]["median_magnitude_error"] < 0.005
    # beside the per-bin figures, the checks' own measure, as frf_agreement computes it
    m = min(log.n_samples, QUANTUM_ROWS)
    assert doc["agreement"]["check_agreement"] == pytest.approx(
        agreement(TRUE, log.current[:m], log.position[:m], log.dt), rel=1e-12)
    assert doc["outputs"]["shaft_torque_1"]["agreement"]["check_agreement"] is None
    assert (tmp_path / "frf.csv").read_text().startswith("frequency,frequency_hz,magnitude")
    r = cli("frf", "--plant", "table1", path)
    assert r.code == 0 and "give --reference" in r.err
    write_log(tmp_path / "short.csv", log[:400])
    write_table(tmp_path / "late.csv", {"time": np.arange(100) / 1000.0,
                                        "current": np.zeros(100)})
    for extra, message in (([tmp_path / "short.csv"], "expected at least 512 (two averaging"),
                           ([path, "--segment", "8"], "--segment: expected at least 16"),
                           ([path, "--reference", tmp_path / "late.csv"],
                            "the reference covers 0..0.099 s")):
        r = cli("frf", "--plant", "table1", *extra, "--out", tmp_path / "o.csv")
        assert r.code == 3 and message in r.err, (extra, r.err)
        assert len(r.err.strip().splitlines()) == 1 and not (tmp_path / "o.csv").exists()


def test_no_content_is_refused():
    with pytest.raises(DataError, match="the input has no content"):
        frequency_response(np.zeros(4096), np.zeros(4096), 1000.0)


def test_the_fit_finds_the_modes_from_a_poor_start(closed_loop):
    """The model fitted to the motor's response (H1 and through the reference), started at
    0.2× and 5× the stiffness: every free and clamped mode within 0.014 % of the plant's
    (H1; 0.019 % through the reference; 12 of the 185 bins left out as outliers, the loop's
    lowest among them), the two starts equal, in about 0.2 s."""
    log, current = closed_loop
    for reference in (None, current):
        frf = {"position": frequency_response(log.current, log.position, log.fs,
                                              reference=reference)}
        fits = [fit_frequency_response(_scaled(f), frf, log.dt) for f in (0.2, 5.0)]
        for fit in fits:
            assert fit.is_usable and fit.n_bins > 150
            assert np.abs(np.array(fit.resonances) / modes(TRUE).omega - 1).max() < 0.0005
            clamped = modes(TRUE, boundary="clamped").omega
            assert np.abs(np.array(fit.anti_resonances) / clamped - 1).max() < 0.0005
            assert fit.magnitude_error < 0.006  # measured 0.33 % (H1)
        assert fits[0].parameters["stiffness"] == pytest.approx(fits[1].parameters["stiffness"],
                                                                rel=1e-6)


def test_every_sensor_s_response_and_the_per_spring_fit(closed_loop):
    """The responses to an encoder on mass 3 and a transducer on spring 1 are the plant's
    (python-control's zero-order-hold discretization as the oracle, to 1e-9); with the
    motor's, they tell the springs apart: per spring from 5× off, k within 0.22 % and c
    within 1.8 % (H1)."""
    log, _ = closed_loop
    a, b = state_matrices(TRUE)
    w = np.array([10.0, 60.0, 200.0])
    for name, row in (("position_3", np.eye(a.shape[0])[3]),
                      ("shaft_torque_1", shaft_torque_row(TRUE, 1))):
        oracle = control.c2d(control.ss(a, b[:, :1], row[None, :], 0.0), log.dt, "zoh")
        want = np.array([complex(oracle(np.exp(1j * x * log.dt))) for x in w])
        got = model_response(TRUE, w, dt=log.dt, output=name)
        assert np.abs(got / want - 1).max() < 1e-9
    responses = {name: frequency_response(log.current, column, log.fs) for name, column in
                 (("position", log.position), ("position_3", log.sensors["position_3"]),
                  ("shaft_torque_1", log.sensors["shaft_torque_1"]))}
    responses["shaft_torque_1"] = frequency_response(log.current, log.sensors["shaft_torque_1"],
                                                     log.fs, drifts=False)
    fit = fit_frequency_response(_scaled(5.0), responses, log.dt, per_spring=True)
    k = np.array(fit.parameters["stiffness"]) / np.array(TRUE.chain.stiffness) - 1
    c = np.array(fit.parameters["damping"]) / np.array(TRUE.chain.damping) - 1
    assert fit.is_usable and np.abs(k).max() < 0.005 and np.abs(c).max() < 0.03


def test_a_long_log_s_spectra_are_averaged_in_chunks_of_segments(monkeypatch):
    """3 M samples (182 segments of 2^15): the spectra averaged 64 segments per call are
    the one call's to 1e-14 (measured 1e-15), so no whole-log segment matrix is held."""
    from flexsense.ident import frf

    rng = np.random.default_rng(0)
    u = rng.standard_normal(3_000_000)
    y = np.cumsum(u) * 1e-3 + rng.standard_normal(u.size) * 1e-4
    chunked = frf.frequency_response(u, y, 1000.0)
    monkeypatch.setattr(frf, "SEGMENTS_PER_CALL", 10**9)
    whole = frf.frequency_response(u, y, 1000.0)
    assert chunked.n_averages == whole.n_averages == 182
    assert np.max(np.abs(chunked.response / whole.response - 1)) < 1e-14
    assert np.max(np.abs(chunked.coherence - whole.coherence)) < 1e-14


def test_the_held_response_is_scipy_s():
    """Table I's motor position under 3000 samples of held white current, block by block
    (3000 is not a multiple of the block): scipy.signal.dlsim's to 1e-12 of its peak."""
    a, b = state_matrices(TRUE)
    ad, bd = discretize_state_space(a, b[:, :1], 1e-3)
    c = output_matrix(TRUE)[0]
    u = np.random.default_rng(0).standard_normal(3000)
    _, ref, _ = scipy.signal.dlsim((ad, bd, c[None, :], np.zeros((1, 1)), 1e-3), u)
    y = held_response(ad, bd, c, u)
    assert np.max(np.abs(y - ref[:, 0])) < 1e-12 * np.max(np.abs(ref))


@pytest.mark.parametrize("loop", [None, PositionLoop.for_plant(TRUE, velocity_bias=20.0)],
                         ids=["open", "position loop"])
def test_agreement_does_not_count_the_window_s_leakage_against_a_right_plant(loop, monkeypatch):
    """A 20 s rigid-mode log leaves one coherent bin (9.2 rad/s), where the window's leakage
    of the stronger lines below it dominates: the log's H1 there is 51 % (open) and 50 %
    (in the loop) above the plant's response. Compared with the plant's own H1 of the same
    input, the true plant agrees to 0.24 % and 0.006 %; inertias 3x too large are 290 %
    off (bounds: 1 %, 40 %, 200 %)."""
    monkeypatch.setattr(agreement_module, "MIN_AGREEMENT_BINS", 1)
    current, _ = rigid_excitation(TRUE, 20.0, 1000.0, 0.4)
    log = log_from_simulation(simulate(TRUE, current, 1000.0, seed=1, loop=loop))
    frf = frequency_response(log.current, log.position, log.fs)
    good = frf.excited & (frf.coherence > 0.9)
    plain = weighted_median(np.abs(np.abs(frf.response[good] / model_response(
        TRUE, frf.frequency[good], dt=log.dt)) - 1), 1.0 / frf.frequency[good])
    assert plain > 0.4
    assert agreement(TRUE, log.current, log.position, log.dt) < 0.01
    heavy = dataclasses.replace(TRUE, chain=dataclasses.replace(
        TRUE.chain, inertias=tuple(3 * j for j in TRUE.chain.inertias)))
    assert agreement(heavy, log.current, log.position, log.dt) > 2.0
