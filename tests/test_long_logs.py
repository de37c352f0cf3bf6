"""Logs longer than memory (issue 13, bounded memory): every chunked path equals its
whole-array form to 1e-12, with chunk sizes that do not divide the log, and the stores
on disk as well as in memory; a spooled log reads and refuses exactly as read_log.

The memory bound itself is measured by ``benchmarks/bench_long_logs.py`` (peak memory at
1 M, 10 M and 50 M rows); here ``SPILL_ROWS`` is lowered so that short logs take the
long-log paths (temporary files) and compare with the in-memory ones.
"""

from __future__ import annotations

import errno
import gzip
import json
import tempfile
from collections.abc import Callable

import numpy as np
import pyarrow as pa
import pyarrow.csv as pa_csv
import pyarrow.parquet as pq
import pytest

from flexsense import (
    EstimateOptions,
    Log,
    PositionLoop,
    identify_actuator,
    log_from_simulation,
    multisine,
    plots,
    preset,
    simulate,
)
from flexsense.cli import estimate as estimate_cli
from flexsense.dsp import (
    RowStore,
    chunk_ranges,
    chunked,
    friction_sign,
    friction_sign_chunks,
    zero_phase_lowpass,
    zero_phase_lowpass_chunks,
)
from flexsense.errors import DataError
from flexsense.ident.regressors import motor_signal_chunks, motor_signals
from flexsense.io import SpooledLog, open_log, read_log, tables, write_log, write_table, write_table_chunks
from flexsense.io import spooled as spooled_module
from flexsense.observers import (
    SteadyStateKalman,
    filter_chunks,
    kalman_design,
    rts_smoother,
    smoother_chunks,
)
from flexsense.pipeline import estimate_log
from flexsense.plant import interaction_run

DT = 1e-3
#: Chunks that divide none of the logs below (and a prime).
CHUNKS = (997, 4099)


@pytest.fixture
def on_disk(monkeypatch):
    """Every store of more than 64 rows on a temporary file; logs above that are spooled,
    a CSV file parsed in blocks of 4 kB."""
    monkeypatch.setattr(chunked, "SPILL_ROWS", 64)
    monkeypatch.setattr(tables, "CSV_BLOCK", 4096)


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


def _gather(n: int, k: int) -> tuple[np.ndarray, Callable[[int, np.ndarray], None]]:
    out = np.full((n, k), np.nan)

    def put(a: int, rows: np.ndarray) -> None:
        out[a:a + rows.shape[0]] = np.asarray(rows).reshape(rows.shape[0], -1)

    return out, put


def test_chunk_ranges_cover_the_rows_once_and_merge_a_short_tail():
    for n, size in ((10_000, 997), (1000, 990), (50, 16), (16, 20)):
        ranges = chunk_ranges(n, size)
        assert ranges[0][0] == 0 and ranges[-1][1] == n
        assert all(b == c for (_, b), (c, _) in zip(ranges, ranges[1:]))
        assert all(b - a >= chunked.MIN_CHUNK for a, b in ranges) or len(ranges) == 1
    with pytest.raises(DataError, match="chunk: expected an integer >= 16"):
        chunk_ranges(100, 8)


def test_row_store_on_disk_reads_back_what_was_written():
    rng = np.random.default_rng(0)
    x = rng.normal(size=(1000, 3))
    with RowStore(1000, 3, on_disk=True) as store:
        for a, b in reversed(chunk_ranges(1000, 97)):
            store.write(a, x[a:b])
        assert np.array_equal(store.read(0, 1000), x)
        assert np.array_equal(store.read(333, 334), x[333:334])


@pytest.mark.parametrize("disk", [False, True])
@pytest.mark.parametrize("chunk", CHUNKS)
def test_chunked_zero_phase_lowpass_equals_sosfiltfilt(chunk, disk, monkeypatch):
    if disk:
        monkeypatch.setattr(chunked, "SPILL_ROWS", 64)
    rng = np.random.default_rng(1)
    x = np.cumsum(rng.normal(size=(20_011, 2)), axis=0)
    y, put = _gather(*x.shape)
    zero_phase_lowpass_chunks(lambda a, b: x[a:b], x.shape[0], put, 150.0, DT, order=4,
                              chunk=chunk)
    # scipy's sosfiltfilt is the oracle: measured bit-identical, bound 1e-12
    assert _rel(y, zero_phase_lowpass(x, 150.0, DT, order=4)) <= 1e-12


