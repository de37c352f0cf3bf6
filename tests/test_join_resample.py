"""Files as benches write them: --join (a second file on the same clock, with an offset)
and --resample (a jittering log made uniform), against closed forms and the simulator."""

from __future__ import annotations

import json

import numpy as np
import pytest

from flexsense import ConfigError, DataError, read_log
from flexsense.io import write_table
from flexsense.io.merge import JoinSpec, ResampleSpec
from flexsense.plant import interaction_run, preset

W = 7.0  # rad/s, a smooth test signal


def _jittered(rng, duration, lo=0.85e-3, hi=2.0e-3):
    return np.cumsum(rng.uniform(lo, hi, int(duration / lo) + 10))[: int(duration / hi)]


def _two_files(tmp_path, offset=0.3):
    """Encoder file at a uniform 1 kHz; drive file jittering at 0.85-2 ms, its clock
    ``offset`` seconds behind (its time + offset = the encoder's)."""
    rng = np.random.default_rng(5)
    t = np.arange(0, 10, 1e-3)
    enc = tmp_path / "enc.csv"
    write_table(enc, {"time": t, "position": np.sin(W * t)})
    td = _jittered(rng, 10.5)
    drive = tmp_path / "drive.csv"
    write_table(drive, {"time": td - offset, "current": np.cos(W * td),
                        "velocity": W * np.cos(W * td)})
    return enc, drive, t


def test_join_interpolates_the_other_file_onto_the_log(tmp_path):
    enc, drive, t = _two_files(tmp_path)
    log = read_log(enc, join=JoinSpec(str(drive), 0.3))
    assert log.fs == pytest.approx(1000.0)
    # linear interpolation at <= 2 ms spacing: error <= (7·0.002)²/8 = 2.5e-5 on cos(7t),
    # 7 times that on 7 cos(7t)
    assert np.max(np.abs(log.current - np.cos(W * log.time))) < 2.5e-5
    assert np.max(np.abs(log.velocity - W * np.cos(W * log.time))) < 1.8e-4
    assert np.array_equal(log.position, np.sin(W * log.time))
    # an interpolated current is a sampled one
    assert log.current_timing == "sampled" and log.preparation["current_timing"] == "sampled"
    rep = log.preparation["join"]
    assert rep["offset_s"] == 0.3 and rep["columns"] == ["current", "velocity"]
    assert rep["interpolation"] == "linear"
    lo, hi = rep["overlap_s"]
    assert lo >= log.time[0] - 1e-12 and hi == pytest.approx(log.time[-1])


def test_resample_a_jittering_log(tmp_path):
    rng = np.random.default_rng(1)
    t = _jittered(rng, 8.0)
    path = tmp_path / "jitter.csv"
    write_table(path, {"time": t, "current": np.cos(W * t), "position": np.sin(W * t)})
    with pytest.raises(DataError, match=r"sampling jitter .*give --resample HZ"):
        read_log(path)
    log = read_log(path, resample=ResampleSpec(400.0))
    assert log.fs == pytest.approx(400.0) and np.allclose(np.diff(log.time), 1 / 400.0)
    # decimating from ~700 Hz to 400 Hz: the 0.4·400 Hz low-pass leaves 7 rad/s alone
    assert np.max(np.abs(log.position[50:-50] - np.sin(W * log.time[50:-50]))) < 1e-4
    assert log.preparation["resample"]["anti_alias_hz"] == pytest.approx(160.0)


def test_resample_removes_what_would_alias(tmp_path):
    """A 300 Hz tone in a 2 kHz log, resampled to 200 Hz: without the anti-alias filter it
    would fold to 100 Hz at full amplitude; with it, less than 1e-3 of it remains."""
    t = np.arange(0, 4, 1 / 2000.0)
    tone = np.sin(2 * np.pi * 300 * t)
    path = tmp_path / "fast.csv"
    write_table(path, {"time": t, "current": tone, "position": np.sin(W * t)})
    log = read_log(path, resample=ResampleSpec(200.0))
    middle = slice(100, -100)
    assert np.max(np.abs(log.current[middle])) < 1e-3


