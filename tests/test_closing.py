"""The wrap of the closing law (closing.wrap_rates): the rates nearest to closing that press
no touching segment further in (docs/method.md, "Close the fingers")."""

import numpy as np
import pytest

from drake_wbgrasp.grasp.closing import WRAP_MIN_FRACTION, wrap_rates

RATES = np.array([4.0, 4.0])  # rad/s, a two-joint finger's closing rates


@pytest.mark.parametrize("direction", [1.0, -1.0])
def test_one_touching_segment_rolls_and_curls_the_distal_joint_on(direction):
    """One segment moved by both joints touching: the rates press it no further in
    (row @ rates <= 0, here = 0), the base joint opens and the distal joint curls on."""
    closing_direction = np.array([direction, direction])
    # n_c' J_c of the middle segment: closing either joint presses it in.
    row = direction * np.array([[0.02, 0.01]])
    closing = closing_direction * RATES
    assert (row @ closing).item() > 0.0
    dut = wrap_rates(RATES, closing_direction, row)
    assert dut is not None
    assert (row @ dut).item() <= 1e-12
    assert (row @ dut).item() == pytest.approx(0.0, abs=1e-12)  # as close to closing as can be
    assert direction * dut[1] > WRAP_MIN_FRACTION * RATES[1]  # the distal joint curls on
    assert direction * dut[0] < 0.0  # the base joint opens: the segment rolls
    # The nearest such rates: the projection of the closing rates onto the row's plane.
    r = row[0]
    np.testing.assert_allclose(dut, closing - (r @ closing) / (r @ r) * r)


def test_a_touching_proximal_segment_holds_its_joint_and_the_distal_closes_on():
    """A proximal segment (moved by the base joint alone) touching: the base joint stops and
    the distal joint closes at its full rate."""
    direction = np.array([1.0, 1.0])
    dut = wrap_rates(RATES, direction, np.array([[0.03, 0.0]]))
    np.testing.assert_allclose(dut, [0.0, RATES[1]], atol=1e-12)


def test_two_independent_touching_rows_leave_no_freedom():
    """Two touching segments whose rows are independent on a two-joint finger: the only
    rates pressing neither further in do not close the distal joint, so None."""
    direction = np.array([1.0, 1.0])
    rows = np.array([[0.02, 0.01], [0.01, 0.02]])
    assert np.linalg.matrix_rank(rows) == 2
    assert np.all(rows @ (direction * RATES) > 0.0)
    assert wrap_rates(RATES, direction, rows) is None


def test_a_touching_tip_leaves_nothing_to_wrap():
    """A row that only the distal joint presses stops that joint: None (the finger is done)."""
    assert wrap_rates(RATES, np.array([1.0, 1.0]), np.array([[0.0, 0.02]])) is None


def test_a_row_the_closing_already_satisfies_leaves_the_closing_rates():
    """A segment that closing moves away from (row @ closing rates <= 0): the rates are the
    closing rates, unchanged."""
    direction = np.array([1.0, -1.0])
    closing = direction * RATES
    row = np.array([[-0.02, 0.01]])
    assert (row @ closing).item() < 0.0
    np.testing.assert_array_equal(wrap_rates(RATES, direction, row), closing)
    # With a second such row too.
    rows = np.vstack([row, [[0.0, 0.01]]])
    assert np.all(rows @ closing <= 0.0)
    np.testing.assert_array_equal(wrap_rates(RATES, direction, rows), closing)
