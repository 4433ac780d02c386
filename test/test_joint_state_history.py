"""Joint states at a skin frame's stamp (JointStateHistory): linear interpolation between the
bracketing samples, a bounded hold after the newest, nothing before the oldest, bad samples counted."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from imp_ros.core.skin.joint_state_history import HistoryError, JointStateHistory

Q0 = np.array([0.0, -1.0, 2.0])
Q1 = np.array([1.0, -3.0, 2.5])


def two_samples(max_extrapolation: float = 0.01) -> JointStateHistory:
    history = JointStateHistory(capacity=4, max_extrapolation=max_extrapolation)
    assert history.add(10.0, Q0) and history.add(10.1, Q1)
    return history


def test_interpolates_linearly_between_the_bracketing_samples():
    history = two_samples()
    np.testing.assert_allclose(history.at(10.025), Q0 + 0.25 * (Q1 - Q0), atol=1e-12)
    np.testing.assert_allclose(history.at(10.0), Q0)
    np.testing.assert_allclose(history.at(10.1), Q1)


def test_holds_the_newest_sample_for_max_extrapolation_then_gives_none():
    history = two_samples(max_extrapolation=0.01)
    np.testing.assert_array_equal(history.at(10.109), Q1)
    assert history.at(10.111) is None


def test_gives_none_before_the_oldest_sample_and_when_empty():
    assert JointStateHistory(4, 0.01).at(1.0) is None
    assert two_samples().at(9.999) is None


def test_gives_none_for_a_stamp_that_is_not_finite():
    history = two_samples()
    assert history.at(float("nan")) is None and history.at(float("inf")) is None


def test_forgets_the_oldest_samples_beyond_capacity():
    history = JointStateHistory(capacity=3, max_extrapolation=0.0)
    for k in range(7):
        history.add(float(k), np.full(2, float(k)))
    assert len(history) == 3
    assert history.at(3.5) is None  # samples 0..3 are gone
    np.testing.assert_allclose(history.at(4.0), [4.0, 4.0])
    np.testing.assert_allclose(history.at(5.75), [5.75, 5.75])


def test_returned_positions_are_copies():
    history = two_samples()
    history.at(10.105)[:] = 99.0  # the held newest sample
    np.testing.assert_array_equal(history.at(10.1), Q1)


def test_refuses_and_counts_non_finite_out_of_order_and_wrong_size_samples():
    history = two_samples()
    assert not history.add(10.2, np.array([0.0, np.nan, 0.0]))
    assert not history.add(float("inf"), Q0)
    assert not history.add(10.1, Q0)  # same stamp as the newest
    assert not history.add(10.05, Q0)  # older
    assert not history.add(10.3, np.zeros(4))
    assert not history.add(10.3, np.zeros((1, 3)))
    assert (history.non_finite, history.out_of_order, history.wrong_size) == (2, 2, 2)
    assert len(history) == 2
    np.testing.assert_allclose(history.at(10.05), (Q0 + Q1) / 2.0)


@pytest.mark.parametrize("capacity, extrapolation", [(1, 0.01), (2.5, 0.01), (True, 0.01), (4, -0.1), (4, float("nan"))])
def test_unusable_settings_are_refused(capacity, extrapolation):
    with pytest.raises(HistoryError):
        JointStateHistory(capacity, extrapolation)


@settings(max_examples=200, deadline=None)
@given(
    steps=st.lists(st.floats(1e-4, 0.01), min_size=2, max_size=40),
    capacity=st.integers(2, 12),
    fraction=st.floats(0.0, 1.0),
    seed=st.integers(0, 2**16),
)
def test_matches_numpy_interp_over_the_retained_samples(steps, capacity, fraction, seed):
    """Any stream of increasing stamps, any capacity (wrapped or not): at() equals np.interp on the kept window."""
    stamps = np.cumsum(steps)
    positions = np.random.default_rng(seed).uniform(-3.0, 3.0, (len(stamps), 2))
    history = JointStateHistory(capacity, max_extrapolation=0.0)
    for t, q in zip(stamps, positions):
        assert history.add(float(t), q)
    kept_t, kept_q = stamps[-capacity:], positions[-capacity:]
    stamp = float(kept_t[0] + fraction * (kept_t[-1] - kept_t[0]))
    expected = [np.interp(stamp, kept_t, kept_q[:, j]) for j in range(2)]
    np.testing.assert_allclose(history.at(stamp), expected, rtol=0, atol=1e-9)
