"""Checks that measure what they say, on logs whose truth is known: the residual's
information from its spectrum, the sensor faults (a clipped or reversed current), the
frequency-response agreement that does not count the plant's own friction against it,
refusals whose advice the command accepts, and a seeded subset of the verdict corpus
(benchmarks/bench_verdicts.py, whose rig differs from flexsense's model as a bench does)."""

from __future__ import annotations

import dataclasses
import importlib
import json
import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import scipy.optimize
import scipy.signal

from flexsense import (
    EstimateOptions,
    Log,
    Measurement,
    PositionLoop,
    TorqueProfile,
    estimate_log,
    identify_actuator,
    identify_chain_model,
    log_from_simulation,
    multisine,
    preset,
    rigid_excitation,
    simulate,
    write_log,
    write_plant,
)
from flexsense.ident.agreement import agreement
from flexsense.ident.anchored import Family
from flexsense.ident.diagnostics import Check, effective_samples, reversal_check
from flexsense.ident.input_delay import delay_check
from flexsense.ident.levenberg import scaled_inverse
from flexsense.ident.output_error import probe_starts
from flexsense.io import write_table
from flexsense.io.delay import DelayTuning
from flexsense.pipeline.sensor_faults import sensor_checks

REPO = Path(__file__).resolve().parents[1]
ACTUATOR = preset("table1-actuator")
TWO_MASS = preset("two-mass")


def test_effective_samples_against_closed_forms():
    """White: N; white low-passed to a fraction β of the band: β N; one sine: under 10
    (its window's main lobe) however long the log."""
    rng = np.random.default_rng(4)
    white = rng.standard_normal(20000)
    assert effective_samples(white) == pytest.approx(20000, rel=0.05)  # measured 0.980 N
    for beta, rel in ((0.1, 0.05), (0.01, 0.25)):  # measured 0.0996, 0.0118 (200 samples:
        b, a = scipy.signal.butter(4, beta)       # the periodogram's own scatter)
        low = scipy.signal.filtfilt(b, a, white)
        assert effective_samples(low) / 20000 == pytest.approx(beta, rel=rel)
    for n in (4096, 40960):
        assert 8.0 < effective_samples(np.sin(0.3 * np.arange(n))) < 9.0  # measured 8.4-8.6


def test_reversals_are_counted_as_the_filtered_velocity_changes_sign():
    """Ten periods of a sine reverse twenty times (a warning); a run at speed with a
    ripple, and a stop with exact zeros, not at all."""
    t = np.arange(10_000) * 1e-3
    back_and_forth = reversal_check(np.sin(2 * np.pi * t + 0.1))
    assert back_and_forth.status == "warning" and back_and_forth.value == 20.0
    assert "20 times" in back_and_forth.message
    assert reversal_check(2.0 + np.sin(2 * np.pi * t)).value == 0.0
    stop = reversal_check(np.concatenate([np.ones(50), np.zeros(50), np.ones(50)]))
    assert stop.status == "ok" and stop.value == 0.0


def _actuator_log(seed: int, amplitude: float = 0.3, loop: PositionLoop | None = None) -> Log:
    u = multisine(10.0, 1000.0, amplitude, (1.0, 60.0))
    return log_from_simulation(simulate(ACTUATOR, u, 1000.0, loop=loop, seed=seed))


def _checks(plant, log):
    return {c.name: c for c in sensor_checks(plant, log)}


def test_a_clipped_current_sensor_is_named_and_a_saturated_drive_is_not():
    """Clipped at half its peak (the motion asks for more than the log holds there):
    ``current_clipping`` names the share and rows. A drive that saturates gives the motor
    what it logs: nothing said, though the current sits at its limit as long."""
    log = _actuator_log(1)
    peak = float(np.abs(log.current).max())
    clipped = dataclasses.replace(log, current=np.clip(log.current, -0.5 * peak, 0.5 * peak))
    got = _checks(ACTUATOR, clipped)["current_clipping"]
    assert got.status == "warning" and got.value > 0.1
    assert "a clipped current sensor" in got.message and "rows " in got.message
    assert _checks(ACTUATOR, log)["current_clipping"].status == "ok"
    # a position loop that saturates at 0.05 A on a reference it cannot follow
    sat = _actuator_log(2, amplitude=0.05, loop=PositionLoop(kp=5.0, kd=0.05, i_max=0.05))
    at_limit = float(np.mean(np.abs(np.abs(sat.current) - 0.05) < 2e-3))
    assert at_limit > 0.05  # the drive did saturate
    assert _checks(ACTUATOR, sat)["current_clipping"].status == "ok"


