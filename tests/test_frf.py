"""``flexsense frf`` (issue 15, Deliver 1, the nonparametric part): the measured frequency
response against the plant's, coherence, the closed-loop-aware estimate, bad input."""

from __future__ import annotations

import json

import numpy as np
import pytest

from flexsense import PositionLoop, log_from_simulation, multisine, preset, simulate
from flexsense.errors import DataError
from flexsense.ident.frf import frequency_response, model_response
from flexsense.io import write_log, write_table
from flexsense.plant import modes

TRUE = preset("table1")


@pytest.fixture(scope="module")
def closed_loop():
    current = multisine(40.0, 1000.0, 0.3, (1.0, 300.0))
    run = simulate(TRUE, current, 1000.0, seed=1,
                   loop=PositionLoop.for_plant(TRUE, velocity_bias=20.0))
    return log_from_simulation(run)[3000:], current[3000:]  # past the speed ramp


def test_the_measured_response_is_the_plant_s(closed_loop):
    """Position loop at 20 rad/s, 1–300 rad/s multisine: over the excited, coherent bins
    (180 of the band's 196) the magnitude agrees with the plant's held-input response to
    0.36 % and the phase to 0.15° (median); the continuous model is off by the hold's half
    sample (8.6° at 300 rad/s). Peak picking at 1.53 rad/s resolution puts the first
    resonance 4.0 % (H1) and 1.2 % (reference) from the first free mode; the heavily
    damped higher modes show no peak (the parametric fit is the tool for them)."""
    log, current = closed_loop
    for reference in (None, current):
        frf = frequency_response(log.current, log.position, log.fs, reference=reference)
        good = frf.excited & (frf.coherence > 0.9)
        assert good.sum() > 150 and np.median(frf.coherence[good]) > 0.999  # of 196 in 1-300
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
