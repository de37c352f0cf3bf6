"""The malformed-input corpus in tests/data/bad: each file works or gives exit 3 with one
line naming the file and what was wrong; no traceback, no output file."""

import json
import tomllib
from pathlib import Path

import pytest

BAD = Path(__file__).parent / "data" / "bad"
EXPECTED = tomllib.loads((BAD / "expected.toml").read_text())


def _one_line_error(r, path, want):
    """Exit 3 and one line on stderr naming the file and what was wrong, no traceback."""
    assert r.code == 3, (r.code, r.err)
    lines = r.err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in r.err
    assert str(path) in lines[0] and want in lines[0], lines[0]


@pytest.mark.parametrize("name", sorted(EXPECTED["logs"]))
def test_log_corpus(cli, name):
    path = BAD / name
    r = cli("validate", path)
    want = EXPECTED["logs"][name]
    if want == "ok":
        assert r.code == 0, r.err
        return
    _one_line_error(r, path, want)


@pytest.mark.parametrize("name", sorted(EXPECTED["plants"]))
def test_plant_corpus(cli, tmp_path, name):
    path = BAD / name
    out = tmp_path / "log.csv"
    r = cli("simulate", "--plant", path, "--signal", "multisine", "--duration", "0.5",
            "--fs", "1000", "--out", out)
    want = EXPECTED["plants"][name]
    if want == "ok":
        assert r.code == 0, r.err
        assert out.exists()
        return
    _one_line_error(r, path, want)
    assert list(tmp_path.iterdir()) == []


def test_corpus_is_large_enough():
    assert len(EXPECTED["logs"]) + len(EXPECTED["plants"]) >= 25


@pytest.mark.parametrize("name", sorted(EXPECTED["plants"]))
def test_plant_corpus_through_validate(cli, name):
    path = BAD / name
    r = cli("validate", path)
    want = EXPECTED["plants"][name]
    if want == "ok":
        assert r.code == 0 and "ok (plant)" in r.out, r.err
        return
    _one_line_error(r, path, want)


def test_validate_a_preset_reports_its_resonances(cli):
    """Table I's free and clamped resonances as README states them (45.6, 82.1, 244.6 and
    20.4, 58.4, 86.2 rad/s), from the JSON of ``validate table1``."""
    r = cli("validate", "table1", "--json")
    doc = json.loads(r.out)
    assert r.code == 0 and doc["kind_of_file"] == "plant" and doc["chain"]["uniform"]
    assert doc["resonances"]["free"] == pytest.approx([45.6, 82.1, 244.6], abs=0.06)
    assert doc["resonances"]["clamped"] == pytest.approx([20.4, 58.4, 86.2], abs=0.06)
