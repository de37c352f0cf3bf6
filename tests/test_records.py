"""Every result record has ``to_dict()`` and it gives JSON-ready data equal to its fields."""

from __future__ import annotations

import dataclasses
import importlib
import inspect
import json
import pickle
import pkgutil
import warnings

import numpy as np
import pytest

import flexsense
from flexsense import (
    Actuator,
    Chain,
    DisturbanceObserver,
    Log,
    identify_actuator,
    identify_chain_model,
    log_from_simulation,
    modes,
    multisine,
    preset,
    simulate,
)
from flexsense.errors import ConfigError, DataError, IdentificationError, ObserverDesignError
from flexsense.io import sampling_report
from flexsense.observers import SteadyStateKalman, kalman_design
from flexsense.pipeline import EstimateOptions, estimate_log
from flexsense.plant import interaction_run
from flexsense.records import Record, plain

# frozen records that are inputs (parameters, options, settings), not results
INPUTS = {"Actuator", "Chain", "ObserverGains", "Plant", "Measurement", "PositionLoop",
          "TorqueProfile", "TorqueModel", "TorqueSpec", "ActuatorVariations", "Contact",
          "TorqueController", "LoopLaw", "Job", "Log", "IdentifyOptions", "EstimateOptions",
          "JoinSpec", "ResampleSpec", "Table", "ColumnPlan", "SpooledLog", "Family", "Window",
          "Axis", "Line", "Band", "Points", "Chart",  # what a report chart draws
          "FitFigures", "Layout", "SearchRows", "TuningContext", "TuningRequest", "ResponseLog"}


def _dataclasses():
    for info in pkgutil.walk_packages(flexsense.__path__, "flexsense."):
        if ".cli" in info.name or info.name.endswith("__main__"):
            continue
        module = importlib.import_module(info.name)
        for name, obj in inspect.getmembers(module, inspect.isclass):
            if obj.__module__ == module.__name__ and dataclasses.is_dataclass(obj):
                yield name, obj


def test_every_result_record_has_to_dict():
    results = {name: cls for name, cls in _dataclasses()
               if name not in INPUTS and not name.startswith("_")}
    assert len(results) >= 20  # the walk found the package's records
    missing = sorted(name for name, cls in results.items() if not hasattr(cls, "to_dict"))
    assert missing == []


def test_plain_rules():
    doc = plain({"x": np.array([[1.0, np.inf]]), 3: (np.int64(2), 1 + 2j), "s": "a"})
    assert doc == {"x": [[1.0, None]], "3": [2, [1.0, 2.0]], "s": "a"}
    with pytest.raises(TypeError, match="no plain-data form for function"):
        plain(lambda: 0)


def test_modes_to_dict_equals_its_fields_and_is_json():
    m = modes(preset("table1"))
    doc = json.loads(json.dumps(m.to_dict(), allow_nan=False))
    np.testing.assert_array_equal(doc["omega"], m.omega)
    np.testing.assert_array_equal(doc["shapes"], m.shapes)


def test_simulation_sampling_and_estimate_records_round_trip_through_json():
    p = preset("table1")
    res = interaction_run(p, 2.0, n_samples=3000)
    doc = json.loads(json.dumps(res.to_dict(), allow_nan=False))
    np.testing.assert_array_equal(doc["position"], res.position)
    rep = sampling_report(res.time)
    assert json.loads(json.dumps(rep.to_dict())) == dataclasses.asdict(rep)
    est = estimate_log(p, Log(res.time, res.current, res.position), EstimateOptions("smoother"))
    out = json.loads(json.dumps(est.to_dict(), allow_nan=False))
    np.testing.assert_array_equal(out["columns"]["tau_ext"], est.columns["tau_ext"])
    assert out["summary"]["method"] == "smoother" and out["truth"] is None


def test_a_record_subclass_that_is_not_a_dataclass_is_refused():
    class Loose(Record):
        pass

    with pytest.raises(TypeError, match="not a dataclass"):
        Loose().to_dict()
    assert simulate is flexsense.simulate


