"""The model fit without a good guess (issue 15, Deliver 1 and 2): the fit to the log's
frequency response starts it, a log-spaced grid of uniform stiffness scales is the safety
net, and the low-pass band is the log's, not the start's (the full table:
``python benchmarks/bench_starts.py``)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import flexsense.ident.model as model_fit
from flexsense import PositionLoop, identify_chain_model, log_from_simulation, multisine, preset, simulate

TRUE = preset("table1")


@pytest.fixture(scope="module")
def broadband():
    run = simulate(TRUE, multisine(10.0, 1000.0, 0.3, (1.0, 318.0)), 1000.0, seed=1,
                   loop=PositionLoop.for_plant(TRUE, velocity_bias=20.0))
    return log_from_simulation(run)[3000:]


def _start(factor):
    return dataclasses.replace(TRUE, chain=dataclasses.replace(
        TRUE.chain, stiffness=tuple(factor * k for k in TRUE.chain.stiffness)))


def _errors(got):
    k = np.asarray(got.parameters["stiffness"]) / np.asarray(TRUE.chain.stiffness)
    c = np.asarray(got.parameters["damping"]) / np.asarray(TRUE.chain.damping)
    return np.abs(k - 1).max(), np.abs(c - 1).max()


def test_every_start_gives_the_same_answer(broadband):
    """Measured from 0.2×, 0.5×, 2× and 5× the stiffness: each started from the fit to the
    frequency response, k within 0.019 % and c within 0.071 % of the truth, the four
    answers equal to 1e-9 and filtered at one band (451 rad/s)."""
    results = [identify_chain_model(_start(f), broadband) for f in (0.2, 0.5, 2.0, 5.0)]
    for got in results:
        k, c = _errors(got)
        assert k < 0.0005 and c < 0.002  # measured 0.019 % / 0.071 %
        assert any(n.code == "start" and
                   n.message.startswith("started from the fit to the frequency response")
                   for n in got.notes)
    stiffness = np.array([got.parameters["stiffness"] for got in results])
    assert np.ptp(stiffness, axis=0).max() / stiffness.mean() < 1e-6
    assert len({got.details["bandwidth"] for got in results}) == 1


def test_the_grid_catches_a_start_the_frequency_response_does_not_give(broadband,
                                                                       monkeypatch):
    """With the frequency-response start refused, the grid moved the 5× start to 0.158× (a
    residual 43× smaller); k within 0.02 %, c within 0.071 %."""
    monkeypatch.setattr(model_fit, "FRF_START_ERROR", -1.0)
    got = identify_chain_model(_start(5.0), broadband)
    k, c = _errors(got)
    assert k < 0.0005 and c < 0.002
    assert any(n.code == "start" and "a log-spaced grid of 21 uniform scales" in n.message
               for n in got.notes)
    assert any(n.code == "start" and n.message.startswith("the frequency response gives no start")
               for n in got.notes)
