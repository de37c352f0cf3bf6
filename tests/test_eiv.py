"""Errors in variables (issue 15, Deliver 2, the band from the data): a coarse encoder's
quantization noise in the acceleration shrinks J; the actuator's default band now follows
the log's encoder quantum instead of fs/10."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from flexsense import (
    Actuator,
    Measurement,
    Plant,
    identify_actuator,
    log_from_simulation,
    preset,
    simulate,
    write_log,
)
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
    """Measured J error at fs/10 (the old default) −3.4 % (4096 counts) and −34.7 % (1024).
    The default (auto) chooses the output-error fit there: J +0.022 % and +0.023 % (± 0.009
    %), B_m and F_c within 0.03 %. The regression with the band from the quantum (303 and
    167 rad/s; ``method="lsq"``) −0.09 % and −0.07 %."""
    log, q = _stepping(counts)
    a = PLANT.actuator
    old = identify_actuator(PLANT, log, offset=False, bandwidth=2 * math.pi * 100.0)
    assert old.parameters["inertia"] / a.inertia - 1 == pytest.approx(old_error, abs=0.01)
    new = identify_actuator(PLANT, log, offset=False)
    assert new.method == "model" and any(n.code == "method" and "output error chosen" in n.message
                                                for n in new.notes)
    assert new.parameters["inertia"] == pytest.approx(a.inertia, rel=5e-4)
    assert new.parameters["viscous_friction"] == pytest.approx(a.viscous_friction, rel=1e-3)
    assert new.parameters["coulomb_friction"] == pytest.approx(a.coulomb_friction, rel=1e-3)
    assert any(f"the encoder's quantum {q:.3g}" in n.message for n in new.notes)
    lsq = identify_actuator(PLANT, log, offset=False, method="lsq")
    assert lsq.method == "anchored" and any(n.code == "quantum" and
                                            f"the encoder's quantum {q:.3g}" in n.message
                                            for n in lsq.notes)
    assert lsq.parameters["inertia"] == pytest.approx(a.inertia, rel=0.002)
    assert lsq.parameters["viscous_friction"] == pytest.approx(a.viscous_friction, rel=0.002)
    band, quantum = quantum_bandwidth(log.position, log.dt, 2 * math.pi * 100.0)
    assert quantum == pytest.approx(q, rel=1e-6) and band < 2 * math.pi * 100.0


def test_the_output_error_fit_from_a_poor_start(cli, tmp_path):
    """J, B_m and F_c started 3× too large, 1024 counts: the same answer as from the truth
    (J +0.023 %, its interval covering the truth within 3 standard errors); --method model
    on the command line; what it does not do (friction per direction, a second run) refused
    with exit 3, nothing written."""
    log, _ = _stepping(1024)
    a = PLANT.actuator
    poor = Plant(Actuator(3 * a.inertia, a.torque_constant, viscous_friction=3 * a.viscous_friction,
                          coulomb_friction=3 * a.coulomb_friction))
    got = identify_actuator(poor, log, offset=False, method="model")
    assert got.parameters["inertia"] == pytest.approx(a.inertia, rel=5e-4)
    assert abs(got.parameters["inertia"] - a.inertia) < 3 * got.stderr["inertia"]
    path = tmp_path / "run.csv"
    write_log(path, log)
    r = cli("identify", "actuator", "--plant", "table1-actuator", path, "--method", "model",
            "--no-offset", "--json")
    assert r.code == 0, r.err
    assert json.loads(r.out)["method"] == "model"
    for extra, message in ((["--friction", "asymmetric"], "friction per direction needs"),
                           (["--second", path, "--added-inertia", "1e-5"], "a second run")):
        r = cli("identify", "actuator", "--plant", "table1-actuator", path, "--method", "model",
                *extra, "--out", tmp_path / "o.toml")
        assert r.code == 3 and message in r.err, r.err
        assert len(r.err.strip().splitlines()) == 1 and not (tmp_path / "o.toml").exists()


def test_a_fine_or_exact_encoder_keeps_the_band():
    t = np.arange(20_000) / 1000.0
    for exact in (30.0 * t, 30.0 * t + 0.01 * np.sin(20 * t)):  # every step is motion
        assert quantum_bandwidth(exact, 1e-3, 628.0)[0] == 628.0
    fine, _ = _stepping(1 << 20)
    assert quantum_bandwidth(fine.position, fine.dt, 628.0)[0] == 628.0
