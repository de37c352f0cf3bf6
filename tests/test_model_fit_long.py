"""The output-error chain fit over logs longer than memory (issue 19, Deliver 1): its
samples on a row store read a chunk at a time, a spooled log taken as it is, and what needs
whole arrays (the band, the starts, the diagnostics) from the log's first rows.

The memory bound itself is measured by ``benchmarks/bench_model_fit.py --long`` (peak at
100 k, 1 M and 10 M samples); here the stores are put on disk (``SPILL_ROWS`` lowered), the
chunks made small and ``HEAD_ROWS`` lowered, so that a 12 s log takes the long-log paths.
"""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from flexsense import (
    PositionLoop,
    identify_chain_model,
    log_from_simulation,
    multisine,
    preset,
    simulate,
)
from flexsense.dsp import chunked
from flexsense.ident import fit_data, model, output_error
from flexsense.io import open_log, write_log, write_plant
from flexsense.io import spooled as spooled_module
from flexsense.plant import starting_guess

TRUE = preset("table1")
BAND = 2 * np.pi * 100.0  # the band given, so that every fit below sees the same signals


@pytest.fixture(scope="module")
def broadband():
    """12 s broadband (1–300 rad/s) at 80 rad/s with the encoder behind the shaft, the
    first 3 s dropped: 9,000 samples."""
    loop = PositionLoop.for_plant(TRUE, velocity_bias=80.0)
    run = simulate(TRUE, multisine(12.0, 1000.0, 0.3, (1.0, 300.0)), 1000.0, loop=loop, seed=1)
    return log_from_simulation(run, sensors=("position_3",))[3000:]


def _spooled(log, tmp_path, monkeypatch):
    monkeypatch.setattr(chunked, "SPILL_ROWS", 64)  # every store on a temporary file
    monkeypatch.setattr(fit_data, "CHUNK", 777)  # chunks that do not divide the log
    path = tmp_path / "run.csv"
    write_log(path, log)
    return open_log(path)


def _k(result):
    return np.asarray(result.parameters["stiffness"])


def test_the_fit_over_a_spooled_log_in_chunks_is_the_whole_fit(broadband, tmp_path, monkeypatch):
    """The same log in memory and spooled to a temporary file, its fit's store on disk and
    read in chunks of 777 samples: the same parameters, errors and fit to 1e-9 (measured:
    parameters 7e-15, errors 9e-13, the series 2.4e-13 of its range — the chunked low-pass
    and interpolation are the whole arrays' to rounding)."""
    whole = identify_chain_model(starting_guess(TRUE), broadband, bandwidth=BAND)
    with _spooled(broadband, tmp_path, monkeypatch) as log:
        assert not isinstance(log, type(broadband))  # spooled, not read whole
        chunks = identify_chain_model(starting_guess(TRUE), log, bandwidth=BAND)
    for name in ("stiffness", "damping"):
        np.testing.assert_allclose(chunks.parameters[name], whole.parameters[name], rtol=1e-9)
        np.testing.assert_allclose(chunks.stderr[name], whole.stderr[name], rtol=1e-9)
    assert chunks.fit_percent == pytest.approx(whole.fit_percent, rel=1e-9)
    assert chunks.details["fit_position_3"] == pytest.approx(whole.details["fit_position_3"],
                                                             rel=1e-9)
    assert chunks.n_samples == whole.n_samples
    np.testing.assert_allclose(chunks.series.model, whole.series.model, rtol=0,
                               atol=1e-9 * np.ptp(whole.series.model))


def test_a_log_longer_than_its_head_is_started_from_its_first_rows(broadband, tmp_path,
                                                                   monkeypatch):
    """``HEAD_ROWS`` at 4,000 of the 9,000 rows: the starts from the first 4,000 (the note
    says so), the motor signals and the fit over all rows in chunks. The optimum is the whole
    fit's (the same cost; only the start differs): k within a tenth of its standard error
    (the iteration's own stopping rule; measured 2.5e-7 of it), and within 0.1 % of the truth
    (measured: 0.027 %);
    its series every 2nd sample when 4,500 are allowed."""
    whole = identify_chain_model(starting_guess(TRUE), broadband, bandwidth=BAND)
    monkeypatch.setattr(model, "HEAD_ROWS", 4000)
    monkeypatch.setattr(model, "CHUNK", 1000)  # the motor signals in 9 chunks
    monkeypatch.setattr(output_error, "SERIES_POINTS", 4500)
    with _spooled(broadband, tmp_path, monkeypatch) as log:
        long = identify_chain_model(starting_guess(TRUE), log, bandwidth=BAND)
    assert any(note.code == "head" and "first 4000 rows; the fit over all 9000" in note.message
               for note in long.notes)
    assert abs(_k(long)[0] - _k(whole)[0]) <= 0.1 * whole.stderr["stiffness"][0]
    assert abs(_k(long)[0] / 1.2 - 1) < 1e-3
    assert long.n_samples == whole.n_samples
    assert long.series.time.size == pytest.approx(whole.series.time.size / 2, abs=1)
    np.testing.assert_allclose(long.series.time, whole.series.time[np.isin(
        whole.series.time, long.series.time)])


def _not_whole(*args, **kwargs):
    raise AssertionError("the long log was read whole")


def test_cli_identify_chain_model_spools_a_long_log(broadband, cli, tmp_path, monkeypatch):
    """``identify chain --method model`` on a file longer than ``SPILL_ROWS``: spooled (never
    read whole), and the plant it writes is the in-memory run's to 1e-9."""
    path = tmp_path / "run.csv"
    write_log(path, broadband)
    write_plant(tmp_path / "guess.toml", starting_guess(TRUE))
    args = ("identify", "chain", "--method", "model", "--plant", tmp_path / "guess.toml", path,
            "--json", "--quiet")
    r = cli(*args, "--out", tmp_path / "whole.toml")
    assert r.code == 0, r.err
    monkeypatch.setattr(chunked, "SPILL_ROWS", 64)
    monkeypatch.setattr(spooled_module, "read_log", _not_whole)
    r2 = cli(*args, "--out", tmp_path / "spooled.toml")
    assert r2.code == 0, r2.err
    a, b = json.loads(r.out), json.loads(r2.out)
    np.testing.assert_allclose(b["parameters"]["stiffness"], a["parameters"]["stiffness"],
                               rtol=1e-9)
    np.testing.assert_allclose(b["parameters"]["damping"], a["parameters"]["damping"], rtol=1e-9)


def test_the_stiffness_grid_on_the_first_rows_leaves_the_fit_as_it_was(broadband, monkeypatch):
    """The grid of uniform stiffness scales reads only the first ``SEARCH_ROWS`` samples of
    a longer log (it finds the basin; the fit descends on every row): lowered to 2,000 of
    the 9,000 samples, from the plant file's stiffness at 0.2× and at the starting guess,
    the fit is the same to the last digit (measured equal)."""
    far = dataclasses.replace(TRUE, chain=dataclasses.replace(TRUE.chain, stiffness=(0.2,) * 3))
    for start in (far, starting_guess(TRUE)):
        whole = identify_chain_model(start, broadband, bandwidth=BAND)
        with monkeypatch.context() as m:
            m.setattr(output_error, "SEARCH_ROWS", 2000)
            head = identify_chain_model(start, broadband, bandwidth=BAND)
        assert _k(head) == pytest.approx(_k(whole), rel=1e-12)
        assert head.stderr["stiffness"] == pytest.approx(whole.stderr["stiffness"], rel=1e-12)
