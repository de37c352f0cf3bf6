"""``flexsense export`` (issue 18): the causal Kalman filter as C99, compiled with the
system's compiler and run on simulated logs against ``SteadyStateKalman`` with the
estimate's causal friction sign. Skipped with a reason when no C compiler is found."""

from __future__ import annotations

import dataclasses
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from flexsense import (
    Actuator,
    EstimateOptions,
    PositionLoop,
    SteadyStateKalman,
    estimate_log,
    log_from_simulation,
    multisine,
    preset,
    simulate,
)
from flexsense.dsp import friction_sign
from flexsense.io import write_log, write_plant
from flexsense.observers import TorqueModel, kalman_design

CC = shutil.which("cc") or shutil.which("gcc")
needs_cc = pytest.mark.skipif(CC is None, reason="no C compiler (cc, gcc) on this machine")
FLAGS = ["-std=c99", "-Wall", "-Wextra", "-pedantic", "-Werror", "-O2"]
#: How near the double module's τ̂_ext comes to the Python filter's on the 100 s logs,
#: relative to its range: the Python side's own rounding, which moves with OpenBLAS's
#: kernel and threads (see test_the_c_module_is_the_python_filter).
AGREEMENT = 3e-9


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    """100 s (100 000 samples) of each rig in its position loop at 5 rad/s, 0.05 N·m
    sin(2t) on the last mass, Coulomb friction on the motor (Table I's)."""
    folder = tmp_path_factory.mktemp("export")
    out = {}
    for name in ("table1", "five-mass"):
        plant = preset(name)
        run = simulate(plant, multisine(100.0, 1000.0, 0.05, (1.0, 30.0)), 1000.0, seed=3,
                       external=np.column_stack([np.zeros((100_000, plant.n_masses - 1)),
                                                 0.05 * np.sin(2.0 * np.arange(100_000) / 1e3)]),
                       loop=PositionLoop.for_plant(plant, velocity_bias=5.0))
        log = log_from_simulation(run)
        path = folder / f"{name}.csv"
        write_log(path, log)
        out[name] = (plant, log, path)
    return out


def _python(plant, log):
    """The reference: SteadyStateKalman (run() equals step() to 1e-12) from rest, with the
    causal friction sign the estimate uses."""
    design = kalman_design(plant, log.dt, model=TorqueModel(kind="double-integrated-random-walk"))
    sign = friction_sign(log.position, log.dt, plant.observer.g_ref, causal=True)
    est = SteadyStateKalman(plant, design).run(log.current, log.position, sign)
    return est.tau_ext[:, 0], sign


def _compiled(cli, folder: Path, *argv, module: str = "flexsense_est.c") -> Path:
    """The module of ``export *argv --harness`` compiled with its harness (no warning)."""
    r = cli("export", *argv, "--harness", "--out", folder)
    assert r.code == 0, r.err
    exe = folder / "harness"
    done = subprocess.run([CC, *FLAGS, "-o", str(exe), str(folder / "flexsense_harness.c"),
                           str(folder / module)], capture_output=True, text=True)
    assert done.returncode == 0 and done.stderr == "", done.stderr
    return exe


