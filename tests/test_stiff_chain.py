"""A stiff two-mass chain (issue 16, Deliver 4): the observability test and the designs on
a balanced, scaled model give estimates instead of a false "not observable"."""

from __future__ import annotations

import dataclasses

import pytest

from flexsense import (
    Chain,
    EstimateOptions,
    Plant,
    PositionLoop,
    estimate_log,
    log_from_simulation,
    multisine,
    preset,
    simulate,
)
from flexsense.plant import TorqueProfile, modes

STIFF = Plant(dataclasses.replace(preset("table1").actuator, inertia=1e-4),
              Chain((1e-4,), 1e5, 1.0))


@pytest.mark.parametrize("method, bound", [("smoother", 0.003), ("kalman", 0.024)])
def test_a_stiff_two_mass_chain_is_estimated(method, bound):
    """k = 1e5 N·m/rad between masses of 1e-4 kg·m² (its mode at 4.5e4 rad/s, far above
    the 3,142 rad/s Nyquist frequency of 1 kHz): 0.05 N·m sin(2t) on mass 2, measured NRMSE
    0.0019 (smoother) and 0.016 (filter); the issue had every --ext-mass refused."""
    assert modes(STIFF).omega[0] > 4e4
    run = simulate(STIFF, multisine(10.0, 1000.0, 0.1, (1.0, 30.0)), 1000.0, seed=0,
                   external=[TorqueProfile(1, "sine", 0.05, 2.0)],
                   loop=PositionLoop.for_plant(STIFF, velocity_bias=5.0))
    got = estimate_log(STIFF, log_from_simulation(run), EstimateOptions(method, ext_mass=1))
    assert got.summary["nrmse"]["tau_ext"] < bound
