"""Every bad-input case of the foundation issue through the CLI: exit 3, one line that
names the file and the row/field, what was expected and what was found; no traceback and
no output file."""

import numpy as np
import pytest

GOOD_HEADER = "time,current,position"


def rows(n=200, fs=1000.0):
    t = np.arange(n) / fs
    return [f"{float(a)!r},{float(b)!r},{float(c)!r}" for a, b, c in zip(t, np.sin(t), np.cos(t))]


def csv(path, lines):
    path.write_text("\n".join(lines) + "\n")
    return path


def log_cases(tmp):
    good = rows()
    jitter = rows()
    jitter[150] = f"{0.15002!r},0.0,0.0"  # one interval 2 % long, the next 2 % short
    return {
        "missing file": (tmp / "absent.csv", ["no such file"]),
        "empty file": (csv(tmp / "empty.csv", [""]), ["empty file"]),
        "header only": (csv(tmp / "hdr.csv", [GOOD_HEADER]), ["header only"]),
        "missing column": (csv(tmp / "mc.csv", ["time,current"] + [r.rsplit(",", 1)[0] for r in good]),
                           ["missing required column 'position'"]),
        "duplicate column": (csv(tmp / "dup.csv", ["time,current,position,current"] +
                                 [r + ",1.0" for r in good]), ["duplicate column 'current'"]),
        "non-numeric cell": (csv(tmp / "nn.csv", [GOOD_HEADER] + good[:9] + ["0.009,abc,1.0"] + good[10:]),
                             ["row 11", "'current'", "expected a number", "'abc'"]),
        "nan": (csv(tmp / "nan.csv", [GOOD_HEADER] + good[:4] + ["0.004,nan,1.0"] + good[5:]),
                ["row 6", "'current'", "finite", "'nan'"]),
        "inf": (csv(tmp / "inf.csv", [GOOD_HEADER] + good[:4] + ["0.004,1.0,inf"] + good[5:]),
                ["row 6", "'position'", "finite", "'inf'"]),
        "time decreasing": (csv(tmp / "dec.csv", [GOOD_HEADER] + good[:50] + ["0.0001,0,0"] + good[51:]),
                            ["row 52", "'time'", "not increasing"]),
        "duplicated stamp": (csv(tmp / "dts.csv", [GOOD_HEADER] + good[:50] + ["0.049,0,0"] + good[51:]),
                             ["row 52", "'time'", "duplicated time stamp"]),
        "jitter": (csv(tmp / "jit.csv", [GOOD_HEADER] + jitter), ["jitter", "row 152", "2 %", "at most 1 %"]),
        "too short": (csv(tmp / "short.csv", [GOOD_HEADER] + good[:99]),
                      ["at least 100 samples", "found 99"]),
        "ragged row": (csv(tmp / "rag.csv", [GOOD_HEADER] + good[:20] + ["0.02,1.0"]),
                       ["row 22", "expected 3 fields, found 2"]),
        "semicolons": (csv(tmp / "semi.csv", ["time;current;position", "0;0;0"]), ["';'"]),
        "binary": (tmp / "bin.csv", ["expected UTF-8 text"]),
        "ends mid-row": (tmp / "trunc.csv", ["row 201 (the last)", "expected 4 fields, found 3",
                                             "ends mid-row"]),
    }


@pytest.fixture
def bad_logs(tmp_path):
    cases = log_cases(tmp_path)
    (tmp_path / "bin.csv").write_bytes(b"\x89PNG\r\n\x1a\n\x00\xff\xfe" * 20)
    body = [r + ",7.0" for r in rows()]
    (tmp_path / "trunc.csv").write_text("\n".join([GOOD_HEADER + ",extra"] + body)[:-4])
    return cases


LOG_CASES = ("missing file", "empty file", "header only", "missing column", "duplicate column",
             "non-numeric cell", "nan", "inf", "time decreasing", "duplicated stamp", "jitter",
             "too short", "ragged row", "semicolons", "binary", "ends mid-row")


@pytest.mark.parametrize("case", LOG_CASES)
def test_bad_log_validate(cli, bad_logs, case):
    path, needles = bad_logs[case]
    r = cli("validate", path)
    assert r.code == 3, r.err
    lines = r.err.strip().splitlines()
    assert len(lines) == 1, r.err
    assert str(path) in lines[0]
    for needle in needles:
        assert needle in lines[0], (needle, lines[0])
    assert "Traceback" not in r.err


def test_jitter_row_is_the_worst_one(cli, tmp_path):
    lines = rows()
    lines[80] = f"{0.0803!r},0.0,0.0"   # 30 % early: the worst
    lines[150] = f"{0.1502!r},0.0,0.0"  # 20 % late
    r = cli("validate", csv(tmp_path / "j.csv", [GOOD_HEADER] + lines))
    assert r.code == 3 and "row 82" in r.err and "30" in r.err