def test_records_take_numpy_numbers_and_keep_their_own_read_only_data():
    """numpy scalars and 1-D arrays are numbers to the records (they were refused as "not a
    number"); a log keeps read-only copies of its arrays (it shared the caller's writeable
    ones) and a result's figures cannot be changed after the fact (``to_dict()`` could then
    disagree with ``result.plant``); both pickle, for a worker process."""
    act = Actuator(np.float32(2e-5), np.float64(0.04))
    assert act.inertia == pytest.approx(2e-5, rel=1e-6)
    chain = Chain(np.full(3, 1e-4), np.array([1.2, 1.3, 1.4]), np.float32(0.004))
    assert chain.stiffness == (1.2, 1.3, 1.4)
    t, i = np.arange(200) / 1e3, np.zeros(200)
    log = Log(t, i, np.zeros(200))
    i[0] = 5.0
    assert log.current[0] == 0.0 and not log.current.flags.writeable
    plant = preset("table1-actuator")
    run = log_from_simulation(simulate(plant, multisine(5.0, 1000.0, 0.3, (2.0, 200.0)),
                                       1000.0, seed=1))[500:]
    result = identify_actuator(plant, run, offset=False)
    with pytest.raises(TypeError):
        result.parameters["inertia"] = 1.0  # type: ignore[index]
    back = pickle.loads(pickle.dumps(result))
    assert back.parameters["inertia"] == result.parameters["inertia"]
    assert pickle.loads(pickle.dumps(run)).n_samples == run.n_samples


@pytest.mark.parametrize("args, want", [
    ((0.0, 0.04, 100.0, 1e-3), "inertia: expected a number > 0"),
    ((2e-5, 0.04, 100.0, -1e-3), "dt: expected a sample interval > 0 s"),
])
def test_an_observer_with_no_inertia_or_a_negative_step_is_refused(args, want):
    """A ``DisturbanceObserver`` with inertia 0 or dt < 0 ran (and said nothing)."""
    with pytest.raises(ObserverDesignError, match=want):
        DisturbanceObserver(*args)


def test_options_that_are_not_estimate_options_are_refused_by_name():
    """``estimate_log(plant, log, "smoother")`` ended in an AttributeError on ``str``."""
    plant = preset("table1")
    log = log_from_simulation(simulate(plant, np.zeros(2000), 1000.0, seed=1))
    with pytest.raises(ConfigError, match="options: expected EstimateOptions, found 'smoother'"):
        estimate_log(plant, log, "smoother")


def test_a_chain_fit_on_a_motor_at_rest_is_refused_without_numpy_warnings():
    """A log of zeros: the chain's method choice divided by its τ̂_ref's empty spectrum
    (three RuntimeWarnings) before the fit refused the log."""
    t = np.arange(2000) / 1000.0
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(IdentificationError, match="stands still"):
            identify_chain_model(preset("table1"), Log(t, np.zeros(2000), np.zeros(2000)))


def test_the_filter_s_run_and_the_simulator_refuse_what_step_and_the_cli_refuse():
    """``SteadyStateKalman.run`` with arrays of different lengths, or a 2-D current, ended in
    numpy's reshape error; ``simulate(seed=-1)`` in numpy's "expected non-negative
    integer". Each is now the record's own error, naming the argument."""
    plant = preset("table1")
    kf = SteadyStateKalman(plant, kalman_design(plant, 1e-3))
    n = 3000
    with pytest.raises(DataError, match=r"position: expected shape \(10,\)"):
        kf.run(np.zeros(10), np.zeros(n), np.zeros(n))
    with pytest.raises(DataError, match=r"current: expected shape \(N,\), got \(3000, 2\)"):
        kf.innovations(np.zeros((n, 2)), np.zeros(n), np.zeros(n))
    with pytest.raises(ConfigError, match=r"seed: expected an integer in \[0, 2\^63\), found -1"):
        simulate(plant, np.zeros(100), 1000.0, seed=-1)