@pytest.mark.parametrize("causal", [False, True])
def test_chunked_friction_sign_equals_the_whole(causal, on_disk):
    t = np.arange(30_001) * DT
    pos = np.sin(2.0 * t) + 0.3 * np.sin(11.0 * t)
    whole = friction_sign(pos, DT, 100.0, causal=causal)
    got, put = _gather(t.size, 1)
    friction_sign_chunks(lambda a, b: pos[a:b, None], t.size, put, DT, 100.0, causal=causal,
                         chunk=997)
    assert np.array_equal(got[:, 0], whole)


def _actuator_log(n: int = 30_000, velocity: bool = False) -> Log:
    true = preset("table1-actuator")
    cur = multisine(n / 1000.0, 1000.0, 0.5, (2.0, 200.0))
    log = log_from_simulation(simulate(true, cur, 1000.0, loop=PositionLoop.for_plant(true),
                                       seed=0))
    if velocity:
        w = np.gradient(log.position, DT)
        log = Log(log.time, log.current, log.position, velocity=w)
    return log


@pytest.mark.parametrize("timing", ["held", "sampled"])
@pytest.mark.parametrize("velocity", [False, True])
def test_chunked_motor_signals_equal_the_whole(velocity, timing, on_disk):
    log = _actuator_log(velocity=velocity)
    log = Log(log.time, log.current, log.position, velocity=log.velocity, current_timing=timing)
    whole = motor_signals(log, 600.0)
    parts = list(motor_signal_chunks(log, 600.0, chunk=997))
    assert len(parts) > 10 and parts[0].first == whole.first
    for name in ("time", "current", "position", "velocity", "acceleration", "friction_sign"):
        joined = np.concatenate([getattr(p, name) for p in parts])
        assert joined.shape == getattr(whole, name).shape
        assert _rel(joined, getattr(whole, name)) <= 1e-12, name


def test_chunked_actuator_identification_equals_the_whole(on_disk):
    log = _actuator_log()
    nominal = preset("table1-actuator")
    whole = identify_actuator(nominal, log)
    for chunk in CHUNKS:
        part = identify_actuator(nominal, log, chunk=chunk)
        for name, value in whole.parameters.items():
            # the normal equations add up in another order: measured 1e-15..1e-13
            assert part.parameters[name] == pytest.approx(value, rel=1e-12, abs=1e-15), name
        assert part.n_samples == whole.n_samples


def _interaction() -> tuple[object, object, np.ndarray]:
    plant = preset("table1")
    run = interaction_run(plant, 2.0, n_samples=30_000)
    return plant, run, friction_sign(run.position, DT, 100.0, causal=False)


@pytest.mark.parametrize("chunk", CHUNKS)
def test_chunked_kalman_filter_and_smoother_equal_the_whole(chunk):
    plant, run, sign = _interaction()
    design = kalman_design(plant, DT)
    n = run.position.size

    def rows(a, b):
        return run.current[a:b], run.position[a:b], sign[a:b]

    smooth, put = _gather(n, design.a.shape[0])
    smoother_chunks(plant, design, n, rows, put, chunk=chunk)
    whole = rts_smoother(plant, design, run.current, run.position, sign).states
    # measured bit-identical (the modal products are computed sample by sample)
    assert np.max(np.abs(smooth - whole) / np.max(np.abs(whole), axis=0)) <= 1e-12
    filt, put = _gather(n, design.a.shape[0])
    filter_chunks(plant, design, n, rows, put, chunk=chunk)
    whole = SteadyStateKalman(plant, design).run(run.current, run.position, sign).states
    assert np.max(np.abs(filt - whole) / np.max(np.abs(whole), axis=0)) <= 1e-12


@pytest.mark.parametrize("method", ["smoother", "kalman"])
def test_estimate_over_a_spooled_log_equals_the_in_memory_one(method, tmp_path, monkeypatch):
    plant = preset("table1")
    log = log_from_simulation(interaction_run(plant, 2.0, n_samples=20_000))
    path = tmp_path / "run.parquet"
    write_log(path, log)
    whole = estimate_log(plant, read_log(path, truth=True), EstimateOptions(method))
    monkeypatch.setattr(chunked, "SPILL_ROWS", 64)
    with open_log(path, truth=True) as spooled:
        assert isinstance(spooled, SpooledLog)
        part = estimate_log(plant, spooled, EstimateOptions(method), chunk=997)
    assert list(part.columns) == list(whole.columns)
    for name, values in whole.columns.items():
        assert _rel(part.columns[name], values) <= 1e-12, name
    for key in ("tau_ext", "tau_ref"):
        assert part.summary["nrmse"][key] == pytest.approx(whole.summary["nrmse"][key], rel=1e-12)
    assert part.summary["nrmse_window_s"] == whole.summary["nrmse_window_s"]
    assert np.array_equal(part.truth, whole.truth)