def _run(exe: Path, log_path: Path) -> np.ndarray:
    with open(log_path) as f:
        done = subprocess.run([str(exe)], stdin=f, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    return np.loadtxt(done.stdout.splitlines()[1:], delimiter=",")

@needs_cc
@pytest.mark.parametrize("name, real, bound", [
    ("table1", "double", AGREEMENT), ("five-mass", "double", AGREEMENT),
    ("table1", "float", 1e-4), ("five-mass", "float", 1e-4),
])
def test_the_c_module_is_the_python_filter(cli, logs, tmp_path, name, real, bound):
    """Max |τ̂_ext(C) − τ̂_ext(Python)| over 100 000 samples, relative to max |τ̂_ext|.
    In double it is the Python side's own rounding, which moves with OpenBLAS's kernel and
    threads (the motor turns 500 rad, and the states' rounding at that angle reaches the
    torque through the gains): measured 3.1e-10 / 2.7e-10 (Table I / 5-mass) with two
    threads, 1.2e-9 / 2.3e-9 with the suite's one, 4.6e-10 / 9.9e-10 on another machine;
    :data:`AGREEMENT` holds each. In float 3.4e-5 and 5.8e-5 (goal 1e-4). The friction sign
    agrees on every sample."""
    plant, log, path = logs[name]
    c = _run(_compiled(cli, tmp_path, "--plant", name, "--fs", "1000", "--float", real), path)
    assert c.shape == (log.n_samples, 8) and not c[:, 7].any()  # no sample skipped
    tau, sign = _python(plant, log)
    np.testing.assert_array_equal(c[:, 5], sign)
    assert np.max(np.abs(c[:, 1] - tau)) / np.max(np.abs(tau)) < bound
    assert np.allclose(c[:, 3] - c[:, 1], c[0, 3] - c[0, 1])  # the constant 2σ band


@needs_cc
def test_the_header_says_where_its_constants_come_from(cli, tmp_path):
    plant_file = tmp_path / "rig.toml"
    plant_file.write_text("[actuator]\ninertia = 2.09e-5\ntorque_constant = 0.1\n"
                          "coulomb_friction = 0.002\n[chain]\ninertias = [1e-5, 1e-5]\n"
                          "stiffness = 1.2\ndamping = 0.004\n")
    r = cli("export", "--plant", plant_file, "--fs", "2000", "--torque-intensity", "3",
            "--out", tmp_path / "c")
    assert r.code == 0, r.err
    header = (tmp_path / "c" / "flexsense_est.h").read_text()
    for text in ("rig.toml (sha256 ", "flexsense: ", "sampling: 2000 Hz",
                 "intensity 3", "no malloc, no libm"):
        assert text in header, text
    source = (tmp_path / "c" / "flexsense_est.c").read_text()
    assert "malloc" not in source and "#include <math.h>" not in source


@pytest.mark.parametrize("argv, code, want", [
    (("--method", "smoother"), 2, "invalid choice: 'smoother'"),
    (("--float", "half"), 2, "invalid choice"),
    (("--ext-mass", "7"), 3, "mass 7 does not exist"),
    (("--fs", "0"), 2, "--fs"),
    (("--limit", "-1"), 2, "--limit"),
    (("--torque-model", "harmonic:3141.592653589793"), 3, "is not observable"),  # at Nyquist
    (("--torque-intensity", "auto"), 2, "--torque-intensity auto: expected --log"),
    (("--current-noise", "auto"), 2, "--current-noise auto: expected --log"),
    (("--method", "dob", "--log", "x.csv"), 2, "nothing to tune on a log"),
])
def test_bad_exports_write_nothing(cli, tmp_path, argv, code, want):
    out = tmp_path / "c"
    r = cli("export", "--plant", "table1", "--fs", "1000", *argv, "--out", out)
    assert r.code == code and want in r.err, r.err
    assert len(r.err.strip().splitlines()) == 1
    assert not out.exists()


@needs_cc
def test_a_wrapping_position_is_unwrapped(cli, logs, tmp_path):
    """The drive reports its angle in [−π, π) (``--wrap 2π``): the module's estimate is
    the unwrapped log's to :data:`AGREEMENT` of its range (the unwrapped angle differs from
    the log's by the rounding of the added turns)."""
    plant, log, _ = logs["table1"]
    span = 2 * np.pi
    wrapped = np.mod(log.position + np.pi, span) - np.pi
    assert np.max(np.abs(np.diff(wrapped))) > np.pi  # it does wrap
    path = tmp_path / "wrapped.csv"
    path.write_text("current,position\n" + "\n".join(
        f"{i!r},{p!r}" for i, p in zip(log.current.tolist(), wrapped.tolist())) + "\n")
    c = _run(_compiled(cli, tmp_path / "c", "--plant", "table1", "--fs", "1000", "--wrap",
                       repr(span)), path)
    tau, _ = _python(plant, log)
    assert np.max(np.abs(c[:, 0] - tau)) / np.max(np.abs(tau)) < AGREEMENT


@needs_cc
@pytest.mark.parametrize("method, real, bound", [
    ("dob", "double", 1e-11), ("dob", "float", 5e-6),
    ("paper", "double", 5e-8), ("paper", "float", 4e-4),
])
def test_the_paper_observers_exported(cli, logs, tmp_path, method, real, bound):
    """``--method dob``: the velocity's proper derivative, the disturbance observer and the
    reflected-torque observer as PaperEstimator steps them; ``--method paper`` the chain
    observer to τ̂_ext too. Max difference of each output to the Python's, relative to its
    range, on a Table I log: velocity, d̂, τ̂_ref below 3e-12 in double and 9e-7 in float;
    τ̂_ext 3.0e-9 and 2.2e-5 (its second derivatives of positions amplify the rounding —
    the Python's of absolute angles, up to 500 rad here, more than the C's near its base:
    the difference grows along the log). On the 5-mass log held here, τ̂_ext measured
    2.6e-8 in double and 2.5e-4 in float (the issue's 1e-4 is the Kalman filter's goal;
    the chain's second derivatives in float do not meet it)."""
    from flexsense.observers import PaperEstimator

    plant, log, path = logs["five-mass"]
    c = _run(_compiled(cli, tmp_path, "--plant", "five-mass", "--fs", "1000", "--method", method,
                       "--float", real, module="flexsense_obs.c"), path)
    est = PaperEstimator(plant, log.dt).run(log.current, log.position)
    outputs = [est.velocity, est.disturbance, est.tau_ref] + [est.tau_ext] * (method == "paper")
    for j, ref in enumerate(outputs):
        limit = bound if j == 3 else min(bound, 1e-11 if real == "double" else 5e-6)
        assert np.max(np.abs(c[:, j + 1] - ref)) / np.max(np.abs(ref)) < limit, j
    if method == "dob":
        assert np.all(c[:, 4] == 0)


@needs_cc
def test_the_harness_refuses_a_log_of_another_rate(cli, logs, tmp_path):
    """A module designed for 2 kHz on a 1 kHz log: the harness stops at row 3 with one
    line (exit 3) instead of estimating with the wrong discretisation."""
    _, _, path = logs["table1"]
    exe = _compiled(cli, tmp_path, "--plant", "table1", "--fs", "2000")
    with open(path) as f:
        run = subprocess.run([str(exe)], stdin=f, capture_output=True, text=True)
    assert run.returncode == 3
    assert run.stderr.strip() == ("row 3: sampled every 0.001 s, the module was designed for "
                                  "0.0005 s (export it with --fs for this log's rate)")


@needs_cc
def test_the_estimate_saturates_and_the_filter_does_not(cli, logs, tmp_path):
    """``--limit 0.04`` N·m, 80 % of the torque's amplitude: the module's τ̂_ext is the Python's
    through ``numpy.clip`` to :data:`AGREEMENT` of its range (the state is not clipped, so
    the estimate leaves the limit with the torque), ``saturated`` set on exactly the samples
    beyond it (those within that of the limit aside), the bounds clipped too."""
    plant, log, path = logs["table1"]
    tau, _ = _python(plant, log)
    limit = 0.04
    c = _run(_compiled(cli, tmp_path, "--plant", "table1", "--fs", "1000", "--limit",
                       repr(limit)), path)
    span = np.max(np.abs(tau))
    assert np.max(np.abs(c[:, 1] - np.clip(tau, -limit, limit))) / span < AGREEMENT
    clear = np.abs(np.abs(tau) - limit) > AGREEMENT * span
    beyond = np.abs(tau) > limit
    assert 0.2 < beyond.mean() < 0.6  # it does saturate, and recovers (a sine: 41 %)
    np.testing.assert_array_equal(c[clear, 6] == 1, beyond[clear])
    assert np.all(np.abs(c[:, 2:4]) <= limit * (1 + 1e-12))


@pytest.fixture(scope="module")
def slow_log(tmp_path_factory):
    """30 s of Table I at 1 rad/s, 0.05 N·m sin(2t) on the last mass: a log on which the
    intensity's likelihood is adopted (it gains 0.02 per sample over the default)."""
    plant = preset("table1")
    n = 30_000
    run = simulate(plant, multisine(30.0, 1000.0, 0.05, (1.0, 30.0)), 1000.0, seed=4,
                   external=np.column_stack([np.zeros((n, 2)), 0.05 * np.sin(2e-3 * np.arange(n))]),
                   loop=PositionLoop.for_plant(plant, velocity_bias=1.0))
    path = tmp_path_factory.mktemp("slow") / "slow.csv"
    log = log_from_simulation(run)
    write_log(path, log)
    return plant, log, path


@needs_cc
def test_the_design_tuned_on_a_log_is_exported_in_one_command(cli, slow_log, tmp_path):
    """``export --log``: the module runs the design ``estimate --method kalman`` runs on
    that log (its rate, the encoder quantum it reads, the intensity its likelihood
    adopts): the C estimate is ``SteadyStateKalman`` with :attr:`Estimate.design` to 1e-9
    of its range, and that design is not the untuned default (the header says where its
    intensity came from)."""
    from flexsense import EstimateOptions, estimate_log

    plant, log, path = slow_log
    exe = _compiled(cli, tmp_path, "--plant", "table1", "--log", path)
    est = estimate_log(plant, log, EstimateOptions("kalman"))
    tuning = est.summary["tuning"]
    assert tuning["source"] == "likelihood"
    header = (tmp_path / "flexsense_est.h").read_text()
    assert f"intensity {tuning['torque_intensity']:g} (likelihood)" in header
    assert "sampling: 1000 Hz (the log's)" in header and "slow.csv (sha256 " in header
    sign = friction_sign(log.position, log.dt, plant.observer.g_ref, causal=True)
    tau = SteadyStateKalman(plant, est.design).run(log.current, log.position, sign).tau_ext[:, 0]
    c = _run(exe, path)
    assert np.max(np.abs(c[:, 1] - tau)) / np.max(np.abs(tau)) < 1e-9
    untuned = kalman_design(plant, log.dt, model=TorqueModel(kind="double-integrated-random-walk"),
                            encoder_resolution=est.summary["encoder_quantum"]["value"])
    other = SteadyStateKalman(plant, untuned).run(log.current, log.position, sign).tau_ext[:, 0]
    assert np.max(np.abs(other - tau)) / np.max(np.abs(tau)) > 1e-3  # the tuning reached C


@needs_cc
def test_a_viscous_friction_per_direction_is_exported_as_its_mean_and_said(cli, slow_log,
                                                                          tmp_path):
    """The estimate gives the part ``−ΔB_m |θ̇_m|`` as a known torque on the motor, an
    input the module does not take: ``export --log`` drops it (the gains do not depend on
    B) and says so; the C estimate is ``SteadyStateKalman`` of that design to 1e-9."""
    plant, log, path = slow_log
    a = plant.actuator
    act = Actuator.with_directions(a.inertia, a.torque_constant, coulomb=a.coulomb_friction,
                                   viscous=(1.6 * a.viscous_friction, 0.4 * a.viscous_friction))
    asym = dataclasses.replace(plant, actuator=act)
    write_plant(tmp_path / "asym.toml", asym)
    r = cli("export", "--plant", tmp_path / "asym.toml", "--log", path, "--harness", "--out",
            tmp_path / "c")
    assert r.code == 0, r.err
    assert ("warning: model: the exported module does not model the direction-dependent "
            "viscous friction (B_m+ = ") in r.err
    exe = _compiled(cli, tmp_path / "c", "--plant", tmp_path / "asym.toml", "--log", path)
    design = estimate_log(asym, log, EstimateOptions("kalman")).design
    assert design is not None and design.loads == (0,)
    mean = dataclasses.replace(design, b=np.delete(design.b, 2, axis=1), loads=())
    sign = friction_sign(log.position, log.dt, plant.observer.g_ref, causal=True)
    tau = SteadyStateKalman(asym, mean).run(log.current, log.position, sign).tau_ext[:, 0]
    c = _run(exe, path)
    assert np.max(np.abs(c[:, 1] - tau)) / np.max(np.abs(tau)) < 1e-9


def test_a_log_of_another_rate_than_fs_is_refused(cli, slow_log, tmp_path):
    _, _, path = slow_log
    r = cli("export", "--plant", "table1", "--log", path, "--fs", "2000", "--out", tmp_path / "c")
    assert r.code == 3 and "is sampled at 1000 Hz, found --fs 2000" in r.err, r.err
    assert len(r.err.strip().splitlines()) == 1 and not (tmp_path / "c").exists()


def test_a_log_whose_design_the_module_cannot_take_is_refused(cli, slow_log, tmp_path):
    """A chain encoder in the log (``position_3``) makes a design with two measurements,
    which the module's step does not take: exit 3, one line, nothing written."""
    _, log, _ = slow_log
    path = tmp_path / "two.csv"
    path.write_text("time,current,position,position_3\n" + "\n".join(
        f"{t!r},{i!r},{p!r},{p!r}" for t, i, p in zip(log.time[:3000].tolist(),
                                                   log.current[:3000].tolist(),
                                                   log.position[:3000].tolist())) + "\n")
    r = cli("export", "--plant", "table1", "--log", path, "--out", tmp_path / "c")
    assert r.code == 3 and "takes the motor's encoder alone" in r.err, r.err
    assert not (tmp_path / "c").exists()


@needs_cc
@pytest.mark.parametrize("real", ["double", "float"])
def test_a_bad_sample_is_skipped_and_the_module_comes_back(cli, logs, tmp_path, real):
    """A NaN current at 20 s, an Inf position at 40 s, a current of 1e300 at 60 s and a
    position of 1e999 (Inf once read) at 80 s: each sample is skipped (``skipped`` set on
    exactly those four), the state predicted from the last good input, and the estimate
    comes back to the clean log's: relative to its range, in double within 1.3e-6 over the
    second after each bad sample and 3e-9 over the next (a missed position is the slowest
    to fade); in float within 1.1e-5 of the clean float run (its rounding, which a
    perturbation sets on another path). Without the skip one NaN made every later sample
    NaN. Compiled with ASan and UBSan where the
    compiler has them (no report)."""
    plant, log, path = logs["table1"]
    lines = path.read_text().splitlines()
    head = lines[0].split(",")
    ci, cp = head.index("current"), head.index("position")
    bad = {20_000: (ci, "nan"), 40_000: (cp, "inf"), 60_000: (ci, "1e300"), 80_000: (cp, "1e999")}
    for row, (col, text) in bad.items():
        cells = lines[row + 1].split(",")
        cells[col] = text
        lines[row + 1] = ",".join(cells)
    dirty = tmp_path / "dirty.csv"
    dirty.write_text("\n".join(lines) + "\n")
    exe = _compiled(cli, tmp_path, "--plant", "table1", "--fs", "1000", "--float", real)
    clean, got = _run(exe, path), _run(exe, dirty)
    assert np.flatnonzero(got[:, 7]).tolist() == sorted(bad)
    assert np.all(np.isfinite(got[:, 1:5]))
    span = np.max(np.abs(clean[:, 1]))
    first, second = {"double": (2e-6, 1e-8), "float": (2e-5, 2e-5)}[real]
    for row in bad:
        one = np.abs(got[row + 1000:row + 2000, 1] - clean[row + 1000:row + 2000, 1])
        two = np.abs(got[row + 2000:row + 3000, 1] - clean[row + 2000:row + 3000, 1])
        assert np.max(one) / span < first and np.max(two) / span < second, row
    sanitized = [CC, "-std=c99", "-O1", "-g", "-fsanitize=address,undefined",
                 "-fno-sanitize-recover=all", "-o", str(tmp_path / "asan"),
                 str(tmp_path / "flexsense_harness.c"), str(tmp_path / "flexsense_est.c")]
    if subprocess.run(sanitized, capture_output=True).returncode != 0:
        pytest.skip("the compiler has no -fsanitize=address,undefined")
    with open(dirty) as f:
        run = subprocess.run([str(tmp_path / "asan")], stdin=f, capture_output=True, text=True)
    assert run.returncode == 0 and "runtime error" not in run.stderr, run.stderr[-2000:]


@needs_cc
@pytest.mark.parametrize("cell, want", [
    ("0.0123abc", "position is not a number: '0.0123abc'"),
    ("0x10", "position is not a number: '0x10'"),
])
def test_the_harness_reads_a_number_and_nothing_else(cli, logs, tmp_path, cell, want):
    _, _, path = logs["table1"]
    lines = path.read_text().splitlines()[:20]
    head = lines[0].split(",")
    cells = lines[5].split(",")
    cells[head.index("position")] = cell
    lines[5] = ",".join(cells)
    log = tmp_path / "bad.csv"
    log.write_text("\n".join(lines) + "\n")
    exe = _compiled(cli, tmp_path, "--plant", "table1", "--fs", "1000")
    with open(log) as f:
        run = subprocess.run([str(exe)], stdin=f, capture_output=True, text=True)
    assert run.returncode == 3 and run.stderr.strip() == f"row 6: {want}"


@needs_cc
def test_the_harness_checks_the_rate_on_every_row_and_reads_past_a_bom(cli, logs, tmp_path):
    """100 missing rows after row 500 (the rate was checked at row 3 only), and a UTF-8
    byte-order mark before the header (it hid the time column)."""
    _, _, path = logs["table1"]
    lines = path.read_text().splitlines()[:1000]
    gap = tmp_path / "gap.csv"
    gap.write_text("\ufeff" + "\n".join(lines[:500] + lines[600:]) + "\n", encoding="utf-8")
    exe = _compiled(cli, tmp_path, "--plant", "table1", "--fs", "1000")
    with open(gap) as f:
        run = subprocess.run([str(exe)], stdin=f, capture_output=True, text=True)
    assert run.returncode == 3 and run.stderr.startswith("row 501: sampled every 0.101 s"), \
        run.stderr


@needs_cc
def test_the_harness_refuses_a_log_of_the_input_the_module_was_not_designed_for(
        cli, logs, tmp_path):
    """A torque log through a current-designed module ran (the torque read as amperes)."""
    _, _, path = logs["table1"]
    lines = path.read_text().splitlines()[:50]
    lines[0] = lines[0].replace("current", "torque")
    log = tmp_path / "torque.csv"
    log.write_text("\n".join(lines) + "\n")
    exe = _compiled(cli, tmp_path, "--plant", "table1", "--fs", "1000")
    with open(log) as f:
        run = subprocess.run([str(exe)], stdin=f, capture_output=True, text=True)
    assert run.returncode == 3 and run.stderr.strip() == (
        "row 1: the module takes the motor's current, the log has its torque (export it "
        "with --torque-input)")


@needs_cc
def test_the_paper_observers_skip_a_bad_sample_too(cli, logs, tmp_path):
    """``--method dob`` with a NaN current at 20 s and a position of 1e300 at 40 s: exactly
    those two samples are skipped (the filters held, the last good outputs given again),
    every output stays finite, and the disturbance estimate is back within 1e-9 of the
    clean log's (relative to its range) a second later (its observer's 10 ms time
    constant)."""
    _, _, path = logs["table1"]
    lines = path.read_text().splitlines()
    head = lines[0].split(",")
    for row, col, text in ((20_000, "current", "nan"), (40_000, "position", "1e300")):
        cells = lines[row + 1].split(",")
        cells[head.index(col)] = text
        lines[row + 1] = ",".join(cells)
    dirty = tmp_path / "dirty.csv"
    dirty.write_text("\n".join(lines) + "\n")
    exe = _compiled(cli, tmp_path, "--plant", "table1", "--fs", "1000", "--method", "dob",
                    module="flexsense_obs.c")
    clean, got = _run(exe, path), _run(exe, dirty)
    assert np.flatnonzero(got[:, 6]).tolist() == [20_000, 40_000]
    assert np.all(np.isfinite(got[:, 1:4]))
    span = np.max(np.abs(clean[:, 2]))
    for row in (20_000, 40_000):
        after = slice(row + 1000, row + 2000)
        assert np.max(np.abs(got[after, 2] - clean[after, 2])) / span < 1e-9, row
