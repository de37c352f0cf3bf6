"""Logs read straight from the files benches write (MATLAB v5 and v7.3, HDF5, TDMS):
the same log, and the same identification, as from the CSV of the same numbers; and the
one-line refusals of a variable, a column or a channel that is not there."""

from __future__ import annotations

import json

import numpy as np
import pytest
import scipy.io
from conftest import EMPS

from flexsense import read_log
from flexsense.errors import DataError
from flexsense.io import write_table

N = 2000


def _arrays():
    t = np.arange(N) * 1e-3
    return t, 0.2 * np.sin(7 * t), np.cumsum(np.cos(3 * t)) * 1e-3, np.sin(2 * t)


def _same(log, ref):
    assert log.n_samples == ref.n_samples
    np.testing.assert_array_equal(log.time, ref.time)
    np.testing.assert_array_equal(log.current, ref.current)
    np.testing.assert_array_equal(log.position, ref.position)
    assert dict(log.sensors).keys() == dict(ref.sensors).keys()
    for nm in ref.sensors:
        np.testing.assert_array_equal(log.sensors[nm], ref.sensors[nm])


@pytest.fixture
def csv_log(tmp_path):
    t, i, q, q1 = _arrays()
    write_table(tmp_path / "ref.csv", {"time": t, "current": i, "position": q,
                                       "position_1": q1})
    return read_log(tmp_path / "ref.csv")


COLUMNS = {"time": "t", "current": "y[:,0]", "position": "y[:,1]", "position_1": "q1"}


def test_a_matlab_v5_file_is_the_csv_log(tmp_path, csv_log):
    t, i, q, q1 = _arrays()
    scipy.io.savemat(tmp_path / "run.mat", {"t": t[:, None], "y": np.column_stack([i, q]),
                                            "q1": q1, "gain": 3.0, "label": "bench 2"})
    _same(read_log(tmp_path / "run.mat", columns=COLUMNS), csv_log)


def test_a_matlab_v73_file_is_the_same_log(tmp_path, csv_log):
    """MATLAB's v7.3 is HDF5 with every matrix transposed (column-major): written here as
    MATLAB writes it, read back in MATLAB's orientation."""
    h5py = pytest.importorskip("h5py", reason="the hdf5 extra is not installed")
    t, i, q, q1 = _arrays()
    path = tmp_path / "run73.mat"
    with h5py.File(path, "w", userblock_size=512) as f:
        f["t"] = t[None, :]                       # MATLAB's N×1, stored 1×N
        f["y"] = np.column_stack([i, q]).T        # MATLAB's N×2, stored 2×N
        f["q1"] = q1[None, :]
    with open(path, "r+b") as raw:                # MATLAB's header in the user block
        raw.write(b"MATLAB 7.3 MAT-file, Platform: GLNXA64".ljust(116) + b"\0" * 8
                  + b"\x00\x02IM")
    _same(read_log(path, columns=COLUMNS), csv_log)


def test_an_hdf5_and_a_tdms_file_are_the_same_log(tmp_path, csv_log):
    h5py = pytest.importorskip("h5py", reason="the hdf5 extra is not installed")
    nptdms = pytest.importorskip("nptdms", reason="the tdms extra is not installed")
    t, i, q, q1 = _arrays()
    with h5py.File(tmp_path / "run.h5", "w") as f:
        f["run/time"], f["run/current"], f["run/qm"], f["run/q1"] = t, i, q, q1
    _same(read_log(tmp_path / "run.h5", columns={
        "time": "run/time", "current": "run/current", "position": "run/qm",
        "position_1": "run/q1"}), csv_log)
    channels = [nptdms.ChannelObject("Log", name, v)
                for name, v in (("Time", t), ("Current", i), ("Motor", q), ("Load", q1))]
    with nptdms.TdmsWriter(tmp_path / "run.tdms") as w:
        w.write_segment(channels)
    _same(read_log(tmp_path / "run.tdms", columns={
        "time": "Log/Time", "current": "Log/Current", "position": "Log/Motor",
        "position_1": "Log/Load"}), csv_log)
    # a group without the time channel: one line naming what the file has
    with nptdms.TdmsWriter(tmp_path / "notime.tdms") as w:
        w.write_segment(channels[1:])
    with pytest.raises(DataError, match=r"notime.tdms: row 1: missing required column "
                                        r"'Log/Time' \(time\); found columns: Log/Current, "
                                        r"Log/Motor, Log/Load"):
        read_log(tmp_path / "notime.tdms", columns={
            "time": "Log/Time", "current": "Log/Current", "position": "Log/Motor"})


