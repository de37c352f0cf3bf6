"""The output-error chain fit on the plant real rigs have (issue 14, Deliver 3): friction to
the frame (viscous and Coulomb) on every mass, direction-dependent motor friction, gears,
extra encoders and shaft-torque transducers as further outputs, and ``--free``. Each case
starts from k at half the truth and is checked against the simulator's ground truth."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from flexsense import (
    Actuator,
    Chain,
    PositionLoop,
    identify_chain_model,
    log_from_simulation,
    multisine,
    preset,
    simulate,
)
from flexsense.io import write_log, write_plant

BASE = preset("table1")
ACT = BASE.actuator
#: asymmetric motor friction, viscous and Coulomb friction to the frame on every mass
REAL = Actuator.with_directions(ACT.inertia, ACT.torque_constant,
                                viscous=(0.8 * ACT.viscous_friction, 1.25 * ACT.viscous_friction),
                                coulomb=(0.8 * ACT.coulomb_friction, 1.3 * ACT.coulomb_friction))
TRUE = dataclasses.replace(BASE, actuator=REAL, chain=Chain(
    BASE.chain.inertias, 1.2, 0.004, ground_damping=(1.6e-4, 1.8e-4, 2e-4),
    ground_coulomb=(2e-3, 3e-3, 2.5e-3)))
GEARED = dataclasses.replace(BASE, chain=Chain(BASE.chain.inertias, 1.2, 0.004,
                                               gear_ratios=(1.0, 4.0, 1.0)))


def _half(plant, **changes):
    chain = dataclasses.replace(plant.chain, stiffness=tuple(0.5 * k for k in plant.chain.stiffness),
                                **changes)
    return dataclasses.replace(plant, chain=chain)


def _errors(result, truth, name):
    return np.abs(np.asarray(result.parameters[name]) / np.asarray(getattr(truth.chain, name)) - 1)


@pytest.fixture(scope="module")
def real_log():
    """12 s broadband (1–300 rad/s) around 20 rad/s, the first 3 s dropped."""
    run = simulate(TRUE, multisine(12.0, 1000.0, 0.3, (1.0, 300.0)), 1000.0, seed=1,
                   loop=PositionLoop.for_plant(TRUE, velocity_bias=20.0))
    return log_from_simulation(run, sensors=("position_3", "shaft_torque_2"))[3000:]


def _without(log, *names):
    return dataclasses.replace(log, sensors={k: v for k, v in log.sensors.items()
                                             if k not in names})


def test_per_spring_with_friction_to_the_frame_and_asymmetric_motor_friction(real_log):
    """Measured: motor encoder only, k within 0.48 %, c within 3.4 % (the issue: 1 % and
    10 %); with an encoder on mass 3, k within 0.19 % (the issue: 0.3 %)."""
    motor_only = identify_chain_model(_half(TRUE), _without(real_log, "position_3",
                                                            "shaft_torque_2"), per_spring=True)
    assert _errors(motor_only, TRUE, "stiffness").max() < 0.0075
    assert _errors(motor_only, TRUE, "damping").max() < 0.05
    assert any("taken from the plant: ground_damping, inertias, ground_coulomb" in n.message
               for n in motor_only.notes if n.code == "unknowns")
    encoder = identify_chain_model(_half(TRUE), _without(real_log, "shaft_torque_2"),
                                   per_spring=True)
    assert _errors(encoder, TRUE, "stiffness").max() < 0.0025
    assert encoder.details["fit_position_3"] > 99.0
    assert any("outputs fitted beside the reflected torque: position_3" in n.message
               for n in encoder.notes if n.code == "outputs")


def test_ground_damping_is_identified_where_the_sensors_determine_it(real_log, cli, tmp_path):
    """One scale on the ground dampings' profile from the motor's data: measured 0.007 %.
    One per mass needs sensors inside the chain: from the motor's data alone its standard
    error is hundreds of times its value (refused, exit 4; the fit had stalled with k_3
    −89 % ± 0.7 %); with an encoder on mass 3 and a transducer on spring 2, within 0.42 %."""
    start = _half(TRUE, ground_damping=tuple(2 * g for g in TRUE.chain.ground_damping))
    free = ("stiffness", "damping", "ground_damping")
    motor_only = _without(real_log, "position_3", "shaft_torque_2")
    uniform = identify_chain_model(start, motor_only, free=free)
    assert _errors(uniform, TRUE, "ground_damping").max() < 1e-3
    assert uniform.plant.chain.ground_damping == pytest.approx(TRUE.chain.ground_damping,
                                                               rel=1e-3)
    plant, path = tmp_path / "p.toml", tmp_path / "run.csv"
    write_plant(plant, start)
    write_log(path, motor_only)
    r = cli("identify", "chain", "--plant", plant, path, "--method", "model", "--per-spring",
            "--free", "stiffness,damping,ground_damping", "--out", tmp_path / "out.toml")
    assert r.code == 4 and "the log does not determine ground_damping" in r.err, r.err
    assert len(r.err.strip().splitlines()) == 1 and not (tmp_path / "out.toml").exists()
    sensed = identify_chain_model(start, real_log, free=free, per_spring=True)
    assert _errors(sensed, TRUE, "ground_damping").max() < 0.008
    assert _errors(sensed, TRUE, "stiffness").max() < 0.004


def test_the_inertias_can_be_free(real_log):
    """Started 30 % heavy: one scale on the inertias, measured 0.117 % (k 0.0007 %; 0.037 %
    when the band followed the start's resonances, 489 rad/s, rather than the log's 628)."""
    start = _half(TRUE, inertias=tuple(1.3 * j for j in TRUE.chain.inertias))
    got = identify_chain_model(start, _without(real_log, "position_3", "shaft_torque_2"),
                               free=("stiffness", "damping", "inertias"))
    assert _errors(got, TRUE, "inertias").max() < 2e-3
    assert _errors(got, TRUE, "stiffness").max() < 1e-3


def test_per_spring_behind_a_gear_with_an_encoder_behind_it():
    """1:4 stage at spring 2, encoder on mass 3, 80 rad/s: measured k within 0.80 %, c
    within 8.6 % (the issue: 1 % and 10 %). Without the sensor behind the gear the motor
    encoder's quantum biases spring 2, and its interval widens to hold the truth
    (``tests/test_gears.py``)."""
    run = simulate(GEARED, multisine(15.0, 1000.0, 0.3, (1.0, 300.0)), 1000.0, seed=1,
                   loop=PositionLoop.for_plant(GEARED, velocity_bias=80.0))
    log = log_from_simulation(run, sensors=("position_3",))[3000:]
    got = identify_chain_model(_half(GEARED), log, per_spring=True)
    assert _errors(got, GEARED, "stiffness").max() < 0.01
    assert _errors(got, GEARED, "damping").max() < 0.10
    blind = identify_chain_model(_half(GEARED), _without(log, "position_3"), per_spring=True)
    k2, s2 = blind.parameters["stiffness"][1], blind.stderr["stiffness"][1]
    assert abs(k2 - GEARED.chain.stiffness[1]) < 2 * s2


def test_bad_free_lists_are_refused(cli, tmp_path, real_log):
    plant, path = tmp_path / "p.toml", tmp_path / "run.csv"
    write_plant(plant, TRUE)
    write_log(path, real_log[:2000])
    cases = (
        (["--method", "model", "--free", "stiffness,ground_coulomb"],
         "free: expected names among stiffness, damping, ground_damping, inertias (or name_i "
         "for element i), found 'ground_coulomb' (the Coulomb friction to the frame is taken "
         "from the plant"),
        (["--method", "model", "--free", "stiffness,stiffness_2"],
         "free: 'stiffness_2' and 'stiffness' both given"),
        (["--method", "model", "--free", "stiffness_4"], "free: 'stiffness_4': the chain has 3 "
                                                         "springs"),
        (["--method", "model", "--free", "stiffness_0"], "found 'stiffness_0'"),
        (["--method", "model", "--free", "stiffness,stiffness"], "free: each name once"),
        (["--method", "model", "--free", "mass"], "found 'mass'"),
        (["--method", "corrected", "--free", "stiffness,damping,inertias"],
         "--free needs --method model"),
    )
    for extra, message in cases:
        r = cli("identify", "chain", "--plant", plant, path, *extra, "--out", tmp_path / "o.toml")
        # the option's own form is a usage error (2); a name the plant lacks, the plant's (3)
        assert r.code == (3 if "the chain has" in message else 2) and message in r.err, \
            (extra, r.err)
        assert len(r.err.strip().splitlines()) == 1 and not (tmp_path / "o.toml").exists()


def test_one_spring_alone_and_a_log_without_a_motor_encoder(real_log, cli, tmp_path):
    """``--free stiffness_3,damping_3``: the other springs as the plant has them (here the
    truth), measured k_3 −0.14 %. Without the motor's encoder, anchored at mass 1's (an
    exact encoder here): springs 2 and 3 from the twist of mass 3 and the torque of spring
    2 (measured k_2 +0.09 %, k_3 −0.06 %); spring 1, upstream of the anchor, refused by
    name; the actuator's identification refused (it needs the motor's encoder)."""
    start = dataclasses.replace(TRUE, chain=dataclasses.replace(TRUE.chain,
                                                                stiffness=(1.2, 1.2, 0.6)))
    motor = _without(real_log, "position_3", "shaft_torque_2")
    got = identify_chain_model(start, motor, free=("stiffness_3", "damping_3"))
    assert got.parameters["stiffness"][:2] == (1.2, 1.2)
    assert got.parameters["stiffness"][2] == pytest.approx(1.2, rel=3e-3)
    assert np.isnan(got.stderr["stiffness"][0]) and got.stderr["stiffness"][2] > 0
    anchored = dataclasses.replace(run := real_log, position=None, sensors={
        **run.sensors, "position_1": run.truth["true_theta_1"]})
    plant, path = tmp_path / "p.toml", tmp_path / "run.csv"
    write_plant(plant, _half(TRUE))
    write_log(path, anchored)
    r = cli("identify", "chain", "--plant", plant, path, "--method", "model", "--per-spring",
            "--free", "stiffness_2,stiffness_3,damping_2,damping_3", "--json")
    assert r.code == 0, r.err
    doc = json.loads(r.out)
    assert doc["parameters"]["stiffness"][0] == 0.6  # upstream of the anchor: as given
    assert doc["parameters"]["stiffness"][1:] == pytest.approx([1.2, 1.2], rel=3e-3)
    assert any(n["code"] == "anchor" and "anchored at the encoder of mass 1" in n["message"]
               for n in doc["notes"])
    # the frequency response from the current to the anchor's encoder checks the whole
    # plant: spring 1, upstream and taken as given at half its value, makes it wrong
    frf = next(c for c in doc["diagnostics"]["checks"] if c["name"] == "frf_agreement")
    assert frf["status"] == "warning" and "warning: frf_agreement" in r.err
    r = cli("identify", "chain", "--plant", plant, path, "--method", "model",
            "--free", "stiffness_1")
    assert r.code == 4 and "stiffness_1: it is upstream of the first encoder" in r.err
    r = cli("identify", "actuator", "--plant", plant, path)
    assert r.code == 3 and "needs the motor's encoder" in r.err


def test_a_batch_job_takes_free(tmp_path, real_log):
    from flexsense.pipeline import read_jobs  # the jobs file's identify-chain table

    path = tmp_path / "run.csv"
    write_log(path, real_log[:2000])
    jobs = tmp_path / "jobs.toml"
    jobs.write_text(f'plant = "table1"\nsteps = ["identify-chain"]\n[identify-chain]\n'
                    f'method = "model"\nfree = ["inertias", "stiffness"]\n'
                    f'[job.a]\nlog = "{path}"\n')
    (job,) = read_jobs(jobs)
    assert job.identify_chain.free == ("stiffness", "inertias")
    assert json.loads(json.dumps(job.identify_chain.to_dict()))["free"] == ["stiffness",
                                                                             "inertias"]