def test_resample_above_the_slowest_file_needs_upsample(tmp_path, cli):
    enc, drive, _ = _two_files(tmp_path)
    with pytest.raises(DataError, match=r"--resample: 1000 Hz is above the .* Hz of .*drive\.csv"
                                        r".*say --resample 1000:upsample"):
        read_log(enc, join=JoinSpec(str(drive), 0.3), resample=ResampleSpec(1000.0))
    log = read_log(enc, join=JoinSpec(str(drive), 0.3), resample=ResampleSpec(1000.0, True))
    assert log.preparation["resample"]["upsample"] is True
    r = cli("validate", enc, "--join", f"{drive}:0.3", "--resample", "1000")
    assert r.code == 3 and len(r.err.strip().splitlines()) == 1 and "upsample" in r.err


def test_no_overlap_in_time_is_one_line(tmp_path, cli):
    enc, drive, _ = _two_files(tmp_path)
    r = cli("validate", enc, "--join", f"{drive}:100")
    assert r.code == 3 and "no overlap in time" in r.err and str(drive) in r.err
    assert len(r.err.strip().splitlines()) == 1


def test_required_columns_may_come_from_either_file(tmp_path):
    enc, drive, _ = _two_files(tmp_path)
    with pytest.raises(DataError, match=r"missing required column 'current' \(current\) or "
                                        r"'torque'; found columns: time, position \(or --join"):
        read_log(enc)  # the encoder file alone has no current
    both = tmp_path / "both.csv"
    t = np.arange(0, 2, 1e-3)
    write_table(both, {"time": t, "current": np.zeros_like(t), "position": np.sin(W * t)})
    with pytest.raises(DataError, match=r"drive\.csv: column 'current' is in .*both\.csv too"):
        read_log(both, join=JoinSpec(str(drive), 0.3))


def test_specs_parse_at_the_boundary():
    assert JoinSpec.parse("a/b.csv") == JoinSpec("a/b.csv", 0.0)
    assert JoinSpec.parse("c:/x.csv:-0.25") == JoinSpec("c:/x.csv", -0.25)
    assert ResampleSpec.parse("500") == ResampleSpec(500.0)
    for bad in ("0", "-3", "fast", "500:down"):
        with pytest.raises(ConfigError, match="--resample"):
            ResampleSpec.parse(bad)


def test_cli_reports_what_it_did(tmp_path, cli):
    enc, drive, _ = _two_files(tmp_path)
    r = cli("validate", enc, "--join", f"{drive}:0.3", "--json")
    assert r.code == 0, r.err
    doc = json.loads(r.out)
    assert doc["input"]["join"]["file"] == str(drive)
    r = cli("validate", enc, "--join", f"{drive}:0.3")
    assert r.code == 0, r.err
    assert "join" in r.out and "interpolated onto" in r.out and "sampled" in r.out


def test_batch_jobs_join_and_resample_like_the_commands(tmp_path, cli):
    """A jobs file's join/resample keys give the same validate-level log as --join/--resample,
    and the joined file is part of the job's input hash."""
    enc, drive, _ = _two_files(tmp_path)
    jobs = tmp_path / "jobs.toml"
    jobs.write_text('plant = "table1"\nsteps = ["estimate"]\n[estimate]\nmethod = "smoother"\n'
                    f'[job.a]\nlog = "{enc.name}"\njoin = "{drive.name}:0.3"\nresample = 500\n')
    out = tmp_path / "out"
    r = cli("batch", "--jobs", jobs, "--out", out)
    doc = json.loads((out / "a.json").read_text())
    assert r.code in (0, 5), r.err
    assert doc["options"]["join"] == {"file": str(drive), "offset_s": 0.3}
    assert doc["options"]["resample"] == {"fs": 500.0, "upsample": False}
    est = doc["result"]["estimate"]
    assert est["input"]["resample"]["fs"] == 500.0 and est["fs"] == pytest.approx(500.0)
    first = doc["input_hash"]
    write_table(drive, {"time": np.arange(0, 9, 1e-3), "current": np.zeros(9000)})
    cli("batch", "--jobs", jobs, "--out", out)
    assert json.loads((out / "a.json").read_text())["input_hash"] != first


