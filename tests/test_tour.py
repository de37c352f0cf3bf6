"""The README's tour, run as written: every command exits 0, the chain comes out within
0.1 % of the simulated rig's stiffness and the estimate follows the true external torque."""

from __future__ import annotations

import re
import shlex

import numpy as np
import pytest
from conftest import REPO

from flexsense.io import load_plant

pytestmark = pytest.mark.slow


def _tour(name: str = "tour") -> list[list[str]]:
    text = (REPO / "README.md").read_text()
    block = re.search(rf"<!-- {name} -->\n```\n(.*?)```", text, re.S)
    assert block, f"the README has no <!-- {name} --> block"
    return [shlex.split(line) for line in block.group(1).splitlines() if line.strip()]


def _run(cli, steps: list[list[str]]):
    assert [s[:2] for s in steps][-1] == ["flexsense", "estimate"]
    for words in steps:
        assert words[0] == "flexsense"
        r = cli(*words[1:])
        assert r.code == 0, (words, r.err)
    return r


def test_the_readme_tour_runs_as_written(cli, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    r = _run(cli, _tour())
    k = load_plant(tmp_path / "rig2.toml").chain.stiffness
    assert k == pytest.approx((1.2,) * 3, rel=1e-3)   # measured +0.02 %
    nrmse = float(re.search(r"NRMSE of tau_ext against the log's truth: ([0-9.]+)", r.err)[1])
    assert nrmse < 0.0015  # measured 0.0010
    est = np.genfromtxt(tmp_path / "est.csv", delimiter=",", names=True)
    assert np.isfinite(est["tau_ext"]).all()


def test_the_readme_tour_without_a_plant_file_runs_as_written(cli, tmp_path, monkeypatch):
    """The chain's structure from ``flexsense init``: four masses, every spring of the
    refined chain within 0.7 % of the rig's (measured +0.12, +0.51, −0.09 %: the inertias
    init read off the response are kept, 0.1–0.3 % off) and the estimate as close as with
    the rig's plant file (NRMSE 0.0010)."""
    monkeypatch.chdir(tmp_path)
    r = _run(cli, _tour("tour-init"))
    chain = load_plant(tmp_path / "rig.toml").chain
    assert chain.n == 3 and chain.stiffness == pytest.approx((1.2,) * 3, rel=7e-3)
    nrmse = float(re.search(r"NRMSE of tau_ext against the log's truth: ([0-9.]+)", r.err)[1])
    assert nrmse < 0.0015