def test_a_current_that_never_changes_is_named():
    """A log whose current column is zero throughout while the rig moves (a current not
    logged) was estimated as all external torque without a word: ``current_constant``
    says so, and the other sensor checks are skipped; a log with its current is not."""
    log = _actuator_log(5)
    still = _checks(ACTUATOR, dataclasses.replace(log, current=np.zeros(log.n_samples)))
    assert still["current_constant"].status == "warning"
    assert still["current_constant"].message.startswith(
        f"the current is 0 on every one of the {log.n_samples} rows read")
    assert {still[n].status for n in ("current_sign", "current_clipping", "encoder_stuck")} \
        == {"skipped"}
    assert _checks(ACTUATOR, log)["current_constant"].status == "ok"


def test_a_clipped_current_under_a_held_load_is_named_as_undecidable():
    """A position loop holds 0.05 N·m sin(2t) on Table I's last mass: the current is the
    load's, the motion asks little of it. Clipped at 90 % of its peak, the plateau holds
    13.1 % of the samples and piles up what lay beyond it: a warning saying the motor side
    cannot tell a clipped sensor from a drive at its limit there. The clean log, and the
    same current quantised to an eighth or a sixteenth of its peak (a peak code that holds
    the sine's dwell, 7.7 % and 3.0 % of the samples), are not."""
    run = simulate(preset("table1"), multisine(10.0, 1000.0, 0.05, (1.0, 30.0)), 1000.0,
                   seed=2, external=[TorqueProfile(3, "sine", 0.05, 2.0)],
                   loop=PositionLoop.for_plant(preset("table1"), velocity_bias=5.0))
    log = log_from_simulation(run)[1000:]
    peak = float(np.abs(log.current).max())

    def clipping(current: np.ndarray) -> Check:
        return _checks(preset("table1"), dataclasses.replace(log, current=current))[
            "current_clipping"]

    got = clipping(np.clip(log.current, -0.9 * peak, 0.9 * peak))
    assert got.status == "warning" and got.value == pytest.approx(0.1308, abs=0.002)
    assert "cannot tell a clipped current sensor from a drive at its limit" in got.message
    assert clipping(log.current).status == "ok"
    for codes in (8, 16):
        quantised = np.round(log.current * codes / peak) * peak / codes
        assert clipping(quantised).status == "ok"


def test_a_reversed_current_is_named_and_a_log_without_motor_encoder_is_skipped():
    log = _actuator_log(3)
    right = _checks(ACTUATOR, log)["current_sign"]
    assert right.status == "ok" and right.value == pytest.approx(1.0, abs=0.05)
    flipped = _checks(ACTUATOR, dataclasses.replace(log, current=-log.current))["current_sign"]
    assert flipped.status == "warning" and flipped.value == pytest.approx(-1.0, abs=0.05)
    chain = log_from_simulation(simulate(TWO_MASS, multisine(4.0, 1000.0, 0.3, (1.0, 30.0)),
                                         1000.0, seed=1), sensors=("position_1",))
    blind = dataclasses.replace(chain, position=None)
    assert {c.name: c.status for c in sensor_checks(TWO_MASS, blind)} == {
        "current_constant": "ok", "current_sign": "skipped", "current_clipping": "skipped",
        "encoder_stuck": "skipped"}