def test_unknown_unit(cli, tmp_path):
    path = csv(tmp_path / "ok.csv", [GOOD_HEADER] + rows())
    r = cli("validate", path, "--units", "position=furlong")
    assert r.code == 3
    assert "unknown unit 'furlong'" in r.err and "deg" in r.err


def test_good_log_validates(cli, tmp_path):
    path = csv(tmp_path / "ok.csv", [GOOD_HEADER + ",true_tau_ext_1"] + [r + ",0.5" for r in rows()])
    r = cli("validate", path, "--json")
    assert r.code == 0, r.err
    import json
    doc = json.loads(r.out)
    assert doc["schema_version"] == 1
    assert doc["n_samples"] == 200
    assert doc["fs"] == pytest.approx(1000.0, rel=1e-9)
    assert doc["truth_columns"] == ["true_tau_ext_1"]


GOOD_TOML = """[actuator]
inertia = 2.09e-5
torque_constant = 0.0406
[chain]
inertias = [5.1529e-4, 5.1529e-4, 6.1927e-4]
stiffness = 1.2
damping = 0.004
"""


def plant_cases():
    return {
        "syntax": (GOOD_TOML.replace("stiffness = 1.2", "stiffness = = 1.2"),
                   ["TOML syntax error", "line 6"]),
        "unknown key": (GOOD_TOML.replace("damping =", "dampnig ="),
                        ["unknown key 'dampnig'", "did you mean 'damping'"]),
        "unknown table": (GOOD_TOML + "[chian]\n", ["unknown key 'chian'"]),
        "zero inertia": (GOOD_TOML.replace("inertia = 2.09e-5", "inertia = 0.0"),
                         ["actuator.inertia", "must be > 0", "0.0"]),
        "negative chain inertia": (GOOD_TOML.replace("[5.1529e-4, 5.1529e-4", "[5.1529e-4, -5.1529e-4"),
                                   ["chain.inertias[1]", "must be > 0"]),
        "negative damping": (GOOD_TOML.replace("damping = 0.004", "damping = -0.004"),
                             ["chain.damping", "must be >= 0", "-0.004"]),
        "list lengths": (GOOD_TOML.replace("stiffness = 1.2", "stiffness = [1.2, 1.2]"),
                         ["chain.stiffness", "list of 3", "list of 2"]),
        "missing key": (GOOD_TOML.replace("torque_constant = 0.0406\n", ""),
                        ["missing required key 'torque_constant'"]),
        "string value": (GOOD_TOML.replace("stiffness = 1.2", 'stiffness = "stiff"'),
                         ["chain.stiffness", "expected a number", "'stiff'"]),
    }


@pytest.mark.parametrize("case", list(plant_cases()))
def test_bad_plant_file_through_simulate(cli, tmp_path, case):
    text, needles = plant_cases()[case]
    plant = tmp_path / "p.toml"
    plant.write_text(text)
    out = tmp_path / "log.csv"
    r = cli("simulate", "--plant", plant, "--signal", "multisine", "--duration", "1",
            "--fs", "1000", "--out", out)
    assert r.code == 3, r.err
    lines = r.err.strip().splitlines()
    assert len(lines) == 1, r.err
    assert str(plant) in lines[0]
    for needle in needles:
        assert needle in lines[0], (needle, lines[0])
    assert not out.exists()
    assert list(tmp_path.iterdir()) == [plant]  # no partial or temporary file


def test_bad_options_are_one_line_usage_errors(cli, tmp_path):
    r = cli("simulate", "--plant", "table1", "--signal", "multisine", "--duration", "-1",
            "--fs", "1000", "--out", tmp_path / "x.csv")
    assert r.code == 2 and len(r.err.strip().splitlines()) == 1 and "duration" in r.err
    r = cli("simulate", "--plant", "table1", "--signal", "multisine", "--duration", "1",
            "--fs", "1000", "--ext-torque", "9:sine:0.1:2", "--out", tmp_path / "x.csv")
    assert r.code == 3 and "mass 9" in r.err and "3 chain mass" in r.err
    r = cli("simulate", "--plant", "nosuch", "--signal", "multisine", "--duration", "1",
            "--fs", "1000", "--out", tmp_path / "x.csv")
    assert r.code == 3 and "not a preset" in r.err and "table1" in r.err
    assert not (tmp_path / "x.csv").exists()


def test_output_folder_missing(cli, tmp_path):
    r = cli("simulate", "--plant", "table1", "--signal", "prbs", "--duration", "1",
            "--fs", "1000", "--out", tmp_path / "nodir" / "x.csv")
    assert r.code == 3 and "does not exist" in r.err
