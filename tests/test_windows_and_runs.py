"""More data per fit (issue 15, Deliver 3): several logs in one actuator fit, and a time
window of a log (``--window T0:T1``)."""

from __future__ import annotations

import dataclasses
import json

import pytest

from flexsense import (
    Actuator,
    Plant,
    PositionLoop,
    identify_actuator,
    log_from_simulation,
    multisine,
    preset,
    simulate,
)
from flexsense.errors import ConfigError, DataError, IdentificationError
from flexsense.io import Window, windowed, write_log, write_plant

#: Table I's motor with friction 30 % higher forwards (viscous) and 25 % backwards (Coulomb)
TRUE = Plant(Actuator.with_directions(2.09e-5, 0.0406, viscous=(6.5e-5, 5e-5),
                                      coulomb=(2e-3, 2.5e-3)))
NOMINAL = Plant(Actuator(2.09e-5, 0.0406))


def _one_way(speed: float, seed: int):
    run = simulate(TRUE, multisine(10.0, 1000.0, 0.3, (2.0, 100.0)), 1000.0, seed=seed,
                   loop=PositionLoop.for_plant(TRUE, velocity_bias=speed))
    return log_from_simulation(run, source=f"<{speed:+g} rad/s>")[1000:]


@pytest.fixture(scope="module")
def two_ways():
    return _one_way(40.0, 1), _one_way(-40.0, 2)


def test_two_one_directional_runs_give_the_friction_both_ways(two_ways):
    """Each run alone moves one way at 13–86 rad/s (refused per direction); together,
    measured J +0.009 %, B_m± +2.3 % / +0.8 %, F_c± −4.7 % / −0.4 % (within one direction
    the Coulomb and viscous terms are told apart by the speed's variation only)."""
    forward, backward = two_ways
    for alone in two_ways:
        with pytest.raises(IdentificationError, match="the motor moves in the (positive|negative) "
                                                      "direction in"):
            identify_actuator(NOMINAL, alone, friction="asymmetric")
    got = identify_actuator(NOMINAL, [forward, backward], friction="asymmetric")
    act = TRUE.actuator
    assert got.parameters["inertia"] == pytest.approx(act.inertia, rel=5e-4)
    v, f = got.parameters["viscous_friction"], got.parameters["coulomb_friction"]
    assert v.positive == pytest.approx(act.viscous.positive, rel=0.05)
    assert v.negative == pytest.approx(act.viscous.negative, rel=0.05)
    assert f.positive == pytest.approx(act.coulomb.positive, rel=0.08)
    assert f.negative == pytest.approx(act.coulomb.negative, rel=0.08)
    assert any(n.code == "logs" and "2 logs fitted together" in n.message for n in got.notes)


def test_the_cli_fits_several_logs_and_refuses_mixed_rates(two_ways, cli, tmp_path):
    plant = tmp_path / "p.toml"
    write_plant(plant, NOMINAL)
    paths = [tmp_path / "fwd.csv", tmp_path / "back.csv"]
    for path, log in zip(paths, two_ways):
        write_log(path, log)
    r = cli("identify", "actuator", "--plant", plant, *paths, "--friction", "asymmetric",
            "--json")
    assert r.code == 0, r.err
    doc = json.loads(r.out)
    assert doc["parameters"]["viscous_friction"]["negative"] == pytest.approx(5e-5, rel=0.05)
    slow = dataclasses.replace(two_ways[1], time=two_ways[1].time * 2.0)
    write_log(paths[1], slow)
    r = cli("identify", "actuator", "--plant", plant, *paths, "--out", tmp_path / "o.toml")
    assert r.code == 3 and "logs fitted together need one rate" in r.err
    assert len(r.err.strip().splitlines()) == 1 and not (tmp_path / "o.toml").exists()


def test_a_window_is_the_rows_in_it(two_ways, cli, tmp_path):
    log = two_ways[0]
    t0 = float(log.time[0])
    part = windowed(log, Window(t0 + 2.0, t0 + 6.0))
    assert part.n_samples == 4001 and part.time[0] == pytest.approx(t0 + 2.0)
    # one direction: the Coulomb friction is a constant, the offset is left out
    direct = identify_actuator(NOMINAL, log[2000:6001], offset=False)
    got = identify_actuator(NOMINAL, part, offset=False).parameters
    for name, value in direct.parameters.items():  # to rounding (the solver's own)
        assert got[name] == pytest.approx(value, rel=1e-12)
    plant, path = tmp_path / "p.toml", tmp_path / "run.csv"
    write_plant(plant, NOMINAL)
    write_log(path, log)
    r = cli("identify", "actuator", "--plant", plant, path, "--no-offset", "--window",
            f"{t0 + 2.0}:{t0 + 6.0}", "--json")
    assert r.code == 0, r.err
    assert json.loads(r.out)["parameters"]["inertia"] == pytest.approx(
        direct.parameters["inertia"], rel=1e-12)
    for text, code, message in ((f"{t0 + 100}:{t0 + 200}", 3, "is outside the log"),
                                (f"{t0}:{t0 + 0.05}", 3, "is too short for the log"),
                                ("5:2", 2, "expected T0:T1 with T0 < T1"),
                                ("later", 2, "expected T0:T1 in seconds")):
        r = cli("identify", "actuator", "--plant", plant, path, "--window", text,
                "--out", tmp_path / "o.toml")
        assert r.code == code and message in r.err, (text, r.err)
        assert not (tmp_path / "o.toml").exists()


def test_window_and_runs_refuse_what_they_cannot_do(two_ways):
    with pytest.raises(ConfigError, match="T0 < T1"):
        Window(3.0, 3.0)
    with pytest.raises(DataError, match="outside the log"):
        windowed(two_ways[0], Window(-10.0, -5.0))
    torque = dataclasses.replace(two_ways[1], input="torque")
    with pytest.raises(ConfigError, match="fit them apart"):
        identify_actuator(NOMINAL, [two_ways[0], torque])


def test_one_log_given_twice_is_refused(cli, tmp_path):
    """The same samples under two names would count twice and shrink the intervals by
    √2: one line, exit 3."""
    motor = preset("table1-actuator")
    log = log_from_simulation(simulate(motor, multisine(3.0, 1000.0, 0.3, (2.0, 200.0)),
                                       1000.0, seed=1))
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    write_log(a, log)
    write_log(b, log)
    r = cli("identify", "actuator", "--plant", "table1", a, b)
    assert r.code == 3 and r.err.strip() == (f"flexsense identify: error: {b}: the same samples "
                                             f"as {a}: a log counts once in a fit")