def test_a_stuck_encoder_is_named_and_a_motor_that_stops_is_not():
    """The motor in a position loop at 20 rad/s (52 counts a sample): the encoder stuck for
    10 ms is named with its rows. A multisine that reverses the motor (it stops at each
    reversal and starts from rest) and one that barely turns it (its encoder repeats
    values for many samples, then counts one) are not."""
    loop = PositionLoop.for_plant(ACTUATOR, velocity_bias=20.0)
    log = log_from_simulation(simulate(ACTUATOR, multisine(4.0, 1000.0, 0.3, (2.0, 200.0)),
                                       1000.0, seed=1, loop=loop))
    x = log.position.copy()
    x[2000:2010] = x[2000]
    got = _checks(ACTUATOR, dataclasses.replace(log, position=x))["encoder_stuck"]
    assert got.status == "warning" and got.value == 9
    assert "on rows 2002 to 2011 (10 samples)" in got.message
    assert _checks(ACTUATOR, log)["encoder_stuck"].status == "ok"
    reversing = _actuator_log(4)
    assert np.sum(np.diff(np.sign(np.diff(reversing.position))) != 0) > 20
    slow = _actuator_log(5, amplitude=0.06)
    assert np.max(np.diff(np.flatnonzero(np.diff(slow.position)))) > 50  # long repeats
    for quiet in (reversing, slow):
        assert _checks(ACTUATOR, quiet)["encoder_stuck"].status == "ok"


def test_the_plants_own_friction_is_not_counted_against_it():
    """A two-mass log with Coulomb friction: its response taken from the current less the
    plant's friction matches the plant; taken from the current itself (the friction counted
    as the plant's error, as before) it did not."""
    u = multisine(8.0, 1000.0, 0.3, (5.0, 400.0))
    log = log_from_simulation(simulate(TWO_MASS, u, 1000.0, seed=5))
    with_friction = agreement(TWO_MASS, log.current, log.position, log.dt)
    frictionless = dataclasses.replace(TWO_MASS, actuator=dataclasses.replace(
        TWO_MASS.actuator, coulomb_friction=0.0))
    counted = agreement(frictionless, log.current, log.position, log.dt)
    assert with_friction is not None and counted is not None
    assert with_friction < 0.06 and counted > 0.10, (with_friction, counted)


def test_an_excitation_below_the_default_bins_is_compared_on_longer_segments():
    """Corpus interaction logs (6 s, excitation 1–30 rad/s, a sine torque on mass 3): the
    default segments (512 samples, bins 12 rad/s apart) leave no coherent bin, so the plant
    went unchecked. On 2048-sample segments (4 averages) the right plant agrees (measured
    0.000 with the scatter allowance; 0.094 without it under 3 mA of coloured noise and a
    0.3-sample delay) and a chain 3× too stiff does not (measured 0.21)."""
    known = {c.name: c for c in _bench().corpus()}
    found = {}
    for name in ("estimate-2", "estimate-stiffness-3x-0"):
        cols, plant = known[name].make()
        dt = float(cols["time"][1] - cols["time"][0])
        found[name] = agreement(plant, cols["current"], cols["position"], dt)
    assert found["estimate-2"] == pytest.approx(0.0, abs=0.02), found
    assert 0.15 < found["estimate-stiffness-3x-0"] < 0.3, found


def test_the_friction_across_a_reversal_is_in_the_actuator_s_intervals():
    """Table I's motor in flexsense's own simulator, a fine encoder, no noise, a multisine
    to 300 rad/s: 472 reversals, each a sample across which the Coulomb friction switched,
    which the encoder's sign does not hold; J reads +2.55 % (the regression without the
    samples around the reversals −0.05 %), outside the sandwich's and the band's interval
    (± 0.44 %). With the reversals' allowance the 95 % interval holds it (measured
    ± 5.6 %), and without Coulomb friction J is exact and the interval stays tight."""
    plant = preset("table1-actuator")
    u = multisine(10.0, 1000.0, 0.3, (1.0, 300.0))
    fine = Measurement(encoder_resolution=1e-9, current_noise=0.0)
    got = identify_actuator(plant, log_from_simulation(simulate(plant, u, 1000.0, seed=0,
                                                                 measurement=fine)))
    error = got.parameters["inertia"] / plant.actuator.inertia - 1
    half = 1.96 * got.stderr["inertia"] / plant.actuator.inertia
    assert 0.022 < error < 0.029, error
    assert error < half < 3 * error, half
    assert any(n.code == "reversals" and "reversals' allowance" in n.message for n in got.notes)
    still = dataclasses.replace(plant, actuator=dataclasses.replace(plant.actuator,
                                                                    coulomb_friction=0.0))
    got = identify_actuator(still, log_from_simulation(simulate(still, u, 1000.0, seed=0,
                                                                measurement=fine)),
                            coulomb=False)
    assert abs(got.parameters["inertia"] / still.actuator.inertia - 1) < 1e-4
    assert 1.96 * got.stderr["inertia"] / still.actuator.inertia < 0.005


