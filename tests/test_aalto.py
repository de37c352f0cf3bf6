"""The real thruster bench of ../shared/data/aalto (issue 14): the plant of
``examples/aalto_bench.py`` against the README's facts, the soft shaft by the output-error
fit against the upper transducer's own regression, and the estimators' refusal of a chain
they cannot yet hold. Skips without the data."""

from __future__ import annotations

import json
import math
import sys

import numpy as np
import pytest
from conftest import REPO, SHARED

from flexsense import IdentifyOptions, read_log
from flexsense.io import load_plant
from flexsense.io.merge import JoinSpec
from flexsense.pipeline import identify_log

AALTO = SHARED / "data" / "aalto"
pytestmark = pytest.mark.skipif(not (AALTO / "TestBenchData.m").exists(),
                                reason=f"the Aalto bench data is not in {AALTO}")


@pytest.fixture(scope="module")
def bench(tmp_path_factory):
    sys.path.insert(0, str(REPO / "examples"))
    try:
        from aalto_bench import write_bench
    finally:
        sys.path.pop(0)
    out = tmp_path_factory.mktemp("aalto")
    write_bench(out, AALTO)
    return out


def _run(bench, r):
    return read_log(bench / f"sensors{r}.csv", join=JoinSpec(str(bench / f"motor{r}.csv")))


def test_the_plant_and_the_logs_agree_with_the_bench_s_facts(bench):
    """README: the soft shaft 30.13 N·m/rad nominal, gear ratios 3.000 and 4.000 seen in the
    encoders' speeds (337.98, 112.66, 28.16 rad/s)."""
    plant = load_plant(bench / "bench.toml")
    assert plant.chain.stiffness[2] == pytest.approx(30.13, abs=0.01)
    assert plant.chain.gear_ratios == (1.0, 1.0, 1.0, 1.0, 3.0, 1.0, 4.0)
    log = _run(bench, 1)
    assert not log.has_motor_encoder and log.input == "torque"
    speed = {nm: np.mean(np.diff(log.sensors[nm])) / log.dt
             for nm in ("position_2", "position_3", "position_5", "position_7")}
    assert speed["position_2"] == pytest.approx(337.98, abs=0.01)
    # each encoder in its own mass's units: the gears' ratios between them
    assert speed["position_3"] / speed["position_5"] == pytest.approx(3.0, abs=1e-4)
    assert speed["position_3"] / speed["position_7"] == pytest.approx(12.0, abs=1e-3)


def test_the_soft_shaft_by_the_model_fit_against_the_transducer(bench):
    """4 s of run 1, the two sensors next to the soft shaft: measured k = 33.83 N·m/rad,
    the transducer's affine regression on the same samples 34.26 (−1.3 %; the whole-run figures of
    the benchmark: 34.6 against 33.4–35.0)."""
    plant = load_plant(bench / "bench.toml")
    log = _run(bench, 1)[0:4000]
    got = identify_log(plant, log, IdentifyOptions(
        "chain", method="model", free=("stiffness_3", "damping_3"),
        outputs=("position_3", "shaft_torque_4")))
    twist = log.sensors["position_2"] - log.sensors["position_3"]
    torque = log.sensors["shaft_torque_4"]
    regression = np.linalg.lstsq(np.column_stack([twist, np.ones_like(twist)]), torque,
                                 rcond=None)[0][0]
    k = got.parameters["stiffness"][2]
    assert k == pytest.approx(regression, rel=0.04)
    assert got.parameters["stiffness"][3] == plant.chain.stiffness[3]  # not free: as given
    assert any("anchored at the encoder of mass 2" in n for n in got.notes)


def test_the_estimators_refuse_the_stiff_unlumped_bench(bench, cli, tmp_path):
    """Springs of 5–44 kN·m/rad between masses of 1e-4 kg·m² (modes up to 1.9e4 rad/s at
    1 kHz): the steady-state design sits at the edge of rounding. With the 2π/16384 rad
    the estimator assumed before it read the log's quantum, the smoother's gain has a
    spectral radius of 2.0: refused (exit 3, nothing written) instead of returning NaN.
    With the log's own quantum (20,000 counts, 3.14e-4 rad) the design passes its checks
    and its estimate of shaft 4 follows the transducer: correlation 0.79, NRMSE 0.175 — on
    the machine that measured it; on another (AMD EPYC, the same code and packages) the
    filter's covariance there has a condition number of 2.0e17 and the design is refused
    by name (exit 3, one line, nothing written). At the edge of rounding either is right;
    a NaN or an estimate that does not follow the transducer is not."""
    out = tmp_path / "e.csv"
    r = cli("estimate", "--plant", bench / "bench.toml", bench / "sensors1.csv", "--join",
            bench / "motor1.csv", "--method", "smoother", "--encoder-resolution",
            repr(2 * math.pi / 16384), "--out", out)
    assert r.code == 3 and "lump the masses whose springs' modes lie above the Nyquist" in r.err
    assert len(r.err.strip().splitlines()) == 1 and not out.exists()
    r = cli("estimate", "--plant", bench / "bench.toml", bench / "sensors1.csv", "--join",
            bench / "motor1.csv", "--method", "smoother", "--out", out, "--json")
    if r.code == 3:  # refused at the edge of rounding (docstring)
        assert "numerically singular" in r.err and "lump the masses" in r.err
        assert len(r.err.strip().splitlines()) == 1 and not out.exists()
        return
    assert r.code == 0, r.err
    doc = json.loads(r.out)
    assert doc["encoder_quantum"]["value"] == pytest.approx(2 * math.pi / 20000, rel=1e-6)
    assert doc["sensors"]["shaft_torque_4"]["correlation"] > 0.7