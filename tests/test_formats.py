"""Logs as CSV, gzip CSV and Parquet through pyarrow: bit-exact round trips, the same
one-line errors, and the command line reading and writing every format."""

from __future__ import annotations

import dataclasses
import gzip
import json

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from flexsense import DataError, log_from_simulation
from flexsense.io import Log, file_format, format_table, read_log, write_log, write_table
from flexsense.plant import interaction_run, preset

FORMATS = [".csv", ".csv.gz", ".parquet"]


def _log(n: int = 400) -> Log:
    rng = np.random.default_rng(3)
    t = np.arange(n) * 1e-3
    # subnormal, smallest normal, the largest a log may hold (MAX_MAGNITUDE: beyond it
    # the reader refuses the value, see test_values_beyond_the_contract_are_refused), 0.1, -0
    extremes = np.array([5e-324, -2.2250738585072014e-308, 1e100, 0.1, -0.0])
    truth = rng.normal(size=n)
    truth[: extremes.size] = extremes
    return Log(t, rng.normal(0, 0.3, n), np.cumsum(rng.normal(0, 1e-3, n)),
               truth={"true_x": truth, "true_tau_ext_1": rng.normal(size=n)})


@pytest.mark.parametrize("suffix", FORMATS)
def test_round_trip_is_bit_exact(tmp_path, suffix):
    log = _log()
    path = tmp_path / f"log{suffix}"
    write_log(path, log)
    back = read_log(path, truth=True)
    for name in ("time", "current", "position"):
        assert np.array_equal(getattr(back, name), getattr(log, name)), name
    for name, values in log.truth.items():
        assert back.truth[name].tobytes() == values.tobytes(), name  # -0.0 kept too
    assert back.columns == ("time", "current", "position", "true_x", "true_tau_ext_1")
    assert [p.name for p in tmp_path.iterdir()] == [path.name]  # no temporary left


@pytest.mark.parametrize("suffix", FORMATS)
def test_values_beyond_the_contract_are_refused(tmp_path, suffix):
    """The largest double round-trips through the file, but the reader refuses it: a log
    of such values overflowed the estimators into an all-NaN estimate with exit 0."""
    log = _log()
    x = log.truth["true_x"].copy()  # a log's arrays are read-only
    x[7] = 1.7976931348623157e308
    log = dataclasses.replace(log, truth={**log.truth, "true_x": x})
    path = tmp_path / f"log{suffix}"
    write_log(path, log)
    with pytest.raises(DataError, match=r"column 'true_x': expected a number of magnitude at "
                                        r"most 1e\+100, found 1.797"):
        read_log(path, truth=True)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(allow_nan=False, allow_infinity=False), min_size=1, max_size=40))
def test_csv_text_reads_back_every_float(values):
    """The writer's shortest form of any finite float64 parses back to the same bits."""
    text = format_table({"v": np.array(values)})
    lines = text.splitlines()
    assert lines[0] == "v"
    back = np.array([float(s) for s in lines[1:]])
    assert back.tobytes() == np.array(values, dtype=float).tobytes()


def test_file_format_by_name():
    assert [file_format(f"a{s}") for s in (".csv", ".CSV.GZ", ".gz", ".parquet", "")] == [
        "csv", "csv.gz", "csv.gz", "parquet", "csv"]


def test_gzip_csv_is_gzip_and_equals_the_csv(tmp_path):
    log = _log()
    write_log(tmp_path / "a.csv", log)
    write_log(tmp_path / "a.csv.gz", log)
    assert gzip.decompress((tmp_path / "a.csv.gz").read_bytes()) == (tmp_path / "a.csv").read_bytes()


def test_truncated_gzip_is_one_line_naming_the_file(tmp_path, cli):
    write_log(tmp_path / "a.csv.gz", _log(4000))
    cut = tmp_path / "cut.csv.gz"
    cut.write_bytes((tmp_path / "a.csv.gz").read_bytes()[:-3000])
    with pytest.raises(DataError, match=r"cut\.csv\.gz: .*(gzip|truncated|mid-row)"):
        read_log(cut)
    r = cli("validate", cut)
    assert r.code == 3 and len(r.err.strip().splitlines()) == 1 and str(cut) in r.err


