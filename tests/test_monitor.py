"""``flexsense monitor`` and its change detector: the CUSUM's threshold against the published
run lengths, its false-alarm rate and detection delay on series with known statistics, and
the command on logs from the verdict corpus's rig (not flexsense's model) whose friction
steps up; the bad inputs it refuses."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
from pyarrow.parquet import read_table

from flexsense import multisine, write_plant
from flexsense.io import write_table
from flexsense.pipeline.changes import cusum_threshold, detect_changes
from flexsense.plant import Actuator, Plant

REPO = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize(("one_sided_arl", "h"), [(336.0, 4.0), (930.0, 5.0)])
def test_the_threshold_gives_the_published_in_control_run_length(one_sided_arl, h):
    """Montgomery, Introduction to Statistical Quality Control, the tabular CUSUM with
    k = 1/2: one side's in-control ARL is 336 at h = 4 and 930 at h = 5; the two sides
    together alarm twice as often (measured h 3.994 and 4.991)."""
    assert cusum_threshold(2.0 / one_sided_arl) == pytest.approx(h, abs=0.015)


def _alarms_per_window(rate: float, true_sd: float, runs: int, seed: int) -> float:
    rng = np.random.default_rng(seed)
    alarms = 0
    for _ in range(runs):
        x = 10.0 + true_sd * rng.standard_normal(40)
        alarms += len(detect_changes("p", x, np.ones(40), rate=rate))
    return alarms / (runs * (40 - 5))


def test_false_alarms_stay_within_the_stated_rate_when_the_intervals_hold():
    """No change, each window's standard error right: 0.0058 alarms per window at a
    stated 0.01 (the self-started reference's error is not accumulated); with standard
    errors half the true scatter, 0.013 (the scatter between windows is learnt as they
    come; the reference's few windows leave the rest)."""
    assert _alarms_per_window(0.01, 1.0, 300, 0) == pytest.approx(0.0058, abs=0.003)
    assert _alarms_per_window(0.01, 2.0, 300, 1) == pytest.approx(0.013, abs=0.005)


def test_a_five_sigma_step_is_found_within_two_windows():
    """A step of 5 standard errors at window 25: found within two windows in 92 % of 200
    series, placed at the step's window (the likelihood split) in 96 %, its size within
    one standard error in 78.5 % (the level after it rests on one or two windows)."""
    rng = np.random.default_rng(2)
    within = at_start = sized = 0
    for _ in range(200):
        x = 1.0 + 0.01 * rng.standard_normal(50)
        x[25:] += 0.05
        found = [a for a in detect_changes("p", x, np.full(50, 0.01)) if a.window >= 25]
        within += bool(found) and found[0].window <= 26
        at_start += bool(found) and found[0].start == 25
        sized += bool(found) and abs(found[0].after - found[0].before - 0.05) < 0.01
    assert within / 200 == pytest.approx(0.92, abs=0.05)
    assert at_start / 200 == pytest.approx(0.96, abs=0.03)
    assert sized / 200 == pytest.approx(0.785, abs=0.06)


def test_windows_not_usable_are_stepped_over():
    """NaN values (failed windows) are neither reference nor evidence."""
    x = np.r_[np.full(6, 1.0), np.nan, np.nan, np.full(3, 1.2)]
    s = np.r_[np.full(6, 0.01), 0.01, 0.01, np.full(3, 0.01)]
    (alarm,) = detect_changes("p", x + 1e-3 * np.sin(np.arange(11)), s)
    assert alarm.window == 8 and alarm.start == 8 and alarm.after == pytest.approx(1.2, abs=2e-3)


# ---------------------------------------------------------------- the command


@pytest.fixture(scope="module")
def logs(tmp_path_factory, bench) -> Path:
    """Nine 6 s logs of an axis on the corpus's rig (J 2.09e-5, B 5e-5, F_c 2 mN m,
    16384 counts, 1 mA noise), a 0.3 A multisine each; F_c 30 % higher from log 6."""
    rigs = bench("rig")
    folder = tmp_path_factory.mktemp("monitor")
    axis = rigs.Rig(j_m=2.09e-5, k_t=0.0406, b_m=5e-5, f_c=0.002)
    u = multisine(6.0, 1000.0, 0.3, (1.0, 60.0))
    for k in range(9):
        rig = dataclasses.replace(axis, f_c=0.0026) if k >= 6 else axis
        write_table(folder / f"run{k}.csv", rigs.run(rig, np.roll(u, 137 * k), 1000.0, seed=k))
    write_plant(folder / "axis.toml", Plant(Actuator(2.09e-5, 0.0406, viscous_friction=5e-5,
                                                     coulomb_friction=0.002)))
    return folder


@pytest.mark.slow
def test_monitor_finds_the_friction_step_and_nothing_else(logs, tmp_path, cli):
    """The folder of logs (its logs in name order; the plant file in it is no log): one
    alarm, the Coulomb friction up, at the first log of the step, from 2.00 to 2.60 mN m
    (measured 2.00 → 2.60, within 1 %); the table and the JSON hold every window."""
    out = tmp_path / "out"
    r = cli("monitor", logs, "--plant", logs / "axis.toml", "--out", out, "--json", "--quiet")
    assert r.code == 0, r.err
    doc = json.loads(r.out)
    assert doc["counts"] == {"ok": 9, "warning": 0, "failed": 0}
    (alarm,) = doc["alarms"]
    assert alarm["parameter"] == "identify-actuator.coulomb_friction" and alarm["at"] == "run6"
    assert alarm["before"] == pytest.approx(0.002, rel=0.02)
    assert alarm["after"] == pytest.approx(0.0026, rel=0.02)
    table = (out / "monitor.csv").read_text().splitlines()
    assert len(table) == 10 and table[0].startswith("window,log,start_s,end_s,status,")


@pytest.mark.slow
def test_windows_of_one_log_are_named_and_placed(logs, tmp_path, cli):
    """--window 2s --step 1s over a 6 s log: five windows, at 0, 1, ... 4 s."""
    out = tmp_path / "out"
    r = cli("monitor", logs / "run0.csv", "--plant", logs / "axis.toml", "--window", "2s",
            "--step", "1s", "--out", out, "--json", "--quiet")
    assert r.code == 0, r.err
    windows = json.loads(r.out)["windows"]
    assert [w["name"] for w in windows] == [f"run0.w000{i}" for i in range(5)]
    assert [w["start"] for w in windows] == pytest.approx([0.0, 1.0, 2.0, 3.0, 4.0])


@pytest.mark.parametrize(("extra", "message"), [
    (("--window", "10s"), "--window 10 s is longer than the log (6 s)"),
    (("--window", "2s", "--step", "0"), "--step: expected a positive duration (60, 60s, "
                                        "2min, 1h), found '0'"),
    (("--rate", "0.7"), "rate: expected a false-alarm rate per window in (0, 0.5), found 0.7"),
])
def test_bad_windows_and_rates_are_one_line_and_nothing_written(logs, tmp_path, cli, extra,
                                                                message):
    out = tmp_path / "out"
    r = cli("monitor", logs / "run0.csv", "--plant", logs / "axis.toml", "--out", out, *extra)
    assert r.code == 3 and message in r.err and len(r.err.strip().splitlines()) == 1, r.err
    assert not out.exists()


def test_logs_of_another_rate_are_refused(logs, tmp_path, cli):
    """A log sampled at 2 kHz beside the 1 kHz ones: not one rig's series."""
    other = tmp_path / "fast.csv"
    t = np.arange(4000) / 2000.0
    write_table(other, {"time": t, "current": 0.1 * np.sin(40 * t), "position": np.sin(t)})
    out = tmp_path / "out"
    r = cli("monitor", logs / "run0.csv", other, "--plant", logs / "axis.toml", "--out", out)
    assert r.code == 3 and "fast.csv: sampled at 2000 Hz, expected 1000 Hz as" in r.err
    assert not out.exists()


@pytest.mark.slow
def test_a_dask_cluster_gives_the_same_table(logs, tmp_path, cli):
    """The nine logs on a local Dask cluster (two worker processes) and on local workers:
    the same windows, statuses and alarms, every figure within 1e-8 relative (the last
    digits follow the order of the workers' sums: measured 2.7e-10 at most)."""
    distributed = pytest.importorskip("distributed", reason="the 'dask' extra is not installed")
    runs = sorted(str(p) for p in logs.glob("run*.csv"))
    local = tmp_path / "local"
    assert cli("monitor", *runs, "--plant", logs / "axis.toml", "--out", local,
               "--quiet").code == 0
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        remote = tmp_path / "dask"
        r = cli("monitor", *runs, "--plant", logs / "axis.toml", "--out", remote, "--quiet",
                "--scheduler", cluster.scheduler_address)
    assert r.code == 0, r.err
    tables = [read_table(d / "monitor.parquet") for d in (local, remote)]
    assert tables[0].column_names == tables[1].column_names
    for name in tables[0].column_names:
        a, b = (t.column(name).to_pylist() for t in tables)
        if isinstance(a[0], str):
            assert a == b, name
        else:
            assert np.allclose(a, b, rtol=1e-8, atol=0, equal_nan=True), name
    docs = [json.loads((d / "monitor.json").read_text()) for d in (local, remote)]
    (one,), (two,) = docs[0]["alarms"], docs[1]["alarms"]
    assert (one["at"], one["since"], one["parameter"]) == (two["at"], two["since"], two["parameter"])
    assert one["after"] == pytest.approx(two["after"], rel=1e-8)


def test_logs_with_other_columns_are_refused(logs, tmp_path, cli):
    """A log with a chain encoder beside ones without: not one rig's series."""
    other = tmp_path / "encoders.csv"
    t = np.arange(6000) / 1000.0
    write_table(other, {"time": t, "current": 0.1 * np.sin(40 * t), "position": np.sin(t),
                        "position_1": np.sin(t)})
    out = tmp_path / "out"
    r = cli("monitor", logs / "run0.csv", other, "--plant", logs / "axis.toml", "--out", out)
    assert r.code == 3 and "encoders.csv: columns current, position, position_1, expected " \
        "current, position as" in r.err, r.err
    assert not out.exists()
