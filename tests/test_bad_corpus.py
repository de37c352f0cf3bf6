"""The malformed-input corpus in tests/data/bad: each file works or gives exit 3 with one
line naming the file and what was wrong; no traceback, no output file."""

import tomllib
from pathlib import Path

import pytest

BAD = Path(__file__).parent / "data" / "bad"
EXPECTED = tomllib.loads((BAD / "expected.toml").read_text())


@pytest.mark.parametrize("name", sorted(EXPECTED["logs"]))
def test_log_corpus(cli, name):
    path = BAD / name
    r = cli("validate", path)
    want = EXPECTED["logs"][name]
    if want == "ok":
        assert r.code == 0, r.err
        return
    assert r.code == 3, (r.code, r.err)
    lines = r.err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in r.err
    assert str(path) in lines[0] and want in lines[0], lines[0]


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
    assert r.code == 3, (r.code, r.err)
    lines = r.err.strip().splitlines()
    assert len(lines) == 1 and str(path) in lines[0] and want in lines[0], lines[0]
    assert list(tmp_path.iterdir()) == []


def test_corpus_is_large_enough():
    assert len(EXPECTED["logs"]) + len(EXPECTED["plants"]) >= 25