@pytest.mark.parametrize("suffix", ["csv", "csv.gz", "parquet"])
def test_a_spooled_log_reads_as_read_log(suffix, tmp_path, on_disk):
    rng = np.random.default_rng(2)
    t = np.arange(5000) * DT
    log = Log(t, rng.normal(size=t.size), np.cumsum(rng.normal(size=t.size)),
              velocity=rng.normal(size=t.size), truth={"true_tau_ext_1": rng.normal(size=t.size)})
    path = tmp_path / f"run.{suffix}"
    write_log(path, log)
    whole = read_log(path, truth=True)
    with open_log(path, truth=True) as spooled:
        assert isinstance(spooled, SpooledLog)
        assert (spooled.n_samples, spooled.dt, spooled.fs) == (whole.n_samples, whole.dt, whole.fs)
        assert spooled.columns == whole.columns and spooled.has_velocity
        again = spooled[0:spooled.n_samples]
        for name in ("time", "current", "position", "velocity"):
            assert np.array_equal(getattr(again, name), getattr(whole, name)), name
        assert np.array_equal(again.truth["true_tau_ext_1"], whole.truth["true_tau_ext_1"])
        assert np.array_equal(spooled[1234:2345].position, whole.position[1234:2345])


def _bad_files(tmp_path):
    t = np.arange(5000) * DT
    cur, pos = np.zeros(t.size), np.sin(t)
    cases = {}
    jitter = t.copy()
    jitter[3210] += 0.4 * DT
    cases["jitter.csv"] = {"time": jitter, "current": cur, "position": pos}
    dup = t.copy()
    dup[4321] = dup[4320]
    cases["duplicate.parquet"] = {"time": dup, "current": cur, "position": pos}
    cases["nocurrent.parquet"] = {"time": t, "position": pos}
    for name, cols in cases.items():  # Parquet in row groups of 997 rows
        blocks = [{k: v[a:b] for k, v in cols.items()} for a, b in chunk_ranges(t.size, 997)]
        write_table_chunks(tmp_path / name, list(cols), blocks)
    text = (tmp_path / "jitter.csv").read_text().splitlines()
    text[2500] = text[2500].rsplit(",", 1)[0] + ",abc"
    (tmp_path / "cell.csv").write_text("\n".join(text) + "\n")
    write_table(tmp_path / "whole.csv.gz", {"time": t, "current": cur, "position": pos})
    data = (tmp_path / "whole.csv.gz").read_bytes()
    (tmp_path / "truncated.csv.gz").write_bytes(data[: len(data) // 2])
    nan = pos.copy()
    nan[4000] = np.nan
    pq.write_table(pa.table({"time": t, "current": cur, "position": nan}), tmp_path / "nan.parquet",
                   row_group_size=997)
    return ["jitter.csv", "duplicate.parquet", "nocurrent.parquet", "cell.csv",
            "truncated.csv.gz", "nan.parquet"]


def _not_whole(*args, **kwargs):
    raise AssertionError("open_log read the file whole instead of streaming it")


def test_a_spooled_log_refuses_as_read_log(tmp_path, on_disk, monkeypatch):
    for name in _bad_files(tmp_path):
        path = tmp_path / name
        with pytest.raises(DataError) as whole:
            read_log(path)
        with monkeypatch.context() as m, pytest.raises(DataError) as spooled:
            m.setattr(spooled_module, "read_log", _not_whole)
            open_log(path)
        assert str(spooled.value) == str(whole.value), name
        assert str(path) in str(spooled.value)


def test_write_table_chunks_writes_what_write_table_writes(tmp_path):
    rng = np.random.default_rng(3)
    cols = {"time": np.arange(10_000) * DT, "x": rng.normal(size=10_000)}
    blocks = [{k: v[a:b] for k, v in cols.items()} for a, b in chunk_ranges(10_000, 997)]
    for suffix in ("csv", "csv.gz"):
        write_table(tmp_path / f"a.{suffix}", cols)
        write_table_chunks(tmp_path / f"b.{suffix}", list(cols), blocks)
        opener = gzip.open if suffix == "csv.gz" else open
        with opener(tmp_path / f"a.{suffix}", "rb") as fa, opener(tmp_path / f"b.{suffix}", "rb") as fb:
            assert fa.read() == fb.read()
    write_table_chunks(tmp_path / "b.parquet", list(cols), blocks)
    back = pq.read_table(tmp_path / "b.parquet")
    assert back.column_names == list(cols)
    assert np.array_equal(back.column("x").to_numpy(), cols["x"])


def test_write_table_chunks_leaves_nothing_when_a_block_fails(tmp_path):
    def blocks():
        yield {"time": np.arange(10.0)}
        raise DataError("block 2 failed")

    with pytest.raises(DataError, match="block 2 failed"):
        write_table_chunks(tmp_path / "out.csv", ["time"], blocks())
    assert list(tmp_path.iterdir()) == []


def test_cli_estimate_on_a_spooled_log_writes_what_the_in_memory_run_writes(cli, tmp_path,
                                                                           monkeypatch):
    plant = preset("table1")
    # two chunks of the default size (65536 rows), on temporary files
    log = log_from_simulation(interaction_run(plant, 2.0, n_samples=70_000))
    path = tmp_path / "run.csv"
    write_log(path, log)
    r = cli("estimate", "--plant", "table1", path, "--method", "smoother", "--out",
            tmp_path / "whole.csv", "--json")
    assert r.code == 0, r.err
    monkeypatch.setattr(chunked, "SPILL_ROWS", 64)
    monkeypatch.setattr(spooled_module, "read_log", _not_whole)
    r2 = cli("estimate", "--plant", "table1", path, "--method", "smoother", "--out",
             tmp_path / "spooled.csv", "--json")
    assert r2.code == 0, r2.err
    a, b = read_log_table(tmp_path / "whole.csv"), read_log_table(tmp_path / "spooled.csv")
    for name in a:
        assert _rel(b[name], a[name]) <= 1e-12, name
    assert json.loads(r2.out)["nrmse"] == pytest.approx(json.loads(r.out)["nrmse"], rel=1e-12)


def read_log_table(path):
    table = pa_csv.read_csv(path)
    return {nm: table.column(nm).to_numpy() for nm in table.column_names}


def test_cli_plots_a_spooled_estimate_every_mth_sample(cli, tmp_path, monkeypatch):
    pytest.importorskip("matplotlib")
    plant = preset("table1")
    path = tmp_path / "run.parquet"
    write_log(path, log_from_simulation(interaction_run(plant, 2.0, n_samples=5000)))
    monkeypatch.setattr(chunked, "SPILL_ROWS", 64)
    monkeypatch.setattr(spooled_module, "read_log", _not_whole)
    monkeypatch.setattr(estimate_cli, "PLOT_POINTS", 700)  # every 8th sample
    seen = {}

    def plot_estimate(path, time, tau, band, truth, title):
        seen.update(time=time, tau=tau, truth=truth)

    monkeypatch.setattr(plots, "plot_estimate", plot_estimate)
    r = cli("estimate", "--plant", "table1", path, "--method", "kalman", "--out",
            tmp_path / "est.csv", "--plot", tmp_path / "est.png")
    assert r.code == 0, r.err
    whole = read_log_table(tmp_path / "est.csv")
    assert np.array_equal(seen["time"], whole["time"][::8])
    assert np.array_equal(seen["tau"], whole["tau_ext"][::8])
    truth = read_log(path, truth=True).truth["true_tau_ext_3"]
    assert np.array_equal(seen["truth"], truth[::8])


def test_a_full_temporary_folder_is_named(monkeypatch, tmp_path):
    """The store of a long estimate spills to the temporary folder; a full one was "No space
    left on device" with no path: the folder, the room needed and the fix are named."""
    class Full:
        def truncate(self, size):
            raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(chunked.tempfile, "TemporaryFile", lambda: Full())
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    with pytest.raises(DataError, match=rf"the temporary folder {tmp_path}: No space left on "
                                        rf"device \(a store of 8 MB .*set TMPDIR"):
        RowStore(1_000_000, 1, on_disk=True)
