"""Every column kind under the file's own names and units (``--columns``, ``--units``):
read back in SI exactly, mapped names shadowing the file's, and one-line refusals."""

from __future__ import annotations

import numpy as np
import pytest

from flexsense import read_log
from flexsense.errors import DataError
from flexsense.io import write_table
from flexsense.io.spooled import open_log

N = 3000


def _bench_file(path, rows: int = N):
    """A bench's own column names (spaces, units in the names) and units."""
    t = np.arange(rows) * 1e-3
    cols = {"t [ms]": t * 1e3, "drive current mA": 100.0 * np.sin(3 * t),
            "motor deg": np.degrees(2.0 * t), "second encoder": np.degrees(1.9 * t),
            "upper torque Nmm": 1e3 * np.cos(5 * t), "load kN m": 1e-3 * np.sin(t),
            "position_7": 0.5 * t, "position_2": np.zeros(rows),
            "true tau": 0.2 * np.sin(t)}
    write_table(path, cols)
    return t


COLUMNS = {"time": "t [ms]", "current": "drive current mA", "position": "motor deg",
           "position_1": "second encoder", "shaft_torque_1": "upper torque Nmm",
           "load_torque_2": "load kN m", "position_2": "position_7",
           "true_tau_ext_2": "true tau"}
UNITS = {"time": "ms", "current": "mA", "position": "deg", "position_1": "deg",
         "shaft_torque_1": "N mm", "load_torque_2": "kN m"}


@pytest.mark.parametrize("reader", [read_log, open_log])
def test_every_kind_is_read_under_its_canonical_name_in_si(tmp_path, reader):
    """Truth: the arrays written (to float64 rounding of the unit factors)."""
    path = tmp_path / "bench.csv"
    t = _bench_file(path)
    log = reader(path, columns=COLUMNS, units=UNITS, truth=True)
    assert log.n_samples == N and log.fs == pytest.approx(1000.0, rel=1e-12)
    whole = log[0:N]
    np.testing.assert_allclose(whole.current, 0.1 * np.sin(3 * t), rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(whole.position, 2.0 * t, rtol=1e-12, atol=1e-15)
    assert set(whole.sensors) == {"position_1", "shaft_torque_1", "load_torque_2",
                                  "position_2"}
    np.testing.assert_allclose(whole.sensors["position_1"], 1.9 * t, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(whole.sensors["shaft_torque_1"], np.cos(5 * t), rtol=1e-12)
    np.testing.assert_allclose(whole.sensors["load_torque_2"], np.sin(t), rtol=1e-12,
                               atol=1e-15)
    # the file's position_7 is read as position_2; its own position_2 (zeros) is not
    np.testing.assert_array_equal(whole.sensors["position_2"], 0.5 * t)
    np.testing.assert_array_equal(whole.truth["true_tau_ext_2"], 0.2 * np.sin(t))


def test_a_rigid_axis_truth_column_under_its_own_name(tmp_path):
    path = tmp_path / "axis.csv"
    t = np.arange(N) * 1e-3
    write_table(path, {"time": t, "current": np.zeros(N), "position": t,
                       "true_tau_ext": np.ones(N)})
    log = read_log(path, columns={"true_tau_ext_0": "true_tau_ext"}, truth=True)
    assert list(log.truth) == ["true_tau_ext_0"]
    # under its own name it is read, and the estimate says it is not compared
    assert list(read_log(path, truth=True).truth) == ["true_tau_ext"]


def test_unknown_names_missing_columns_and_clashes_are_one_line(tmp_path):
    path = tmp_path / "bench.csv"
    _bench_file(path)
    with pytest.raises(DataError, match=r"unknown column 'position2'; did you mean "
                                        r"'position_2' or 'position'\?"):
        read_log(path, columns={**COLUMNS, "position2": "second encoder"})
    with pytest.raises(DataError, match=r"row 1: missing column 'third encoder' "
                                        r"\(position_3, as --columns names it\)"):
        read_log(path, columns={**COLUMNS, "position_3": "third encoder"}, units=UNITS)
    with pytest.raises(DataError, match="'second encoder' is given for both position_1 and "
                                        "position_3"):
        read_log(path, columns={**COLUMNS, "position_3": "second encoder"})
    with pytest.raises(DataError, match="unknown unit 'furlong' for load_torque_2; expected "
                                        "one of: N m"):
        read_log(path, columns=COLUMNS, units={**UNITS, "load_torque_2": "furlong"})


def test_the_command_line_takes_names_with_spaces(cli, tmp_path):
    path = tmp_path / "bench.csv"
    _bench_file(path)
    cols = ",".join(f"{k}={v}" for k, v in COLUMNS.items())
    units = ",".join(f"{k}={v}" for k, v in UNITS.items())
    r = cli("validate", path, "--columns", cols, "--units", units, "--json")
    assert r.code == 0, r.err
    assert '"position_1"' in r.out and '"load_torque_2"' in r.out


def test_an_unindexed_truth_is_named_not_dropped(cli, tmp_path):
    """A rigid axis logged with ``true_tau_ext``: the estimate notes it is not compared
    and names the mapping; with the mapping, it is compared (NRMSE printed)."""
    path = tmp_path / "axis.csv"
    t = np.arange(N) * 1e-3
    write_table(path, {"time": t, "current": np.full(N, 0.05), "position": 0.5 * t * t,
                       "true_tau_ext": np.zeros(N)})
    plant = tmp_path / "axis.toml"
    plant.write_text("[actuator]\ninertia = 0.01\ntorque_constant = 0.1\n")
    r = cli("estimate", "--plant", plant, path, "--method", "kalman", "--out",
            tmp_path / "e.csv")
    assert r.code == 0, r.err
    assert "note: true_tau_ext not compared" in r.err and "true_tau_ext_0=true_tau_ext" in r.err
    r = cli("estimate", "--plant", plant, path, "--method", "kalman", "--columns",
            "true_tau_ext_0=true_tau_ext", "--out", tmp_path / "f.csv")
    assert r.code == 0 and "not compared" not in r.err
    assert "RMS error of tau_ext (the truth is zero)" in r.err
