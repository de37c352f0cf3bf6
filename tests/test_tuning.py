"""The torque model's intensity by the innovations' likelihood (issue 16, Deliver 2):
``torque_intensity="auto"`` (``--torque-intensity auto``), opt-in; and its kind
(``torque_model="auto"``)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.io
from conftest import EMPS

from flexsense import (
    Actuator,
    EstimateOptions,
    Measurement,
    Plant,
    PositionLoop,
    TorqueModel,
    estimate_log,
    kalman_design,
    log_from_simulation,
    multisine,
    preset,
    simulate,
)
from flexsense.errors import ConfigError
from flexsense.io import Log
from flexsense.observers import TorqueSpec, tuning
from flexsense.pipeline.from_log import TuningContext
from flexsense.pipeline.jobs import read_jobs
from flexsense.pipeline.plausibility import tuning_warnings
from flexsense.plant import TorqueProfile

TRUE = preset("table1")


@pytest.fixture(scope="module")
def slow_torque():
    """0.05 N·m sin(t) on mass 3 at 5 rad/s, 20 s."""
    run = simulate(TRUE, multisine(20.0, 1000.0, 0.05, (1.0, 30.0)), 1000.0, seed=3,
                   external=[TorqueProfile(3, "sine", 0.05, 1.0)],
                   loop=PositionLoop.for_plant(TRUE, velocity_bias=5.0))
    return log_from_simulation(run)


def test_auto_is_deterministic_and_reported(slow_torque):
    """Same log, same intensity to the last bit; the summary says what was chosen. Measured
    NRMSE with auto / the per-kind default: smoother 0.0005 / 0.0006, causal 0.0071 /
    0.0099."""
    runs = [estimate_log(TRUE, slow_torque, EstimateOptions("kalman", torque_intensity="auto"))
            for _ in range(2)]
    assert runs[0].summary["tuning"] == runs[1].summary["tuning"]
    tuning = runs[0].summary["tuning"]
    assert tuning["unit"] == "N^2 m^2/s^5" and not tuning["at_search_edge"]
    default = estimate_log(TRUE, slow_torque,
                           EstimateOptions("kalman", torque_intensity="default")).summary
    assert "tuning" not in default
    # auto is the default (None too), adopted here: it gains 0.02 per sample over the default
    assert estimate_log(TRUE, slow_torque, EstimateOptions("kalman")).summary["tuning"] \
        == tuning and tuning["source"] == "likelihood" and tuning["gain_over_default"] > 0.01
    assert runs[0].summary["nrmse"]["tau_ext"] < 0.8 * default["nrmse"]["tau_ext"]
    smooth = estimate_log(TRUE, slow_torque, EstimateOptions("smoother", torque_intensity="auto"))
    assert smooth.summary["nrmse"]["tau_ext"] < 0.001


def test_a_log_too_short_to_tune_falls_back_with_a_warning(slow_torque):
    short = slow_torque[:150]
    got = estimate_log(TRUE, short, EstimateOptions("smoother", torque_intensity="auto")).summary
    assert "tuning" not in got
    assert any(w.code == "tuning"
               and w.message.startswith("not done (tuning: the log has 150 samples")
               and w.message.endswith("the default integrated-random-walk model's intensity used")
               for w in got["warnings"])


@pytest.mark.skipif(not (EMPS / "DATA_EMPS_PULSES.mat").exists(),
                    reason=f"EMPS data not found at {EMPS} (the shared data folder is absent)")
def test_emps_pulses_with_no_tuning_option(cli, tmp_path):
    """The real rig, the published axis and no tuning option (the intensity auto, the
    encoder's quantum and the current noise as they come; the smoother's default kind):
    measured mean 175.35 N (−0.23 %), RMS error 4.15 % of the pulse (the inverse-dynamics
    baseline 6.4 %; with the per-kind default intensity 50 %). The causal filter, tuned to
    the smoother's hindsight (``tests/test_hindsight.py``): 175.48 N, 5.46 % (by the
    likelihood alone 14.0 %)."""
    d = scipy.io.loadmat(EMPS / "DATA_EMPS_PULSES.mat")
    t, qm, vir = (d[k].ravel() for k in ("t", "qm", "vir"))
    gtau = float(d["gtau"].ravel()[0])
    pulses = d["pulses_N"].ravel()
    log = tmp_path / "pulses.csv"
    np.savetxt(log, np.column_stack([t, vir - pulses, qm, gtau * pulses]), delimiter=",",
               header="t,vir,qm,true_tau_ext_0", comments="", fmt="%.17g")
    plant = tmp_path / "emps.toml"
    plant.write_text(f"[actuator]\ninertia = 95.0265\ntorque_constant = {gtau!r}\n"
                     f"viscous_friction = 203.957\ncoulomb_friction = 20.3515\n"
                     f"offset = -3.16994\n")
    truth = gtau * pulses
    for method, bound in (("smoother", 0.064), ("kalman", 0.058)):
        out = tmp_path / f"{method}.csv"
        r = cli("estimate", "--plant", plant, log, "--columns",
                "time=t,current=vir,position=qm", "--current-timing", "sampled", "--method",
                method, "--out", out)
        assert r.code == 0, r.err
        est = np.loadtxt(out, delimiter=",", skiprows=1)[:, -3]
        assert np.mean(est[truth > 0]) == pytest.approx(175.75, rel=0.03)
        rms = np.sqrt(np.mean((est[100:-100] - truth[100:-100]) ** 2)) / 175.75
        assert rms < bound, (method, rms)


def test_the_torque_models_kind_by_likelihood(slow_torque):
    """``torque_model="auto"``: each generic kind at its tuned intensity, the most likely
    kept. Measured: a 0.05 N·m step at 8 s gives the random walk (smoother NRMSE 0.0206
    against 0.0234 with its default kind, causal 0.075 against 0.165); the slow sine the
    double-integrated walk (causal 0.0071, as its default kind)."""
    run = simulate(TRUE, multisine(20.0, 1000.0, 0.05, (1.0, 30.0)), 1000.0, seed=3,
                   external=[TorqueProfile(3, "step", 0.05, 8.0)],
                   loop=PositionLoop.for_plant(TRUE, velocity_bias=5.0))
    step = log_from_simulation(run)
    for method, bound in (("smoother", 0.022), ("kalman", 0.08)):
        got = estimate_log(TRUE, step, EstimateOptions(method, torque_model="auto",
                                                       torque_intensity="auto"))
        kinds = got.summary["torque_model"]
        assert kinds["kind"] == "random-walk" and kinds["source"] == "likelihood"
        assert len(kinds["log_likelihood_per_sample"]) == 3
        assert got.summary["nrmse"]["tau_ext"] < bound
        # the design it ran with: one torque state (a random walk) beside the chain's
        assert got.design is not None and got.design.a.shape[0] == 2 * TRUE.n_dof + 1
    sine = estimate_log(TRUE, slow_torque, EstimateOptions("kalman", torque_model="auto",
                                                           torque_intensity="auto"))
    assert sine.summary["torque_model"]["kind"] == "double-integrated-random-walk"
    assert sine.summary["nrmse"]["tau_ext"] < 0.008
    with pytest.raises(ConfigError, match="with torque_model 'auto' give 'auto' or 'default'"):
        EstimateOptions("kalman", torque_model="auto", torque_intensity=1.0)


def test_the_estimate_hands_back_its_tuned_design(slow_torque):
    """One path (Deliver 5): the design estimate_log ran with is kalman_design's at the
    tuned intensity and the log's quantum, for a Python user's SteadyStateKalman.step()."""
    got = estimate_log(TRUE, slow_torque, EstimateOptions("kalman", torque_intensity="auto"))
    expected = kalman_design(TRUE, slow_torque.dt, model=TorqueModel(
        kind="double-integrated-random-walk",
        intensity=got.summary["tuning"]["torque_intensity"]),
        encoder_resolution=got.summary["encoder_quantum"]["value"], current_noise=1e-3)
    assert got.design is not None
    np.testing.assert_allclose(got.design.gain, expected.gain, rtol=1e-12, atol=0)
    assert estimate_log(TRUE, slow_torque, EstimateOptions("paper")).design is None


def test_the_current_noise_by_likelihood_keeps_what_the_log_cannot_tell():
    """``current_noise="auto"`` on a log with 5 mA of current noise (4096-count encoder):
    measured, the current's noise is all but invisible in the encoder's innovations (the
    optimum runs to the search's floor and gains 9e-6 per sample), so the 1 mA default is
    kept, with its reason, and the estimate is the default's (NRMSE 0.0077 either way)."""
    plant = preset("table1")
    meas = Measurement(encoder_resolution=2 * np.pi / 4096, current_noise=5e-3)
    run = simulate(plant, multisine(20.0, 1000.0, 0.05, (1.0, 30.0)), 1000.0, seed=3,
                   measurement=meas, external=[TorqueProfile(3, "sine", 0.05, 1.0)],
                   loop=PositionLoop.for_plant(plant, velocity_bias=5.0))
    log = log_from_simulation(run, encoder_resolution=meas.encoder_resolution)
    auto = estimate_log(plant, log, EstimateOptions("kalman", current_noise="auto")).summary
    noise = auto["current_noise"]
    assert noise["value"] == 1e-3 and noise["source"].startswith("default")
    assert noise["gain_over_default"] < 1e-4
    given = estimate_log(plant, log, EstimateOptions("kalman")).summary
    assert auto["nrmse"]["tau_ext"] == given["nrmse"]["tau_ext"] < 0.0085
    with pytest.raises(ConfigError, match="current_noise"):
        EstimateOptions("kalman", current_noise="loud")


def test_a_default_kept_by_the_likelihood_is_checked_for_whiteness_too():
    """An intensity search that keeps the kind's default (its optimum gained too little)
    is no silent pass: where the default's innovations are slow (not white), the warning
    says so and names the optimum as the fix; white ones say nothing, and neither do
    alternating ones (no intensity is more likely, so it is not the intensity that follows
    the encoder's noise: EMPS's run without pulses keeps the default at −0.91 with an
    estimate 0.4 % of the motor's force, ``test_the_real_axis_without_pulses_says_nothing``);
    the adopted optimum keeps its own message, alternating included."""
    kept = {"source": "default (the likelihood's optimum gains less than 0.01 per sample)",
            "likelihood_optimum": 312.5, "unit": "N^2 m^2/s", "at_search_edge": True}
    assert tuning_warnings({**kept, "innovation_whiteness": -0.95}) == []
    (slow,) = map(str, tuning_warnings({**kept, "innovation_whiteness": 0.7}))
    assert "are not white (lag-1 autocorrelation 0.70)" in slow and "312" in slow
    assert tuning_warnings({**kept, "innovation_whiteness": -0.3}) == []
    adopted = {"source": "likelihood", "innovation_whiteness": -0.9, "at_search_edge": False}
    (own,) = map(str, tuning_warnings(adopted))
    assert own.endswith("give a lower --torque-intensity or the encoder's quantum "
                        "(--encoder-resolution)")
    assert tuning_warnings({"source": "option", "innovation_whiteness": -0.99}) == []


def test_a_search_where_most_intensities_give_no_design_is_named():
    """The unlumped Aalto bench: 2 of the 13 intensities gave a design and the default
    was kept at a log-likelihood of −312 per sample, with white-enough innovations (0.45):
    no silent pass. Half the grid is the line (a search that designs 7 of 13 says
    nothing)."""
    kept = {"source": "default (the likelihood's optimum gains less than 0.01 per sample)",
            "likelihood_optimum": 0.1, "unit": "N^2 m^2/s^3", "at_search_edge": False,
            "innovation_whiteness": 0.45}
    (few,) = map(str, tuning_warnings({**kept, "designs": [2, 13]}))
    assert few.startswith("tuning: only 2 of the search's 13 intensities gave a Kalman "
                          "design") and "`flexsense lump`" in few
    assert tuning_warnings({**kept, "designs": [7, 13]}) == []
    assert str(tuning_warnings({**kept, "source": "likelihood", "designs": [6, 13]})[0]) \
        .startswith("tuning: only 6 of")


def test_an_estimate_that_runs_away_is_named_by_its_scale():
    """Table I, a 0.01 N·m sine at 4 rad/s on mass 3: the estimate's RMS is 1.02x the
    motor torque's (reflected to mass 3); forced to an intensity of 1e12 the causal filter
    follows the encoder's noise, 2.2e3x, and says so with the fix."""
    run = simulate(TRUE, multisine(10.0, 1000.0, 0.3, (1.0, 300.0)), 1000.0, seed=4,
                   external=[TorqueProfile(3, "sine", 0.01, 4.0)])
    log = log_from_simulation(run)
    right = estimate_log(TRUE, log, EstimateOptions("smoother")).summary
    assert right["torque_scale"] == pytest.approx(1.02, abs=0.1)
    assert not any(w.code == "torque_scale" for w in right.get("warnings", ()))
    away = estimate_log(TRUE, log, EstimateOptions("kalman", torque_intensity=1e12)).summary
    assert away["torque_scale"] > 1000
    assert any(w.code == "torque_scale" and
               w.message.startswith("the estimated external torque's RMS is") and
               w.message.endswith("give a lower --torque-intensity, or the encoder's quantum "
                                  "(--encoder-resolution)") for w in away["warnings"])


def test_the_grid_on_the_first_rows_finds_the_optimum_of_all_of_them(monkeypatch):
    """A 60 s log (more than GRID_ROWS): the grid read on its first 2^15 rows and on all
    of its 2^16 lead the refinement, on all of them, to the same intensity, likelihood and
    gain (measured equal to the last digit, with one evaluation more: the grid's best point
    costed again on every row)."""
    run = simulate(TRUE, multisine(60.0, 1000.0, 0.1, (1.0, 30.0)), 1000.0, seed=5,
                   external=[TorqueProfile(3, "sine", 0.02, 2.0)])
    log = log_from_simulation(run)
    assert log.n_samples > tuning.GRID_ROWS
    coarse = estimate_log(TRUE, log, EstimateOptions("smoother")).summary["tuning"]
    monkeypatch.setattr(tuning, "GRID_ROWS", tuning.TUNE_ROWS)
    full = estimate_log(TRUE, log, EstimateOptions("smoother")).summary["tuning"]
    assert coarse["source"] == full["source"] == "likelihood"
    assert coarse["torque_intensity"] == pytest.approx(full["torque_intensity"], rel=1e-6)
    assert coarse["evaluations"] == full["evaluations"] + 1
    assert coarse["log_likelihood_per_sample"] == pytest.approx(
        full["log_likelihood_per_sample"], abs=1e-6)
    assert coarse["gain_over_default"] == pytest.approx(full["gain_over_default"], abs=1e-6)


@pytest.mark.skipif(not (EMPS / "DATA_EMPS.mat").exists(),
                    reason=f"EMPS data not found at {EMPS} (the shared data folder is absent)")
@pytest.mark.parametrize("method", ["smoother", "kalman"])
def test_the_real_axis_without_pulses_says_nothing(method):
    """EMPS's run without external force, the published axis, defaults: the estimate's RMS
    is 0.4 % of the motor's force (measured 0.22 N and 0.21 N against 54 N), with no
    warning (the kept default's innovations alternate, −0.91: no intensity is more likely,
    so that is not a tuning fault)."""
    d = scipy.io.loadmat(EMPS / "DATA_EMPS.mat")
    t, qm, vir = (d[k].ravel() for k in ("t", "qm", "vir"))
    gtau = float(d["gtau"].ravel()[0])
    plant = Plant(Actuator(95.0265, gtau, 203.957, 20.3515, offset=-3.16994))
    est = estimate_log(plant, Log(t, vir, qm, current_timing="sampled"), EstimateOptions(method))
    rms = float(np.sqrt(np.mean(est.columns["tau_ext"] ** 2)))
    assert rms < 0.3 and rms / float(np.sqrt(np.mean((gtau * vir) ** 2))) < 0.006
    assert "warnings" not in est.summary


def test_the_search_ends_on_its_ceiling():
    """A cost that falls without end: the grid, cut at the ceiling, ends on it and says
    so, however far above the start it lies; a cost whose minimum lies below the ceiling
    finds the same minimum with it as without (to the refinement's tolerance)."""
    designs = {}

    def design_for(q):
        return designs.setdefault(q, q)  # the cost reads the value back

    falling = tuning.search_scalar(lambda q: -np.log10(q), design_for, 1.0,
                                   within=tuning.SearchRange(ceiling=1e4))
    assert falling.at_ceiling and falling.at_bound
    assert falling.grid[-1] == pytest.approx(4.0) and falling.log_value == pytest.approx(4.0)
    bowl = [tuning.search_scalar(lambda q: (np.log10(q) - 2.3) ** 2, design_for, 1.0,
                                 within=tuning.SearchRange(ceiling=c)) for c in (1e4, np.inf)]
    assert not bowl[0].at_ceiling and not bowl[1].at_ceiling
    assert bowl[0].log_value == pytest.approx(2.3, abs=0.01)
    assert bowl[1].log_value == pytest.approx(2.3, abs=0.01)
    # a ceiling below the whole grid: the search runs down from it
    low = tuning.search_scalar(lambda q: (np.log10(q) + 9.0) ** 2, design_for, 1.0,
                               within=tuning.SearchRange(ceiling=1e-7))
    assert low.grid[-1] == pytest.approx(-7.0) and low.log_value == pytest.approx(-9.0, abs=0.01)
    # below a ceiling the grid extends upward as far as it (without one, twice at most)
    far = tuning.search_scalar(lambda q: -np.log10(q), design_for, 1.0,
                               within=tuning.SearchRange(ceiling=1e30))
    assert far.at_ceiling and far.grid[-1] == pytest.approx(30.0)
    free = tuning.search_scalar(lambda q: -np.log10(q), design_for, 1.0)
    assert free.at_bound and not free.at_ceiling and free.grid[-1] == pytest.approx(18.0)
    # a floor: the search ends on it, and never runs below it
    floored = tuning.search_scalar(lambda q: np.log10(q), design_for, 1.0,
                                   within=tuning.SearchRange(floor=1e-3))
    assert floored.grid[0] == pytest.approx(-3.0) and floored.log_value == pytest.approx(-3.0)
    assert floored.at_bound and not floored.at_ceiling


def test_a_likelihood_that_runs_to_the_rig_s_ceiling_keeps_the_default_and_says_why():
    """Table I with a chain encoder on mass 3 logged at 2π/16384 rad while the quantum
    given is 1.23e-5 rad (one quantum for every encoder): the likelihood grows without end
    with the intensity, and at the intensity it would take (4e9) the smoother's NRMSE is
    8.9, its RMS only 8.4× the motor's, under the scale check's 10×. The search stops at
    the rig's ceiling (the torque moving by the motor's largest within one sample, 9.7e6),
    keeps the kind's default and names the fix; the estimate's NRMSE is then 0.0146 (bound
    0.02); the sign check, whose likelihood the misfit would mislead, stays silent."""
    run = simulate(TRUE, multisine(10.0, 1000.0, 0.05, (1.0, 30.0)), 1000.0, seed=4,
                   external=[TorqueProfile(3, "sine", 0.05, 2.0)],
                   loop=PositionLoop.for_plant(TRUE),
                   measurement=Measurement(encoder_resolution=1.23e-5))
    log = log_from_simulation(run, sensors=["position_3"])
    away = estimate_log(TRUE, log, EstimateOptions("smoother", encoder_resolution=1.23e-5,
                                                   torque_intensity=4e9)).summary
    assert away["nrmse"]["tau_ext"] > 5 and away["torque_scale"] < 10
    est = estimate_log(TRUE, log, EstimateOptions("smoother", encoder_resolution=1.23e-5))
    found = est.summary["tuning"]
    assert found["at_ceiling"] and found["source"].startswith("default (the likelihood is "
                                                              "largest at the rig's ceiling")
    assert found["ceiling"] == pytest.approx(9.7e6, rel=0.01)
    assert found["torque_intensity"] == 0.1
    assert found["likelihood_optimum"] == pytest.approx(found["ceiling"], rel=1e-9)
    assert est.summary["nrmse"]["tau_ext"] < 0.02
    (warning,) = est.summary["warnings"]
    assert warning.code == "tuning" and "ceiling" in warning.message and \
        warning.message.endswith("or give --torque-intensity")


def test_an_intensity_range_bounds_the_search(slow_torque, cli, tmp_path):
    """``intensity_range``: the search runs within it and its optimum is used (the slow
    torque's smoother optimum, 2.4e-4 unbounded, is found to 2 % within 1e-4..1e-2; a range
    of 0.01..1 above it ends on its floor, said as the search's edge). An empty range, a range
    with a fixed intensity or with ``--torque-model auto``: one line, exit 2 (a usage error,
    as every option's value), nothing written; the same in a jobs file, named by the file;
    a range wholly above the rig's ceiling: exit 3."""
    free = estimate_log(TRUE, slow_torque, EstimateOptions("smoother")).summary["tuning"]
    around = estimate_log(TRUE, slow_torque, EstimateOptions(
        "smoother", intensity_range=(1e-4, 1e-2))).summary["tuning"]
    assert around["torque_intensity"] == pytest.approx(free["torque_intensity"], rel=0.02)
    above = estimate_log(TRUE, slow_torque, EstimateOptions(
        "smoother", intensity_range=(0.01, 1.0)))
    assert above.summary["tuning"]["likelihood_optimum"] == pytest.approx(0.01)
    assert above.summary["tuning"]["at_search_edge"]
    assert any("edge of its search" in w.message for w in above.summary["warnings"])
    log = tmp_path / "log.csv"
    assert cli("simulate", "--plant", "table1", "--signal", "multisine", "--duration", "2", "--fs",
               "1000",
               "--out", log).code == 0
    out = tmp_path / "est.csv"
    for extra, says in ((["--intensity-range", "1:0.1"], "expected two numbers lo < hi"),
                        (["--intensity-range", "0:1"], "expected a finite number > 0"),
                        (["--intensity-range", "1"], "expected LO:HI"),
                        (["--intensity-range", "1:2", "--torque-intensity", "3"],
                         "bounds the search of torque_intensity 'auto'"),
                        (["--intensity-range", "1:2", "--torque-model", "auto"],
                         "bounds the search of torque_intensity 'auto'")):
        r = cli("estimate", "--plant", "table1", log, "--out", out, *extra)
        assert r.code == 2 and says in r.err, (extra, r.err)  # an option's value: usage
        assert len(r.err.strip().splitlines()) == 1 and not out.exists()
    with pytest.raises(ConfigError, match="expected two numbers lo < hi"):
        EstimateOptions("smoother", intensity_range=[2.0, 2.0])
    assert EstimateOptions("smoother", intensity_range=[1, 2]).intensity_range == (1.0, 2.0)
    jobs = tmp_path / "jobs.toml"  # a jobs file's range: read the same way, named by its file
    jobs.write_text('plant = "table1"\n[estimate]\nintensity_range = [1e-2, 1e-4]\n'
                    '[job.a]\nlog = "a.csv"\n')
    with pytest.raises(ConfigError, match=r"jobs.toml: job 'a': intensity_range: expected two"):
        read_jobs(jobs)
    jobs.write_text(jobs.read_text().replace("[1e-2, 1e-4]", "[1e-4, 1e-2]"))
    assert read_jobs(jobs)[0].estimate.intensity_range == (1e-4, 1e-2)
    # a range wholly above the rig's ceiling: refused by name, not searched
    r = cli("estimate", "--plant", "table1", log, "--out", out, "--intensity-range", "1e12:1e13")
    assert r.code == 3 and r.err.startswith("flexsense estimate: error: intensity_range: 1e+12 "
                                            "to 1e+13 N^2 m^2/s^3 lies above the rig's ceiling")
    assert len(r.err.strip().splitlines()) == 1 and not out.exists()
    # a range of 600 decades (hi / lo overflows: an internal OverflowError before): searched
    # up to the rig's ceiling, its optimum the slow torque's, the default's place its centre
    wide = estimate_log(TRUE, slow_torque, EstimateOptions(
        "smoother", intensity_range=(1e-300, 1e300))).summary["tuning"]
    assert wide["torque_intensity"] == pytest.approx(free["torque_intensity"], rel=0.02)


def test_the_rig_s_ceiling_is_its_largest_torque_within_one_sample():
    """The ceiling in closed form: the motor's torque (k_t times the 99.9th percentile of
    |current|) or, on a log that barely drives the rig, the torque that moves its whole
    inertia by one quantum within one sample — each moving the kind's torque by itself,
    one standard deviation, within one sample (q dt³ / 3 for the integrated random walk)."""
    dt, quantum = 1e-3, 1e-6  # the inertia's torque 1.7e-3 N m, under the drive's 0.02
    design = kalman_design(TRUE, dt)
    context = TuningContext(TRUE, None, None, 1000, dt, np.zeros((3, 1)), False, quantum)
    spec = TorqueSpec("integrated-random-walk")
    current = np.r_[np.linspace(-0.5, 0.5, 9999), 50.0]  # one glitch sample, ignored
    drive = TRUE.actuator.torque_constant * float(np.quantile(np.abs(current), 0.999))
    ceiling = context.ceiling(spec, design, current)
    assert ceiling * dt**3 / 3 == pytest.approx(drive**2, rel=1e-12)
    still = context.ceiling(spec, design, np.zeros(100))
    assert still * dt**3 / 3 == pytest.approx((TRUE.total_inertia * quantum / dt**2) ** 2,
                                              rel=1e-12)
