"""``plant_agreement`` in a position loop: the bins where the current is the loop's answer
to a torque it holds are no plant's response (:func:`flexsense.ident.agreement.loop_answered`)
and are left out of an estimate's check, while a wrong plant on a loop log the excitation
drives is still named."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import scipy.io
from conftest import EMPS

from flexsense import (
    Actuator,
    EstimateOptions,
    Plant,
    PositionLoop,
    TorqueProfile,
    estimate_log,
    log_from_simulation,
    multisine,
    preset,
    simulate,
)
from flexsense.ident.agreement import LOOP_LEAD, loop_answered
from flexsense.ident.frf import FrequencyResponse, model_response
from flexsense.io import Log
from flexsense.pipeline.plausibility import SKIPPED_LOOP
from flexsense.plant import interaction_run

FS = 1000.0


def _response(h: np.ndarray, w: np.ndarray) -> FrequencyResponse:
    """A measured response of ``h`` with a coherence of 1 over 15 averages."""
    ones = np.ones(w.size)
    return FrequencyResponse(w, h, ones, ones.astype(bool), 15, 512, "H1")


@pytest.mark.parametrize("name", ["table1", "five-mass"])
def test_a_plant_s_response_is_never_a_loop_s_and_a_pd_loop_s_answer_is(name):
    """Closed forms: the held Table I and five-mass responses (every bin to Nyquist at
    1 kHz) are passive, so no bin is marked; a PD loop's −1/C lies above the real axis by
    atan(k_d ω / k_p), so every bin where that exceeds asin(LOOP_LEAD) is marked and none
    below."""
    plant, dt = preset(name), 1.0 / FS
    w = np.linspace(0.5, math.pi * FS * 0.99, 3000)
    assert not loop_answered(_response(model_response(plant, w, dt=dt), w), dt, True).any()
    kp, kd = 2.0, 0.4
    marked = loop_answered(_response(-1.0 / (kp + 1j * kd * w), w), dt, False)
    np.testing.assert_array_equal(marked, np.arctan(kd * w / kp) > math.asin(LOOP_LEAD))


def _estimate(plant, log):
    return estimate_log(plant, log, EstimateOptions("smoother")).summary


@pytest.mark.parametrize("frequency", [1.0, 5.0])
def test_a_loop_that_only_holds_an_external_torque_does_not_check_the_plant(frequency):
    """The paper's Fig. 4 log (a position loop holds Table I while a sine acts on its last
    mass; nothing else excites the motor) with the true plant: the estimate is right
    (NRMSE 0.0010, 0.0023), and the log's current-to-position response is the loop's
    (which read 42–74 % off the plant before those bins were left out). At 5 rad/s its
    4 excited, coherent bins are all the loop's: the check is skipped, naming the loop;
    at 1 rad/s too few bins are coherent. A plant with 3x the chain's inertias is skipped
    alike: no plant can be checked on this log."""
    plant = preset("table1")
    log = log_from_simulation(interaction_run(plant, frequency, n_samples=20000))
    heavy = dataclasses.replace(plant, chain=dataclasses.replace(
        plant.chain, inertias=tuple(3 * j for j in plant.chain.inertias)))
    for candidate in (plant, heavy):
        summary = _estimate(candidate, log)
        assert summary["plant_agreement"] is None
        assert not any(w.code == "plant_agreement" for w in summary.get("warnings", []))
        why = summary["skipped_checks"]["plant_agreement"]
        if frequency == 5.0:
            assert why == SKIPPED_LOOP.format(n=4)
        else:
            assert why.startswith("fewer than 3 excited bins")
    assert _estimate(plant, log)["nrmse"]["tau_ext"] < {1.0: 0.0015, 5.0: 0.003}[frequency]


def _loop_log(amplitude: float, torque: float):
    plant = preset("table1")
    run = simulate(plant, multisine(20.0, FS, amplitude, (1.0, 30.0)), FS, seed=3,
                   external=[TorqueProfile(3, "sine", torque, 5.0)] if torque else None,
                   loop=PositionLoop.for_plant(plant, velocity_bias=5.0))
    return plant, log_from_simulation(run)


def test_a_loop_holding_a_torque_beside_its_excitation_is_not_a_false_alarm():
    """Table I held at 5 rad/s with a 0.05 A multisine and 0.05 N·m sin(5t) on its last
    mass, the true plant: every excited, coherent bin is the loop's answer (4, where the
    check read 40 % off before), so the check is skipped and names the loop."""
    plant, log = _loop_log(0.05, 0.05)
    summary = _estimate(plant, log)
    assert summary["plant_agreement"] is None
    assert summary["plant_agreement_bins"] == {"compared": 0, "loop": 4}
    assert summary["skipped_checks"]["plant_agreement"].startswith("the log's response in its 4")


@pytest.mark.parametrize(("scale", "expected"), [(1.0, 0.001), (2.0, 0.500), (0.5, 1.001)])
def test_a_wrong_plant_on_a_loop_log_its_excitation_drives_is_still_named(scale, expected):
    """Table I held at 5 rad/s with a 0.1 A multisine and no external torque: the 5
    compared bins are passive (none left out), so the true plant reads 0.1 % and a torque
    constant 2x or 0.5x reads 50 % and 100 % off, a warning."""
    plant, log = _loop_log(0.1, 0.0)
    wrong = dataclasses.replace(plant, actuator=dataclasses.replace(
        plant.actuator, torque_constant=scale * plant.actuator.torque_constant))
    summary = _estimate(wrong, log)
    assert summary["plant_agreement_bins"] == {"compared": 5, "loop": 0}
    assert summary["plant_agreement"] == pytest.approx(expected, abs=0.01)
    warned = any(w.code == "plant_agreement" for w in summary.get("warnings", []))
    assert warned == (scale != 1.0)


@pytest.mark.skipif(not (EMPS / "DATA_EMPS_PULSES.mat").exists(),
                    reason=f"EMPS data not found at {EMPS} (the shared data folder is absent)")
def test_the_real_axis_holding_its_pulses_leaves_the_loop_s_bins_out():
    """EMPS, a real position loop: on the run without pulses no bin is the loop's and the
    published axis reads 0.8 %; while the loop holds the 175.75 N pulses, 18 of the 31
    coherent bins are its answer and the other 13 read 2.6 % (3.8 % with them in)."""
    plain, pulses = (scipy.io.loadmat(EMPS / f"{name}.mat") for name in ("DATA_EMPS",
                                                                        "DATA_EMPS_PULSES"))
    figures = {}
    for name, d in (("plain", plain), ("pulses", pulses)):
        t, qm, vir = (d[k].ravel() for k in ("t", "qm", "vir"))
        gtau = float(d["gtau"].ravel()[0])
        current = vir - d["pulses_N"].ravel() if "pulses_N" in d else vir
        plant = Plant(Actuator(95.0265, gtau, 203.957, 20.3515, offset=-3.16994))
        figures[name] = _estimate(plant, Log(t, current, qm, current_timing="sampled"))
    assert figures["plain"]["plant_agreement_bins"] == {"compared": 65, "loop": 0}
    assert figures["plain"]["plant_agreement"] == pytest.approx(0.0078, abs=0.002)
    assert figures["pulses"]["plant_agreement_bins"] == {"compared": 13, "loop": 18}
    assert figures["pulses"]["plant_agreement"] == pytest.approx(0.0256, abs=0.005)
