"""The model fit without a good guess (issue 15, Deliver 1, the global start): a log-spaced
grid of uniform stiffness scales replaces a start it beats by 2× (the full table:
``python benchmarks/bench_starts.py``)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from flexsense import PositionLoop, identify_chain_model, log_from_simulation, multisine, preset, simulate

TRUE = preset("table1")


@pytest.fixture(scope="module")
def broadband():
    run = simulate(TRUE, multisine(10.0, 1000.0, 0.3, (1.0, 318.0)), 1000.0, seed=1,
                   loop=PositionLoop.for_plant(TRUE, velocity_bias=20.0))
    return log_from_simulation(run)[3000:]


@pytest.mark.parametrize("factor", [0.2, 5.0])
def test_a_start_five_times_off_lands_on_the_truth(broadband, factor):
    """Measured from 0.2× and 5× the stiffness: k within 0.06 %, c within 0.12 % (the grid
    moved the 5× start to 0.158×, a residual 45× smaller)."""
    start = dataclasses.replace(TRUE, chain=dataclasses.replace(
        TRUE.chain, stiffness=tuple(factor * k for k in TRUE.chain.stiffness)))
    got = identify_chain_model(start, broadband)
    k = np.asarray(got.parameters["stiffness"]) / np.asarray(TRUE.chain.stiffness)
    c = np.asarray(got.parameters["damping"]) / np.asarray(TRUE.chain.damping)
    assert np.abs(k - 1).max() < 0.002 and np.abs(c - 1).max() < 0.01
    if factor == 5.0:
        assert any("a log-spaced grid of 21 uniform scales" in n for n in got.notes)