def test_gzip_errors_name_row_and_column_like_csv(tmp_path):
    text = "time,current,position\n" + "".join(f"{k * 1e-3},0.1,0.2\n" for k in range(200))
    text = text.replace("0.05,0.1,0.2\n", "0.05,abc,0.2\n")
    path = tmp_path / "bad.csv.gz"
    path.write_bytes(gzip.compress(text.encode()))
    with pytest.raises(DataError, match=r"row 52, column 'current': expected a number, found 'abc'"):
        read_log(path)


def test_parquet_without_a_needed_column(tmp_path, cli):
    path = tmp_path / "p.parquet"
    pq.write_table(pa.table({"time": np.arange(200) * 1e-3, "current": np.zeros(200)}), path)
    with pytest.raises(DataError, match="missing required column 'position'"):
        read_log(path)
    out = tmp_path / "est.csv"
    r = cli("estimate", "--plant", "table1", path, "--out", out)
    assert r.code == 3 and "p.parquet" in r.err and not out.exists()


def test_parquet_nulls_and_text_columns_are_named(tmp_path):
    n = 200
    time = pa.array(np.arange(n) * 1e-3)
    current = pa.array([0.0] * 10 + [None] + [0.0] * (n - 11), type=pa.float64())
    path = tmp_path / "null.parquet"
    pq.write_table(pa.table({"time": time, "current": current, "position": np.zeros(n)}), path)
    with pytest.raises(DataError, match=r"row 11, column 'current': expected a finite number, "
                                        r"found an empty cell"):
        read_log(path)
    path2 = tmp_path / "text.parquet"
    pq.write_table(pa.table({"time": time, "current": ["x"] * n, "position": np.zeros(n)}), path2)
    with pytest.raises(DataError, match=r"column 'current': expected numbers, found string"):
        read_log(path2)


def test_not_a_parquet_file(tmp_path):
    path = tmp_path / "fake.parquet"
    path.write_text("time,current,position\n")
    with pytest.raises(DataError, match=r"fake\.parquet: not a readable Parquet file"):
        read_log(path)


@pytest.mark.parametrize("suffix", [".csv.gz", ".parquet"])
def test_cli_simulates_to_and_estimates_from_every_format(tmp_path, cli, suffix):
    """A log in another format gives the same estimate, to the bit, as the CSV log."""
    log_csv, log_other = tmp_path / "run.csv", tmp_path / f"run{suffix}"
    for path in (log_csv, log_other):
        r = cli("simulate", "--plant", "table1", "--signal", "multisine", "--duration", "3",
                "--fs", "1000", "--seed", "4", "--out", path)
        assert r.code == 0, r.err
    est = []
    for k, path in enumerate((log_csv, log_other)):
        out = tmp_path / f"est{k}.parquet"
        r = cli("estimate", "--plant", "table1", path, "--method", "smoother", "--json",
                "--out", out)
        assert r.code == 0, r.err
        est.append((json.loads(r.out)["nrmse"], pq.read_table(out)))
    assert est[0][0] == est[1][0]
    assert est[0][1].equals(est[1][1])


def test_write_table_refuses_a_missing_folder(tmp_path):
    with pytest.raises(DataError, match="does not exist"):
        write_table(tmp_path / "nope" / "x.parquet", {"a": np.zeros(3)})


def test_interaction_log_through_parquet_keeps_its_truth(tmp_path):
    res = interaction_run(preset("table1"), 2.0, n_samples=1000)
    write_log(tmp_path / "i.parquet", log_from_simulation(res))
    back = read_log(tmp_path / "i.parquet", truth=True)
    assert np.array_equal(back.truth["true_tau_ext_3"], res.tau_ext[:, 2])


def test_parquet_float_columns_are_written_without_a_dictionary(tmp_path):
    """Every column plainly encoded (a dictionary of distinct floats only costs the writer
    and the reader), and read back exactly."""
    t = np.arange(50_000) * 1e-3
    log = Log(t, np.sin(t), np.cos(t))
    path = tmp_path / "run.parquet"
    write_log(path, log)
    meta = pq.ParquetFile(path).metadata
    encodings = {e for g in range(meta.num_row_groups) for c in range(meta.num_columns)
                 for e in meta.row_group(g).column(c).encodings}
    assert not encodings & {"PLAIN_DICTIONARY", "RLE_DICTIONARY"}, encodings
    back = read_log(path)
    np.testing.assert_array_equal(back.position, log.position)
    np.testing.assert_array_equal(back.current, log.current)