def test_the_command_line_names_a_matrix_column(cli, tmp_path):
    """``--columns current=y[:,0]``: the comma inside the brackets is the index's."""
    t, i, q, q1 = _arrays()
    scipy.io.savemat(tmp_path / "run.mat", {"t": t, "y": np.column_stack([i, q]), "q1": q1})
    r = cli("validate", tmp_path / "run.mat", "--columns",
            "time=t,current=y[:,0],position=y[:,1],position_1=q1", "--json")
    assert r.code == 0, r.err
    doc = json.loads(r.out)
    assert doc["n_samples"] == N and "position_1" in json.dumps(doc)


def test_what_a_matlab_file_does_not_have_is_named(tmp_path):
    t, i, q, _ = _arrays()
    scipy.io.savemat(tmp_path / "run.mat", {"t": t, "y": np.column_stack([i, q])})
    with pytest.raises(DataError, match=r"missing required column 'vir' \(current\)"
                                        r".*found columns: t, y\[:,0\], y\[:,1\]"):
        read_log(tmp_path / "run.mat", columns={"time": "t", "current": "vir"})
    with pytest.raises(DataError, match=r"missing column 'y\[:,5\]' \(position_1, as "
                                        r"--columns names it\); found columns: t, y\[:,0\]"):
        read_log(tmp_path / "run.mat", columns={**COLUMNS, "position_1": "y[:,5]"})
    scipy.io.savemat(tmp_path / "short.mat", {"t": t, "i": i[:-5], "q": q})
    with pytest.raises(DataError, match="column 't' has 2000 samples, 'i' 1995"):
        read_log(tmp_path / "short.mat", columns={"time": "t", "current": "i", "position": "q"})
    (tmp_path / "bad.mat").write_bytes(b"not a mat file at all" * 10)
    with pytest.raises(DataError, match="bad.mat: not a readable MATLAB file"):
        read_log(tmp_path / "bad.mat")


def test_a_damaged_tdms_file_is_one_line(cli, tmp_path):
    """npTDMS logged "[nptdms.reader WARNING] Unrecognised version number: 0" to stderr
    before the refusal: two lines. Its log is held below errors while it reads."""
    pytest.importorskip("nptdms")
    bad = tmp_path / "bad.tdms"
    bad.write_bytes(b"TDSm" + bytes(100))
    r = cli("validate", bad, "--columns", "time=g/t,current=g/i,position=g/q")
    assert r.code == 3 and r.err.count("\n") == 1, r.err
    assert r.err.startswith(f"flexsense validate: error: {bad}: not a readable TDMS file")


@pytest.mark.skipif(not (EMPS / "DATA_EMPS.mat").exists(), reason=f"no EMPS data in {EMPS}")
def test_emps_identified_from_its_mat_file_as_from_csv(cli, tmp_path):
    """The published benchmark file itself, ``--columns time=t,current=vir,position=qm``:
    the same parameters as from the CSV the benchmark wrote of it, to 1e-12."""
    d = scipy.io.loadmat(EMPS / "DATA_EMPS.mat")
    write_table(tmp_path / "emps.csv", {"t": d["t"].ravel(), "vir": d["vir"].ravel(),
                                        "qm": d["qm"].ravel()})
    plant = tmp_path / "emps.toml"
    plant.write_text(f"[actuator]\ninertia = 90.0\ntorque_constant = "
                     f"{float(d['gtau'].squeeze())!r}\n")
    got = {}
    for name in ("emps.csv", "DATA_EMPS.mat"):
        path = tmp_path / name if name.endswith(".csv") else EMPS / name
        r = cli("identify", "actuator", "--plant", plant, path, "--columns",
                "time=t,current=vir,position=qm", "--current-timing", "sampled", "--json")
        assert r.code == 0, r.err
        got[name] = json.loads(r.out)["parameters"]
    for key, value in got["emps.csv"].items():
        assert got["DATA_EMPS.mat"][key] == pytest.approx(value, rel=1e-12, abs=1e-12)
    assert got["emps.csv"]["inertia"] == pytest.approx(95.1089, rel=0.01)