def test_a_rigid_mode_fit_is_not_pulled_to_the_stiffest_grid_scale():
    """Exact rigid-mode data of Table I without Coulomb friction, stiffness and damping
    free: the start's grid compared its scales with the initial state at its guess, whose
    transient a stiffer, more damped chain hides, and moved the start to 10x; the fit then
    ended at k = 11.98 (10x the truth, fit 94 %) with no warning. With the initial state at
    its best for each grid scale, the fit ends at the truth."""
    plant = preset("table1")
    plant = dataclasses.replace(plant, actuator=dataclasses.replace(plant.actuator,
                                                                    coulomb_friction=0.0))
    u, _ = rigid_excitation(plant, 20.0, 1000.0, 0.4)
    run = simulate(plant, u, 1000.0, measurement=Measurement.exact(), seed=1)
    got = identify_chain_model(plant, Log(run.time, run.current, run.position),
                               free=("stiffness", "damping"))
    assert got.parameters["stiffness"][0] == pytest.approx(1.2, rel=1e-3)  # measured 1.19998
    assert got.parameters["damping"][0] == pytest.approx(0.004, rel=0.01)
    assert not any(n.code == "start" and "stiffness ×" in n.message for n in got.notes)


def _suggested(message: str) -> list[str]:
    """The options a refusal suggests, as words of a command line."""
    found = re.findall(r"\((--[a-z-]+(?: [^)\s]+)?)\)", message)
    assert found, message
    return found[0].split()


@pytest.fixture(scope="module")
def one_way(tmp_path_factory):
    """A motor that never reverses (offset and Coulomb friction cannot be told apart)."""
    u = 0.2 + 0.05 * multisine(5.0, 1000.0, 1.0, (1.0, 30.0))
    path = tmp_path_factory.mktemp("advice") / "one-way.csv"
    write_log(path, log_from_simulation(simulate(ACTUATOR, u, 1000.0, seed=2)))
    return path


@pytest.mark.parametrize("method", ["lsq", "model"])
def test_a_refusals_advice_is_an_option_the_command_accepts(cli, one_way, method):
    argv = ["identify", "actuator", "--plant", "table1-actuator", one_way, "--method", method]
    refused = cli(*argv)
    assert refused.code == 4 and "--free" not in refused.err, refused.err
    accepted = cli(*argv, *_suggested(refused.err))
    assert accepted.code == 0, accepted.err


def _bench():
    """benchmarks/bench_verdicts.py as a module (its rig beside it)."""
    sys.path.insert(0, str(REPO / "benchmarks"))
    try:
        return importlib.import_module("bench_verdicts")
    finally:
        sys.path.pop(0)


def _corpus(folder: Path, *cases: str) -> dict:
    """The named corpus cases, run in-process as the benchmark runs them."""
    bench = _bench()
    known = {c.name: c for c in bench.corpus()}
    return {name: bench.run_case(known[name], folder) for name in cases}


