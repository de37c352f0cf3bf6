"""The current's sign by the innovations' likelihood (``pipeline.sign_likelihood``): where
a position loop holds an external torque, the rigid-body test cannot tell the current's
sign (the current is the load's answer); the whole model, tuned once as logged and once
reversed, can. The log is the sensor-fault table's (``benchmarks/bench_sensor_faults.py``):
Table I in a position loop at 5 rad/s holding 0.05 N·m sin(2t) on its last mass."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from flexsense import EstimateOptions, estimate_log
from flexsense.ident.diagnostics import Check
from flexsense.pipeline.sensor_faults import with_likelihood
from flexsense.pipeline.sign_likelihood import SIGN_Z, SignEvidence, sign_evidence

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import bench_sensor_faults as faults  # noqa: E402


@pytest.fixture(scope="module")
def loop_log():
    return faults._chain_log()


def _sign_of(log, method="smoother"):
    est = estimate_log(faults.CHAIN, log, EstimateOptions(method))
    said = [w for w in est.summary.get("warnings", []) if w.code == "current_sign"]
    return est.summary["current_sign_likelihood"], said, est.summary.get("skipped_checks", {})


def test_the_loop_log_as_logged_is_told_right_where_the_rigid_body_cannot(loop_log):
    """The rigid-body gain is 0.01 ± 0.08 (skipped); the likelihood says the current as
    logged, z 8.90 (smoother) and 6.60 (causal filter), so the check is no longer skipped."""
    for method, z in (("smoother", 8.90), ("kalman", 6.60)):
        sign, said, skipped = _sign_of(loop_log, method)
        assert sign["z"] == pytest.approx(z, abs=1.0) and sign["reversed_rows"] is None
        assert said == [] and "current_sign" not in skipped


def test_a_reversed_current_on_the_loop_log_is_named(loop_log):
    """Reversed throughout: z −8.8, every block; the estimate (NRMSE 2.29) is warned."""
    sign, said, _ = _sign_of(faults._sign(slice(None))(loop_log))
    assert sign["z"] == pytest.approx(-8.8, abs=1.5)
    assert sign["reversed_rows"] == sign["compared"] == [200, 8184]
    assert len(said) == 1 and "on every block of rows 202 to 8185" in said[0].message


@pytest.mark.parametrize("part, rows", [(slice(3500, None), [3693, 8184]),
                                        (slice(0, 700), [200, 699])])
def test_a_current_reversed_on_a_stretch_names_its_rows(loop_log, part, rows):
    """From row 3500 on, and over the first 700 rows (of which the start's 200 are not
    compared): the stretch is found to a block (499 rows), the rest as logged (z 13.3 and
    10.6 there)."""
    sign, said, _ = _sign_of(faults._sign(part)(loop_log))
    assert sign["reversed_rows"] == rows
    assert sign["inside"] < -SIGN_Z and sign["outside"] > 10
    assert len(said) == 1 and "the current's sign flips within the log" in said[0].message


def _gain(means, rows=500, seed=0):
    """A per-sample gain of unit spread whose blocks of ``rows`` have the given means."""
    rng = np.random.default_rng(seed)
    return np.concatenate([m + rng.standard_normal(rows) for m in means])


def test_the_verdicts_against_known_block_means():
    right = sign_evidence(_gain([0.1] * 16), 200)
    assert right.z > SIGN_Z and right.reversed_rows is None and right.compared == (200, 8200)
    whole = sign_evidence(_gain([-0.1] * 16), 200)
    assert whole.z < -SIGN_Z and whole.reversed_rows == (200, 8200)
    stretch = sign_evidence(_gain([0.2] * 10 + [-0.6] * 4 + [0.2] * 2), 0)
    assert stretch.reversed_rows == (5000, 7000) and stretch.outside > SIGN_Z
    # two reversed blocks apart, or a rest that is not clearly right: a wrong plant's look
    apart = sign_evidence(_gain([0.2] * 4 + [-0.6] + [0.2] * 5 + [-0.6] + [0.2] * 5), 0)
    weak = sign_evidence(_gain([0.0] * 12 + [-0.6] * 2 + [0.0] * 2), 0)
    assert apart.reversed_rows is None and weak.reversed_rows is None
    assert sign_evidence(_gain([0.1] * 16, rows=200), 0) is None  # blocks too short


def test_the_rigid_test_and_the_likelihood_join():
    rigid_ok = Check("current_sign", "ok", 1.0, 0.0)
    rigid_warned = Check("current_sign", "warning", -1.0, 0.0, "reversed")
    rigid_skipped = Check("current_sign", "skipped", 0.01, 0.0, "too little")
    told, unsure = (SignEvidence(z, None, np.nan, np.nan, (0, 8000)) for z in (9.0, 1.0))
    assert with_likelihood(rigid_ok, None) is rigid_ok
    assert with_likelihood(rigid_warned, told) is rigid_warned
    assert with_likelihood(rigid_skipped, told).status == "ok"
    joined = with_likelihood(rigid_skipped, unsure)
    assert joined.status == "skipped" and "cannot tell either (z 1.0" in joined.message
