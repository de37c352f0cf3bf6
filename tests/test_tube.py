"""The least-varying path inside a tube (``flexsense.dsp.tube``): the taut string against
its closed form, the play operator against its definition, and the string's optimality
against every other path the tube holds."""

from __future__ import annotations

import cvxpy as cp
import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from flexsense.dsp.tube import play, taut_string
from flexsense.errors import DataError


def test_the_taut_string_over_a_step_bends_at_the_tube_s_corners():
    """A step of 3 in a tube of ± 1, from 0 before it to 3 after: the string rises
    straight to the first half's upper corner (1 at sample 4), jumps to the second half's
    lower corner (2 at sample 5) and rises straight to 3."""
    center = np.r_[np.zeros(5), np.full(5, 3.0)]
    path = taut_string(center, 1.0, left=0.0, right=3.0)
    expected = np.r_[np.arange(1, 6) / 5, 2.0 + np.arange(5) / 5]
    assert path == pytest.approx(expected, abs=1e-12)


def test_a_free_end_stops_where_the_tube_lets_it():
    """From 0, at most 0.5 at sample 1, at least 1.5 at sample 3, the end free: the
    increments are equal up to the bend at sample 1 (0.25) and after it (0.5), and the
    string ends on the tube's lower edge."""
    path = taut_string(np.array([0.5, -0.5, 0.9, 2.5]), 1.0, left=0.0)
    assert path == pytest.approx([0.25, 0.5, 1.0, 1.5], abs=1e-12)


def test_both_ends_free_leave_the_center():
    center = np.array([1.0, 2.0, 3.0])
    path = taut_string(center, 0.5)
    assert path.tolist() == center.tolist()


def test_the_play_operator_holds_until_pushed():
    center = np.array([0.0, 0.5, 2.0, 1.5, -1.0])
    assert play(center, 1.0, start=0.0).tolist() == [0.0, 0.0, 1.0, 1.0, 0.0]
    assert play(center, 1.0).tolist()[0] == 0.0  # no start: the tube's first middle


@pytest.mark.parametrize("center, reach", [(np.array([]), 1.0), (np.array([np.nan]), 1.0),
                                           (np.ones(3), 0.0), (np.ones(3), np.inf)])
def test_bad_tubes_are_refused(center, reach):
    with pytest.raises(DataError):
        taut_string(center, reach, left=0.0)
    with pytest.raises(DataError):
        play(center, reach)


@settings(max_examples=25, deadline=None)
@given(st.lists(st.floats(-3, 3), min_size=2, max_size=40), st.floats(0.1, 2.0),
       st.floats(-3, 3))
def test_the_string_varies_least_of_the_paths_the_tube_holds(values, reach, left):
    """Inside the tube, and its squared increments no more than the play operator's (a
    path the same tube holds, from the same start) nor the middle's clipped to it."""
    center = np.array(values)
    path = taut_string(center, reach, left=left)
    assert np.all(np.abs(path - center) <= reach * (1 + 1e-6) + 1e-9)

    def energy(x):
        return float(np.sum(np.diff(np.r_[left, x]) ** 2))

    tol = 1e-6 * (1 + energy(center))
    assert energy(path) <= energy(play(center, reach, start=left)) + tol
    assert energy(path) <= energy(center) + tol


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(-3, 3), min_size=1, max_size=40), st.floats(0.1, 2.0),
       st.one_of(st.none(), st.floats(-3, 3)), st.one_of(st.none(), st.floats(-3, 3)))
def test_the_string_is_the_quadratic_programme_s_optimum(values, reach, left, right):
    """Against the problem solved by Clarabel (an independent solver): the string stays in
    the tube and its squared increments are no more than the programme's optimum (to its
    tolerance)."""
    assume(left is not None or right is not None)
    c = np.array(values)
    path = taut_string(c, reach, left, right)
    z = cp.Variable(c.size)
    x = c + reach * z
    ends = [x[0] - left] if left is not None else []
    ends += [right - x[-1]] if right is not None else []
    steps = cp.hstack([*ends, *([cp.diff(x)] if c.size > 1 else [])])
    cp.Problem(cp.Minimize(cp.sum_squares(steps)), [cp.abs(z) <= 1]).solve(solver=cp.CLARABEL)

    def energy(p):
        inner = list(np.diff(p)) + ([p[0] - left] if left is not None else []) + \
            ([right - p[-1]] if right is not None else [])
        return float(np.sum(np.square(inner)))

    assert np.all(np.abs(path - c) <= reach * (1 + 1e-9))
    assert energy(path) <= energy(np.asarray(x.value)) + 1e-7 * (1 + energy(path))
