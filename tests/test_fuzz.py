"""Hypothesis fuzzing of the file readers: any input ends in a result or a DataError /
ConfigError, never in another exception."""

import math

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from flexsense import ConfigError, DataError, Plant
from flexsense.io import Log, read_log, read_plant

FUZZ = settings(max_examples=150, deadline=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture])

cell = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.integers(-10**6, 10**6).map(str),
    st.text(alphabet="0123456789.eE+-naif ;\t\"'x", max_size=8),
)
names = st.sampled_from(["time", "current", "position", "velocity", "true_x", "extra", ""])


@st.composite
def csv_text(draw):
    header = draw(st.lists(names, min_size=0, max_size=6))
    n_rows = draw(st.integers(0, 130))
    width = max(1, len(header))
    rows = []
    for k in range(n_rows):
        if draw(st.booleans()):  # mostly well-formed rows with a regular time column
            rows.append(",".join([repr(k * 1e-3)] + [repr(draw(st.floats(-1e3, 1e3)))
                                                    for _ in range(width - 1)]))
        else:
            rows.append(",".join(draw(st.lists(cell, min_size=0, max_size=width + 1))))
    sep = draw(st.sampled_from(["\n", "\r\n"]))
    return (",".join(header) + sep + sep.join(rows) + draw(st.sampled_from(["", sep])))


@FUZZ
@given(csv_text())
def test_csv_reader_never_crashes_on_text(tmp_path_factory, text):
    path = tmp_path_factory.mktemp("fuzz") / "log.csv"
    path.write_text(text, encoding="utf-8")
    try:
        log = read_log(path, truth=True)
    except DataError:
        return
    assert isinstance(log, Log)
    assert log.n_samples >= 100 and np.all(np.isfinite(log.time)) and np.all(np.diff(log.time) > 0)


@FUZZ
@given(st.binary(max_size=400))
def test_csv_reader_never_crashes_on_bytes(tmp_path_factory, data):
    path = tmp_path_factory.mktemp("fuzz") / "log.csv"
    path.write_bytes(data)
    try:
        read_log(path)
    except DataError:
        pass


toml_value = st.one_of(st.floats(allow_nan=True, allow_infinity=True).map(
    lambda v: "nan" if math.isnan(v) else ("inf" if v == math.inf else ("-inf" if v == -math.inf else repr(v)))),
    st.integers(-5, 5).map(str), st.just('"x"'), st.just("true"), st.just("[1.0, 2.0]"),
    st.just("[]"), st.just("{a = 1}"), st.text(max_size=5))
toml_key = st.sampled_from(["inertia", "torque_constant", "viscous_friction", "coulomb_friction",
                            "offset", "inertias", "stiffness", "damping", "g_dist", "g_ref", "typo"])


@st.composite
def toml_text(draw):
    lines = []
    for table in draw(st.lists(st.sampled_from(["actuator", "chain", "observer", "chian"]),
                               max_size=4)):
        lines.append(f"[{table}]")
        for _ in range(draw(st.integers(0, 5))):
            lines.append(f"{draw(toml_key)} = {draw(toml_value)}")
    return "\n".join(lines) + "\n"


@FUZZ
@given(st.one_of(toml_text(), st.text(max_size=200)))
def test_plant_loader_never_crashes(tmp_path_factory, text):
    path = tmp_path_factory.mktemp("fuzz") / "p.toml"
    path.write_text(text, encoding="utf-8")
    try:
        plant = read_plant(path)
    except ConfigError:
        return
    assert isinstance(plant, Plant)
