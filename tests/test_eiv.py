"""Errors in variables (issue 15, Deliver 2, the band from the data): a coarse encoder's
quantization noise in the acceleration shrinks J; the actuator's default band now follows
the log's encoder quantum instead of fs/10."""

from __future__ import annotations

import math

import numpy as np
import pytest

from flexsense import Measurement, identify_actuator, log_from_simulation, preset, simulate
from flexsense.ident.regressors import quantum_bandwidth

PLANT = preset("table1-actuator")


def _stepping(counts: int):
    """Open loop, current steps 0.05/0.25 A every second: one direction, 0–150 rad/s."""
    t = np.arange(20_000) / 1000.0
    current = 0.15 + 0.1 * np.sign(np.sin(np.pi * t))
    q = 2 * math.pi / counts
    run = simulate(PLANT, current, 1000.0, measurement=Measurement(encoder_resolution=q), seed=0)
    return log_from_simulation(run, encoder_resolution=q)[500:], q


@pytest.mark.parametrize("counts, old_error", [(4096, -0.034), (1024, -0.347)])
def test_a_coarse_encoder_no_longer_shrinks_the_inertia(counts, old_error):
    """Measured J error at fs/10 (the old default) −3.4 % (4096 counts) and −34.7 % (1024);
    with the band from the quantum (303 and 167 rad/s) −0.09 % and −0.07 %; B_m and F_c
    within 0.01 %."""
    log, q = _stepping(counts)
    a = PLANT.actuator
    old = identify_actuator(PLANT, log, offset=False, bandwidth=2 * math.pi * 100.0)
    assert old.parameters["inertia"] / a.inertia - 1 == pytest.approx(old_error, abs=0.01)
    new = identify_actuator(PLANT, log, offset=False)
    assert new.parameters["inertia"] == pytest.approx(a.inertia, rel=0.002)
    assert new.parameters["viscous_friction"] == pytest.approx(a.viscous_friction, rel=0.002)
    assert new.parameters["coulomb_friction"] == pytest.approx(a.coulomb_friction, rel=0.002)
    assert any(f"the encoder's quantum {q:.3g}" in n for n in new.notes)
    band, quantum = quantum_bandwidth(log.position, log.dt, 2 * math.pi * 100.0)
    assert quantum == pytest.approx(q, rel=1e-6) and band < 2 * math.pi * 100.0


def test_a_fine_or_exact_encoder_keeps_the_band():
    t = np.arange(20_000) / 1000.0
    for exact in (30.0 * t, 30.0 * t + 0.01 * np.sin(20 * t)):  # every step is motion
        assert quantum_bandwidth(exact, 1e-3, 628.0)[0] == 628.0
    fine, _ = _stepping(1 << 20)
    assert quantum_bandwidth(fine.position, fine.dt, 628.0)[0] == 628.0