def test_the_corpus_refuses_a_case_it_does_not_have():
    out = subprocess.run([sys.executable, str(REPO / "benchmarks" / "bench_verdicts.py"),
                          "--cases", "chain-rigid-0,no-such-case", "--json"],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 3 and out.stdout == ""
    assert out.stderr.startswith("bench_verdicts: error: --cases: no case 'no-such-case'")


def test_a_seeded_subset_of_the_verdict_corpus(tmp_path):
    """Good cases that used to draw a false alarm (a rigid-mode fit refused by the lag-1
    count, frf_agreement at 15 % on a right chain fit, or on a rigid-mode log at speed read
    off the window's leakage) now right, intervals
    that now hold the truth (the band's allowance, the friction's sign from the encoder's
    own steps); bad cases named by the check meant for them."""
    rows = _corpus(tmp_path, "chain-rigid-1", "chain-broadband-0",
                   "actuator-open-1", "chain-rigid-loop-0", "chain-rigid-loop-4",
                   "chain-rigid-loop-5",
                   "actuator-open-clipped-0", "actuator-open-single-sine-0",
                   "actuator-open-degrees-0", "chain-broadband-inertias-3x-1",
                   "actuator-open-no-coulomb-0", "estimate-flipped-current-0",
                   "actuator-open-stuck-encoder-0", "estimate-loop-clipped-0")
    for name in ("chain-broadband-0", "actuator-open-1"):
        assert rows[name]["exit"] == 0 and rows[name]["said"] == [], rows[name]
    # a rigid-mode log in open loop (a bad case: its stiffness hinges on the friction at
    # the reversals): with the plant's Coulomb friction 2 % low, k +30 %, and the friction
    # at the reversals named
    reversing = rows["chain-rigid-1"]
    assert reversing["exit"] == 0 and reversing["said"] == ["rigid_reversals"]
    assert 0.2 < reversing["error"] < 0.4
    # measured -0.03 % (-1.0 % with the friction's sign from the filtered velocity)
    assert abs(rows["chain-broadband-0"]["error"]) < 0.003
    assert rows["chain-broadband-0"]["covered"] == {"stiffness": True, "damping": True}
    # a 4096-count encoder biases the regression's J by +0.11 %; its interval holds it
    assert 0.0005 < rows["actuator-open-1"]["error"] < 0.002
    assert rows["actuator-open-1"]["covered"]["inertia"]
    # at speed, no reversal: k +0.39 %, inside the band's allowance (± 0.04 % without it)
    loop = rows["chain-rigid-loop-0"]
    assert loop["said"] == [] and 0.002 < loop["error"] < 0.006 and loop["right"]
    # its frequency response in three bins, two of them the window's leakage from the
    # excitation's lines (the log's H1 there 49 % above the plant's response), compared
    # with the plant's own H1 of the same input: no frf_agreement; k +0.21 %
    assert rows["chain-rigid-loop-4"]["said"] == [] and rows["chain-rigid-loop-4"]["right"]
    assert 0.0 < rows["chain-rigid-loop-4"]["error"] < 0.005
    # under 10 mA of coloured noise the corrected fit ends at its bound (k 3.8e-14): no
    # longer the start (the fit was refused as not determining k); k -1.7 %, covered
    noisy = rows["chain-rigid-loop-5"]
    assert noisy["exit"] == 0 and noisy["said"] == [] and noisy["right"]
    assert -0.03 < noisy["error"] < -0.005
    assert rows["actuator-open-clipped-0"]["said"] == ["current_clipping"]
    assert rows["actuator-open-single-sine-0"]["exit"] == 4
    assert rows["actuator-open-single-sine-0"]["said"] == ["excitation_lines"]
    assert rows["actuator-open-degrees-0"]["said"] == ["nominal_distance"]
    assert {"fit_variation", "frf_agreement"} <= set(rows["chain-broadband-inertias-3x-1"]["said"])
    # Coulomb friction left out (--no-coulomb): B_m +129 %, silent before
    assert rows["actuator-open-no-coulomb-0"]["said"] == ["direction_residual"]
    # a reversed current under an external torque as large as the motor's, in its band:
    # the whitened gain -0.80 ± 0.16 (the plain least-squares one, -1.34 ± 1.51, was
    # skipped as undecided)
    assert rows["estimate-flipped-current-0"]["said"] == ["current_sign"]
    # the sensor faults: an encoder stuck for 10 ms while the motor turns (J -72 %), and a
    # loop's current clipped at 70 % of its peak where it holds the load (NRMSE 0.11)
    stuck = rows["actuator-open-stuck-encoder-0"]
    assert "encoder_stuck" in stuck["said"] and -0.75 < stuck["error"] < -0.68
    clipped = rows["estimate-loop-clipped-0"]
    assert clipped["said"] == ["current_clipping"] and 0.10 < clipped["error"] < 0.13


def test_the_probe_reports_another_minimum_that_fits_alike_and_only_then():
    """A cost with two minima in the stiffness's log-scale, at 0 and 1.5 (k × e^1.5), as
    the start's grid would show them: the probe from the one at 0 reaches the other, which
    fits alike, and reports it; a grid with one minimum is not probed."""
    families = [Family("stiffness", np.array([1.2]), np.ones((1, 1)))]

    def minimise(cost):
        def fit(z0):
            got = scipy.optimize.minimize(cost, z0, method="Nelder-Mead",
                                          options={"xatol": 1e-9, "fatol": 1e-14})
            return got.x, "converged", int(got.nit)
        return fit

    def two(z):
        return float((z[0] * (z[0] - 1.5)) ** 2 + 1.0 + 1e-4 * z[0])  # 0.015 % apart

    def one(z):
        return float(z[0] ** 2 + 1.0)

    found = probe_starts(two, minimise(two), np.array([0.0]), np.array([0.01]), families,
                         (1.0, float(np.exp(1.5))))
    assert len(found) == 1
    (z, ratio), = found
    assert z[0] == pytest.approx(1.5, abs=1e-3) and ratio == pytest.approx(1.00015, abs=2e-5)
    assert probe_starts(one, minimise(one), np.array([0.0]), np.array([0.01]), families,
                        (1.0,)) == ()


def test_a_parameter_the_log_hardly_informs_keeps_its_variance():
    """JᵀJ with one column 1e-9 of the other's norm (a stiffness a rigid-mode log under
    coloured noise does not show, 8e-19 on the diagonal): the pseudo-inverse cuts it off
    (variance 0, a 'known' parameter); the scaled inverse gives its exact 1/h_kk."""
    jac = np.column_stack([1e-9 * np.linspace(-1, 1, 50), np.linspace(0, 1, 50) ** 2])
    normal = jac.T @ jac
    exact = np.linalg.inv(normal)
    assert np.linalg.pinv(normal)[0, 0] < 1e-6 * exact[0, 0]
    assert scaled_inverse(normal) == pytest.approx(exact, rel=1e-9)
    assert scaled_inverse(np.diag([0.0, 2.0]))[0, 0] == np.inf


def _late_chain_log(folder: Path, delay: float) -> tuple[Path, Path]:
    """The corpus's broadband two-mass log (its rig: stiction, a finer integrator) with the
    logged current ``delay`` seconds behind the applied one, and the rig's plant file."""
    bench = _bench()
    cols = bench.rigs.run(bench.TWO_MASS, bench._broadband(8.0, 0.3, (5.0, 400.0), 0), bench.FS,
                          sensors=bench.rigs.Sensors(delay=delay), seed=100)
    log, plant = folder / f"late{delay:g}.csv", folder / "two-mass.toml"
    write_table(log, cols)
    write_plant(plant, bench.plant_of(bench.TWO_MASS))
    return log, plant


def _chain_fit(cli, *argv) -> tuple[dict, dict]:
    done = cli("identify", "chain", "--method", "model", *argv, "--json")
    assert done.code == 0, done.err
    doc = json.loads(done.out)
    return doc, {c["name"]: c for c in doc["diagnostics"]["checks"]}


def test_the_chain_fit_s_intervals_allow_for_a_fraction_of_a_sample_of_delay(cli, tmp_path):
    """The current 0.3 sample late: k +2.4 % (the phase error at the resonance), which the
    sandwich put at ± 0.9 %; refitted half a sample either way, the residual is least at
    0.25 ms (the probe's parabola), below the warning's 0.75 sample, and how far k moves
    toward it widens its interval to ± 4.9 %, which holds the truth. Without a delay the
    probe finds 0.03 ms and k's interval stays within ± 1.6 % (the quantum's allowance
    in it)."""
    log, plant = _late_chain_log(tmp_path, 0.3e-3)
    doc, checks = _chain_fit(cli, "--plant", plant, log)
    k, dk = doc["parameters"]["stiffness"], doc["stderr"]["stiffness"]
    assert checks["input_delay"]["status"] == "ok"
    assert 0.2e-3 < checks["input_delay"]["value"] < 0.3e-3  # measured 0.254 ms
    assert 0.015 < k / 1.2 - 1 < 0.035  # measured +2.4 %
    assert abs(k - 1.2) <= 1.96 * dk < 0.06 * 1.2  # measured 1.96 σ = 4.9 %
    plain, checks = _chain_fit(cli, "--plant", plant, _late_chain_log(tmp_path, 0.0)[0])
    assert abs(checks["input_delay"]["value"]) < 0.05e-3  # measured -0.026 ms
    assert abs(plain["parameters"]["stiffness"] / 1.2 - 1) < 0.005  # measured -0.03 %
    assert 1.96 * plain["stderr"]["stiffness"] < 0.016 * 1.2  # measured 1.35 %


def test_a_late_current_is_named_by_the_chain_fit_and_its_advice_gives_the_truth(cli, tmp_path):
    """The current a whole sample late: k +10 % at exit 0 without a word before; now
    ``input_delay`` warns with the delay the walk over refitted shifts finds (0.987 ms),
    and the command it gives (``--delay`` with that value) fits k within 1 % and the
    interval holds it, with no warning."""
    log, plant = _late_chain_log(tmp_path, 1e-3)
    doc, checks = _chain_fit(cli, "--plant", plant, log)
    late = checks["input_delay"]
    assert late["status"] == "warning" and 0.9e-3 < late["value"] < 1.0e-3, late
    advice = re.search(r"give (--delay \S+)$", late["message"])
    assert advice is not None, late["message"]
    assert abs(doc["parameters"]["stiffness"] - 1.2) <= 1.96 * doc["stderr"]["stiffness"]
    followed, checks = _chain_fit(cli, "--plant", plant, log, *advice.group(1).split())
    assert checks["input_delay"]["status"] == "ok"
    k, dk = followed["parameters"]["stiffness"], followed["stderr"]["stiffness"]
    assert abs(k / 1.2 - 1) < 0.01 and abs(k - 1.2) <= 1.96 * dk  # measured +0.12 % ± 0.50 %


def test_a_delay_warning_names_both_of_its_causes_and_options_the_command_has():
    """A residual 4× smaller one sample later: the actuator's warning suggests --delay and
    --delay auto, the chain's only --delay (its command has no auto), each naming the
    other cause a lag can have (a resonance the motor's plant lacks; a chain that is off);
    half a sample, or a residual only 5 % smaller, is no warning."""
    late = DelayTuning(delay=1e-3, log_likelihood=0.0, gain=math.log(2.0), at_bound=False,
                       evaluations=3)
    actuator, chain = delay_check(late, 1e-3), delay_check(late, 1e-3, chain=True)
    assert actuator.status == chain.status == "warning"
    assert actuator.message.endswith("give --delay 0.001 (or --delay auto)")
    assert "a resonance in the band" in actuator.message and "4 times smaller" in chain.message
    assert chain.message.endswith("give --delay 0.001") and "inertias" in chain.message
    for quiet in (dataclasses.replace(late, delay=0.5e-3),
                  dataclasses.replace(late, gain=0.5 * math.log(1.05))):
        assert delay_check(quiet, 1e-3).status == "ok" and delay_check(quiet, 1e-3).message == ""


def test_every_check_that_could_not_be_computed_is_kept_with_its_reason():
    """A 0.6 s log is too short for the current's coherence with the estimate (768 rows)
    and for the plant's frequency response (3 coherent bins): both are listed as skipped
    with why, the one recorded first not replaced by the later ones."""
    plant = preset("table1")
    log = log_from_simulation(simulate(plant, multisine(0.6, 1000.0, 0.1, (1.0, 30.0)),
                                       1000.0, seed=3))
    skipped = estimate_log(plant, log, EstimateOptions("smoother")).summary["skipped_checks"]
    assert skipped["current_coherence"].startswith("the log has 600 rows, fewer than 768")
    assert skipped["plant_agreement"].startswith("fewer than 3 excited bins")
