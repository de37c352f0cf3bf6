"""An encoder's glitch and a stuck encoder refused by the log's own steps, naming the row;
good logs — simulated at rest and at speed, coarse encoders, the real EMPS axis — read."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import EMPS

from flexsense import PositionLoop, multisine, preset, read_log, simulate
from flexsense.errors import DataError
from flexsense.io import log_from_simulation, write_log
from flexsense.io.encoder_steps import check_encoder_steps

TABLE1 = preset("table1")


@pytest.fixture(scope="module")
def good():
    run = simulate(TABLE1, multisine(6.0, 1000.0, 0.1, (1.0, 30.0)), 1000.0, seed=0,
                   loop=PositionLoop.for_plant(TABLE1, velocity_bias=5.0))
    return log_from_simulation(run)


def test_a_glitch_and_a_stuck_encoder_are_refused_by_row(good, cli, tmp_path):
    x = good.position.copy()
    x[3000] = 1e90
    with pytest.raises(DataError, match=r"run.csv: row 3002, column 'position': the position "
                                        r"steps by 1e\+90 in one sample.*an isolated glitch"):
        check_encoder_steps(x, "position", "run.csv")
    y = good.position.copy()
    y[2000:3000] = y[2000]
    with pytest.raises(DataError, match=r"row 3002, .*held one value for 1000 samples before "
                                        r"it: a stuck encoder"):
        check_encoder_steps(y, "position", "run.csv")
    path, out = tmp_path / "stuck.csv", tmp_path / "e.csv"
    write_log(path, type(good)(time=good.time, current=good.current, position=y))
    r = cli("estimate", "--plant", "table1", path, "--out", out)
    assert r.code == 3 and "a stuck encoder" in r.err
    assert len(r.err.strip().splitlines()) == 1 and not out.exists()


def test_good_logs_are_read(good):
    check_encoder_steps(good.position, "position", "good")          # at speed
    rest = np.round(np.cumsum(np.r_[np.zeros(500), np.full(500, 1e-3)]) / 3.8e-4) * 3.8e-4
    check_encoder_steps(rest, "position", "rest")                     # at rest, then moving
    coarse = np.round(good.position / (2 * np.pi / 1024)) * (2 * np.pi / 1024)
    check_encoder_steps(coarse, "position", "coarse")                 # 1024 counts


@pytest.mark.skipif(not (EMPS / "DATA_EMPS.mat").exists(), reason=f"no EMPS data in {EMPS}")
def test_the_real_emps_logs_are_read():
    for name in ("DATA_EMPS.mat", "DATA_EMPS_PULSES.mat"):
        log = read_log(EMPS / name, columns={"time": "t", "current": "vir", "position": "qm"})
        assert log.n_samples == 24841