def test_batch_refuses_one_join_for_a_list_of_logs(tmp_path, cli):
    enc, drive, _ = _two_files(tmp_path)
    r = cli("batch", enc, "--plant", "table1", "--join", drive, "--out", tmp_path / "o")
    assert r.code == 2 and "jobs file" in r.err and not (tmp_path / "o").exists()


def _split(res, folder, tag, rng_seed=2):
    """The run as two files: the encoder's, uniform, and the drive's, which samples the
    held current every 0.85-2 ms and starts 0.3 s later on its own clock."""
    rng = np.random.default_rng(rng_seed)
    td = np.cumsum(rng.uniform(0.85e-3, 2.0e-3, res.time.size))
    td = td[td < res.time[-1] - 0.01]
    held = res.current[np.floor(td * 1000.0 + 1e-9).astype(int)]  # what the drive logs
    write_table(folder / f"drive_{tag}.csv", {"time": td - 0.3, "current": held})
    cols = {"time": res.time, "position": res.position}
    if res.tau_ext.shape[1] == 3:
        cols["true_tau_ext_3"] = res.tau_ext[:, 2]
    write_table(folder / f"enc_{tag}.csv", cols)
    return read_log(folder / f"enc_{tag}.csv", truth=True,
                    join=JoinSpec(str(folder / f"drive_{tag}.csv"), 0.3))


def test_fig4_with_the_current_in_a_second_jittering_file(tmp_path):
    """Issue 13's check on estimation: the joined log's errors stay within 1.2x of the
    single-file log's (measured: smoother 1.08x, Kalman 1.00x, paper zero phase 1.03x)."""
    from flexsense import EstimateOptions, estimate_log, log_from_simulation

    plant = preset("table1")
    res = interaction_run(plant, 2.0, n_samples=20000, seed=1)
    single = log_from_simulation(res)
    joined = _split(res, tmp_path, "fig4")
    for method in ("smoother", "kalman", "paper"):
        ref = estimate_log(plant, single, EstimateOptions(method)).summary["nrmse"]["tau_ext"]
        got = estimate_log(plant, joined, EstimateOptions(method)).summary["nrmse"]["tau_ext"]
        assert got <= 1.2 * ref, (method, got, ref)


def test_identification_from_a_joined_log(tmp_path):
    """Issue 13's check on identification, against the specification's bounds (J 1 %,
    B 5 %, F_c 10 %; k 0.5 %, c 5 %); the joined log's errors are larger than the
    single-file log's (measured J -0.22 / B +0.50 / F_c -0.64 %, k -0.18 %, c -0.46 %
    against -0.01 / +0.24 / -0.36 %, +0.004 %, -0.03 %): the 1.2x target is not met."""
    from flexsense import Actuator, Plant, PositionLoop, identify_actuator, identify_chain_model, multisine, simulate
    from flexsense.plant import starting_guess

    act = preset("table1-actuator")
    res = simulate(act, multisine(30, 1000.0, 0.5, (2.0, 200.0)), 1000.0,
                   loop=PositionLoop.for_plant(act), seed=0)
    nominal = Plant(Actuator(act.actuator.inertia, act.actuator.torque_constant))
    a = identify_actuator(nominal, _split(res, tmp_path, "act")).parameters
    for name, bound in (("inertia", 0.01), ("viscous_friction", 0.05), ("coulomb_friction", 0.10)):
        assert abs(a[name] / getattr(act.actuator, name) - 1) < bound, name
    p = preset("table1")
    res2 = simulate(p, multisine(15, 1000.0, 0.3, (1.0, 300.0)), 1000.0,
                    loop=PositionLoop.for_plant(p, velocity_bias=80.0), seed=1)
    c = identify_chain_model(starting_guess(p), _split(res2, tmp_path, "chain")[3000:]).parameters
    assert abs(c["stiffness"][0] / 1.2 - 1) < 0.005
    assert abs(c["damping"][0] / 0.004 - 1) < 0.05


def test_too_little_overlap_is_refused(tmp_path):
    enc, drive, _ = _two_files(tmp_path)
    first = float(np.loadtxt(drive, delimiter=",", skiprows=1, max_rows=1)[0])
    with pytest.raises(DataError, match=r"expected at least 100 samples after the join"):
        read_log(enc, join=JoinSpec(str(drive), 9.95 - first))  # 0.05 s of overlap at 1 kHz
