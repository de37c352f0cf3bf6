"""The real thruster bench of ../shared/data/aalto (issue 14): the plant of
``examples/aalto_bench.py`` against the README's facts, the soft shaft by the output-error
fit against the upper transducer's own regression, the bench's full description lumped by
``flexsense lump`` and its estimate of the shaft torque against the transducer, and the
refusal of a design that rounding defeats. Skips without the data."""

from __future__ import annotations

import math
import sys

import numpy as np
import pytest
from conftest import REPO, SHARED

from flexsense import EstimateOptions, IdentifyOptions, estimate_log, read_log
from flexsense.cli.main import main
from flexsense.io import load_plant
from flexsense.io.merge import JoinSpec
from flexsense.pipeline import identify_log
from flexsense.plant import modes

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
    assert any(n.code == "anchor" and "anchored at the encoder of mass 2" in n.message
               for n in got.notes)


def test_a_design_the_rounding_defeats_is_refused_with_the_lump_command(bench, cli, tmp_path):
    """With the 2π/16384 rad the estimator assumed before it read the log's quantum, the
    hand-lumped bench's smoother gain has a spectral radius of 2.0: refused (exit 3,
    nothing written) instead of returning NaN, and the refusal is the command to run."""
    out = tmp_path / "e.csv"
    plant = bench / "bench.toml"
    r = cli("estimate", "--plant", plant, bench / "sensors1.csv", "--join",
            bench / "motor1.csv", "--method", "smoother", "--encoder-resolution",
            repr(2 * math.pi / 16384), "--out", out)
    assert r.code == 3 and "lump the masses whose springs' modes lie above the Nyquist" in r.err
    assert (f"run `flexsense lump {plant} --fs 1000 --keep load_torque_7,position_2,position_3,"
            f"position_5,position_6,position_7,shaft_torque_4 --out ") in r.err
    assert len(r.err.strip().splitlines()) == 1 and not out.exists()


#: The encoders the lumping keeps at 1 kHz: the second (past the soft shaft), the fourth
#: and the fifth (at the load); keeping the first or the third as well leaves a mode of
#: 3,286 or 7,298 rad/s between light hubs that must stay apart (above Nyquist, 3,142).
KEEP = "position_7,position_14,position_21,load_torque_21"


@pytest.fixture(scope="module")
def lumped(bench):
    out = bench / "auto.toml"
    assert main(["lump", str(bench / "bench_full.toml"), "--fs", "1000", "--keep", KEEP,
                 "--out", str(out)]) == 0
    return out


def test_flexsense_lumps_the_full_bench_keeping_its_low_modes(bench, lumped, cli, tmp_path):
    """The 21-mass description of TestBenchData.m to 4 masses at 1 kHz: the four modes
    below Nyquist kept within 3.4 % (143.4, 248.5, 410.9, 1891 rad/s → 144.1, 248.5,
    418.1, 1955); every encoder as well is refused by name (bench shafts 9–11 between the
    second and third encoders ring at 7,272 rad/s), nothing written."""
    plant = load_plant(lumped)
    assert plant.n_masses == 4 and plant.chain.gear_ratios == (1.0, 1.0, 3.0, 4.0)
    assert lumped.read_text().count("-> position_") == 3
    assert "position_7 -> position_2, position_14 -> position_3, position_21 -> position_4, " \
        "load_torque_21 -> load_torque_4" in lumped.read_text()
    got = modes(plant).omega
    assert got == pytest.approx([144.09, 248.46, 418.15, 1954.8], rel=1e-3)
    bad = tmp_path / "all.toml"
    r = cli("lump", bench / "bench_full.toml", "--fs", "1000", "--keep",
            "position_6,position_7,position_13,position_14,position_21", "--out", bad)
    assert r.code == 3 and "spring 9+10+11 rings at 7272.4 rad/s" in r.err
    assert len(r.err.strip().splitlines()) == 1 and not bad.exists()


def test_the_lumped_bench_estimates_the_shaft_torque_from_the_bench_s_own_file(bench, lumped):
    """Run 1, defaults, the plant flexsense lumped, read from the operators' own CSV
    (cumulative degrees, their column names) by --columns and --units, the drive's torque
    and the load from the example's motor file: the smoother's torque of lumped spring 2
    (the elastomer stage and the soft shaft in series) against the upper transducer,
    which sits 5.7e-5 kg·m² (bench masses 8–9) past the soft shaft, inside lumped mass 2.
    Measured NRMSE 0.146 (0.547 with the means removed), correlation 0.842; the
    hand-lumped bench gives 0.180 (0.649) on the same run, the unlumped one 0.168 (0.581)."""
    columns = {"position_2": "second encoder", "position_3": "fourth encoder",
               "position_4": "fifth encoder", "shaft_torque_2": "upper torque sensor",
               "load_torque_4": "load_torque_7"}
    units = {k: "deg" for k in ("position_2", "position_3", "position_4")}
    log = read_log(AALTO / "Ice_excitation1.csv", columns=columns, units=units,
                   join=JoinSpec(str(bench / "motor1.csv")))
    assert sorted(log.sensors) == ["load_torque_4", "position_2", "position_3", "position_4",
                                   "shaft_torque_2"]
    est = estimate_log(load_plant(lumped), log, EstimateOptions("smoother"))
    shaft = est.summary["sensors"]["shaft_torque_2"]
    assert shaft["nrmse"] == pytest.approx(0.146, abs=0.02)
    assert shaft["nrmse_varying"] == pytest.approx(0.547, abs=0.03)
    assert shaft["correlation"] == pytest.approx(0.842, abs=0.02)
    assert "warnings" not in est.summary
