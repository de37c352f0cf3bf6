"""Logs and plant files: round trips, column/unit maps, and tolerated formats."""

import math
import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from flexsense import Actuator, Chain, ObserverGains, Plant, preset, simulate
from flexsense.errors import DataError
from flexsense.io import Log, log_from_simulation, plant_to_toml, read_log, read_plant, write_log, write_plant
from flexsense.plant import Measurement


def small_log(n=200, fs=1000.0):
    t = np.arange(n) / fs
    return t, np.sin(3 * t), np.cos(2 * t)


def write_csv(path, header, rows, newline="\n", bom=False):
    text = newline.join([header] + [",".join(repr(float(v)) for v in r) for r in rows]) + newline
    path.write_bytes((b"\xef\xbb\xbf" if bom else b"") + text.encode())
    return path


def test_log_round_trip_is_bit_exact(tmp_path):
    res = simulate(preset("table1"), np.random.default_rng(0).normal(0, .2, 300), 1000.0, seed=2)
    log = log_from_simulation(res)
    write_log(tmp_path / "a.csv", log)
    back = read_log(tmp_path / "a.csv", truth=True)
    np.testing.assert_array_equal(back.time, log.time)
    np.testing.assert_array_equal(back.current, log.current)
    np.testing.assert_array_equal(back.position, log.position)
    for k, v in log.truth.items():
        np.testing.assert_array_equal(back.truth[k], v)
    assert back.fs == pytest.approx(1000.0, rel=1e-12)
    assert back.velocity is None


def test_columns_and_units_are_mapped_to_si(tmp_path):
    t, i, q = small_log()
    rows = np.column_stack([q * 180 / math.pi, t * 1e3, i * 1e3, np.zeros_like(t)])
    path = write_csv(tmp_path / "b.csv", "qm,t_ms,i_mA,extra", rows)
    log = read_log(path, columns={"time": "t_ms", "current": "i_mA", "position": "qm"},
                   units={"time": "ms", "current": "mA", "position": "deg"})
    np.testing.assert_allclose(log.time, t, rtol=1e-15, atol=1e-18)
    np.testing.assert_allclose(log.current, i, rtol=1e-15)
    np.testing.assert_allclose(log.position, q, rtol=1e-15)


@pytest.mark.parametrize("newline,bom", [("\r\n", False), ("\n", True), ("\r\n", True)])
def test_windows_line_endings_and_bom_work(tmp_path, newline, bom):
    t, i, q = small_log()
    path = write_csv(tmp_path / "c.csv", "time,current,position,velocity",
                     np.column_stack([t, i, q, 2 * q]), newline, bom)
    log = read_log(path)
    np.testing.assert_array_equal(log.current, i)
    np.testing.assert_array_equal(log.velocity, 2 * q)


def test_columns_in_any_order_and_unknown_columns_work(tmp_path):
    t, i, q = small_log()
    path = tmp_path / "d.csv"
    path.write_text("note,position,current,time\n" + "".join(
        f"hello,{float(a)!r},{float(b)!r},{float(c)!r}\n" for a, b, c in zip(q, i, t)))
    log = read_log(path)  # the unknown text column is ignored, not parsed
    np.testing.assert_array_equal(log.position, q)
    np.testing.assert_array_equal(log.time, t)


def test_toml_round_trip_of_presets(tmp_path):
    for name in ("table1", "table1-actuator", "five-mass"):
        p = preset(name)
        write_plant(tmp_path / f"{name}.toml", p)
        assert read_plant(tmp_path / f"{name}.toml") == p


positive = st.floats(min_value=1e-9, max_value=1e6, allow_nan=False, allow_infinity=False)
nonneg = st.one_of(st.just(0.0), positive)


@st.composite
def plants(draw):
    act = Actuator(draw(positive), draw(positive), draw(nonneg), draw(nonneg),
                   draw(st.floats(-1e3, 1e3, allow_nan=False)))
    if draw(st.booleans()):
        return Plant(act, None, ObserverGains(draw(positive), draw(positive)))
    n = draw(st.integers(1, 6))
    j = tuple(draw(positive) for _ in range(n))
    k = draw(st.one_of(positive, st.tuples(*[positive] * n)))
    c = draw(st.one_of(nonneg, st.tuples(*[nonneg] * n)))
    return Plant(act, Chain(j, k, c), ObserverGains(draw(positive), draw(positive)))


@settings(max_examples=60, deadline=None)
@given(plants())
def test_toml_round_trip_is_exact(tmp_path_factory, plant):
    path = tmp_path_factory.mktemp("toml") / "p.toml"
    write_plant(path, plant)
    assert read_plant(path) == plant
    assert plant_to_toml(read_plant(path)) == plant_to_toml(plant)


def test_exact_measurement_logs_true_signals():
    res = simulate(preset("two-mass"), np.full(200, 0.1), 1000.0, measurement=Measurement.exact())
    log = log_from_simulation(res)
    np.testing.assert_array_equal(log.current, res.true_current)
    np.testing.assert_array_equal(log.position, res.theta[:, 0])


@pytest.mark.parametrize("change, want", [
    ("nan", "row 3, column 'current': expected a finite number, found nan"),
    ("decreasing", "row 4, column 'time': time not increasing"),
    ("jitter", "row 51, column 'time': sampling jitter 29.8 %"),
    ("complex", "current: expected real numbers, found complex values"),
])
def test_a_log_in_memory_is_refused_as_the_file_reader_refuses_it(change, want):
    """``fs.Log`` took NaN, decreasing or 30 % jittered time and complex currents (J came
    back 75x off from one); the same checks as the reader's, rows by sample index."""
    n = 200
    t, i, x = np.arange(n) / 1e3, np.zeros(n), np.zeros(n)
    if change == "nan":
        i[3] = np.nan
    elif change == "decreasing":
        t[4] = t[2]
    elif change == "jitter":
        t[51:] += 0.3e-3
    else:
        i = i + 1j
    with pytest.raises(DataError, match=re.escape(want)):
        Log(t, i, x)
