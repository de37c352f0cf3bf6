"""``--plot`` on identify, estimate and excite; the series behind the identify plot; and
the message (with nothing written) when matplotlib is missing."""

from __future__ import annotations

import math
import struct
import sys

import numpy as np
import pytest

from flexsense.excitation import multisine
from flexsense.ident import identify_actuator
from flexsense.io import Log, log_from_simulation, write_log
from flexsense.plant import PositionLoop, interaction_run, preset, simulate

FS = 1000.0


def _png_size(path) -> tuple[int, int]:
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    return struct.unpack(">II", data[16:24])


@pytest.fixture(scope="module")
def actuator_log(tmp_path_factory):
    plant = preset("table1-actuator")
    r = simulate(plant, multisine(10.0, FS, 0.5, (2.0, 200.0)), FS,
                 loop=PositionLoop.for_plant(plant), seed=3)
    path = tmp_path_factory.mktemp("plots") / "act.csv"
    write_log(path, log_from_simulation(r))
    return path, r


def test_fit_series_matches_the_reported_residual(actuator_log):
    _, r = actuator_log
    res = identify_actuator(preset("table1-actuator"), Log(r.time, r.current, r.position))
    s = res.series
    assert s.time.shape == s.measured.shape == s.model.shape
    rms = math.sqrt(np.mean(s.residual**2))
    assert rms == pytest.approx(res.rms_residual, rel=1e-6)
    # the model torque is the identified J θ̈ + B θ̇ + F_c sign + offset: with the true
    # inertia the residual is a small fraction of the torque
    assert rms < 0.05 * math.sqrt(np.mean(s.measured**2))


def test_identify_and_estimate_plots(actuator_log, tmp_path, cli):
    pytest.importorskip("matplotlib", reason="the 'plot' extra is not installed")
    log, _ = actuator_log
    png = tmp_path / "fit.png"
    r = cli("identify", "actuator", "--plant", "table1-actuator", log, "--plot", png)
    assert r.code == 0, r.err
    w, h = _png_size(png)
    assert w > 500 and h > 400
    plant = preset("table1")
    sim = interaction_run(plant, 2.0, n_samples=8000, seed=4)
    log2 = tmp_path / "interaction.csv"
    write_log(log2, log_from_simulation(sim))
    png2 = tmp_path / "est.png"
    r = cli("estimate", "--plant", "table1", log2, "--method", "smoother", "--out",
            tmp_path / "e.csv", "--plot", png2)
    assert r.code == 0, r.err
    assert _png_size(png2)[0] > 500
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".part")]


def test_missing_matplotlib_is_one_line_and_writes_nothing(actuator_log, tmp_path, cli,
                                                           monkeypatch):
    log, _ = actuator_log
    monkeypatch.setitem(sys.modules, "matplotlib", None)  # import matplotlib -> ImportError
    out = tmp_path / "e.csv"
    r = cli("estimate", "--plant", "table1", log, "--out", out, "--plot", tmp_path / "p.png")
    assert r.code == 3 and "pip install 'flexsense[plot]'" in r.err
    assert len(r.err.strip().splitlines()) == 1
    assert list(tmp_path.iterdir()) == []
    r = cli("identify", "actuator", "--plant", "table1-actuator", log, "--out",
            tmp_path / "p.toml", "--plot", tmp_path / "p.png")
    assert r.code == 3 and list(tmp_path.iterdir()) == []
