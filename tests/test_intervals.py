"""Honest uncertainty (issue 15, Deliver 5): the sandwich of block scores against a closed
form, and the coverage of the actuator's 95 % intervals on seeded logs with coloured noise
(the full 200-run table: ``python benchmarks/bench_coverage.py``)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import scipy.signal

from flexsense import PositionLoop, identify_actuator, log_from_simulation, multisine, preset, simulate
from flexsense.ident.lsq import block_length, compress, jackknife, sandwich, solve_bounded


def _ar1(rng, rho, n):
    return scipy.signal.lfilter([np.sqrt(1 - rho**2)], [1.0, -rho], rng.standard_normal(n))


def test_the_sandwich_matches_the_closed_form_of_ar1_regressor_and_noise():
    """y = x + e with x and e AR(1) (ρ_x = ρ_e = 0.9): Var(â) = σ²/(N σ_x²) · (1 + ρ_xρ_e)/
    (1 − ρ_xρ_e), 9.5× the white-residual formula. Over 300 replications: the estimates'
    variance 0.986 × the closed form, the sandwich's mean variance 0.977 ×, the white one
    1.003 × the closed form / 9.5."""
    rng = np.random.default_rng(3)
    n, rho = 20_000, 0.9
    factor = (1 + rho * rho) / (1 - rho * rho)
    est, var_blocks, var_white = [], [], []
    for _ in range(300):
        x, e = _ar1(rng, rho, n), _ar1(rng, rho, n)
        y = x + e
        for block, out in ((400, var_blocks), (None, var_white)):
            sol = solve_bounded(compress(x[:, None], y, ["a"], block=block), [None])
            out.append(sol.covariance[0, 0])
        est.append(sol.x[0])
    closed = factor / n  # σ_e² = σ_x² = 1
    assert np.var(est) == pytest.approx(closed, rel=0.2)        # the closed form itself
    assert np.mean(var_blocks) == pytest.approx(closed, rel=0.15)
    assert np.mean(var_white) * factor == pytest.approx(closed, rel=0.15)


def test_the_jackknife_sees_blocks_of_unequal_information_that_the_sandwich_does_not():
    """y = x + e, e white (σ = 1), in 15 blocks whose regressor's scale spans 0.05 to 3:
    Var(â) = 1/Σx². Over 1000 replications the estimates' variance is 0.98 × the closed form,
    the jackknife's mean variance 1.23 × (conservative, as a jackknife is), the sandwich's
    0.78 × (a few blocks carry all the information, and it is blind to their leverage);
    95 % coverage 89 % against the sandwich's 84 %. Bounds: ± 0.12 on the ratios."""
    rng = np.random.default_rng(5)
    x = rng.standard_normal((15, 200)) * np.geomspace(0.05, 3.0, 15)[:, None]
    closed = 1.0 / np.sum(x**2)
    grams = np.sum(x**2, axis=1)[:, None, None]
    est, var_jack, var_sandwich = [], [], []
    for _ in range(1000):
        y = x + rng.standard_normal(x.shape)
        a = np.sum(x * y) * closed
        scores = np.sum(x * (y - a * x), axis=1)[:, None]
        est.append(a)
        var_jack.append(jackknife(grams, scores)[0, 0])
        var_sandwich.append(sandwich(np.array([[closed]]), scores)[0, 0])
    assert np.var(est) / closed == pytest.approx(1.0, abs=0.1)          # the closed form itself
    assert np.mean(var_jack) / closed == pytest.approx(1.23, abs=0.12)
    assert np.mean(var_sandwich) / closed == pytest.approx(0.78, abs=0.12)
    assert np.mean(np.abs(np.array(est) - 1) < 1.96 * np.sqrt(var_jack)) > 0.87


def test_a_parameter_only_one_block_informs_gets_an_infinite_variance():
    grams = np.zeros((12, 2, 2))
    grams[:, 0, 0] = 1.0
    grams[3, 1, 1] = 1.0
    scores = np.random.default_rng(0).standard_normal((12, 2))
    cov = jackknife(grams, scores)
    assert np.isinf(cov[1, 1]) and np.isfinite(cov[0, 0]) and cov[0, 1] == 0.0


def test_block_length_follows_the_band_and_the_log():
    assert block_length(10_000, 2 * np.pi * 100.0, 1e-3) == 100   # ten periods of the band
    assert block_length(10**8, 2 * np.pi * 100.0, 1e-3) == 50_000  # at most 2000 blocks


def test_the_actuator_s_intervals_cover_the_truth_under_coloured_noise():
    """40 seeded 10 s logs, AR(1) current noise (pole 0.95, 20 mA RMS): measured coverage of
    F_c 90 % with the sandwich (the white-residual intervals on the same logs: 32.5 %)."""
    plant = preset("table1-actuator")
    f_c = plant.actuator.coulomb_friction
    cover = 0
    current = multisine(10.0, 1000.0, 0.3, (2.0, 200.0))
    for seed in range(40):
        run = simulate(plant, current, 1000.0, seed=seed,
                       loop=PositionLoop.for_plant(plant, velocity_bias=20.0))
        log = log_from_simulation(run)[1000:]
        e = scipy.signal.lfilter([1.0], [1.0, -0.95],
                                 np.random.default_rng(10_000 + seed).standard_normal(log.n_samples))
        log = dataclasses.replace(log, current=log.current + 0.02 * e / e.std())
        got = identify_actuator(plant, log, offset=False)
        (lo, hi), = got.interval95("coulomb_friction")
        cover += lo <= f_c <= hi
    assert 0.82 <= cover / 40 <= 1.0
    assert any(n.code == "covariance" and "sandwich" in n.message for n in got.notes)
