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


def _tour() -> list[list[str]]:
    text = (REPO / "README.md").read_text()
    block = re.search(r"<!-- tour -->\n```\n(.*?)```", text, re.S)
    assert block, "the README has no <!-- tour --> block"
    return [shlex.split(line) for line in block.group(1).splitlines() if line.strip()]


def test_the_readme_tour_runs_as_written(cli, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    steps = _tour()
    assert [s[:2] for s in steps][-1] == ["flexsense", "estimate"]
    for words in steps:
        assert words[0] == "flexsense"
        r = cli(*words[1:])
        assert r.code == 0, (words, r.err)
    k = load_plant(tmp_path / "rig2.toml").chain.stiffness
    assert k == pytest.approx((1.2,) * 3, rel=1e-3)   # measured +0.02 %
    nrmse = float(re.search(r"NRMSE of tau_ext against the log's truth: ([0-9.]+)", r.err)[1])
    assert nrmse < 0.0015  # measured 0.0010
    est = np.genfromtxt(tmp_path / "est.csv", delimiter=",", names=True)
    assert np.isfinite(est["tau_ext"]).all()
