"""DTW against an exhaustive reference, and the barycentre clustering."""

from __future__ import annotations

import functools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from constraints import cluster_keyframes, dtw_path
from preempt_base import InvalidInputError


def brute_force_dtw_cost(a: np.ndarray, b: np.ndarray) -> float:
    """Minimum over every monotone warping path, by exhaustive recursion."""
    local = ((a[:, None, :] - b[None, :, :]) ** 2).sum(axis=2)

    @functools.cache
    def best(i: int, j: int) -> float:
        if i == 0 and j == 0:
            return float(local[0, 0])
        options = []
        if i > 0 and j > 0:
            options.append(best(i - 1, j - 1))
        if i > 0:
            options.append(best(i - 1, j))
        if j > 0:
            options.append(best(i, j - 1))
        return float(local[i, j]) + min(options)

    return best(a.shape[0] - 1, b.shape[0] - 1)


@settings(max_examples=40, deadline=None)
@given(n=st.integers(1, 6), m=st.integers(1, 6), seed=st.integers(0, 1000))
def test_dtw_matches_exhaustive_reference(n, m, seed):
    rng = np.random.default_rng(seed)
    a, b = rng.normal(size=(n, 2)), rng.normal(size=(m, 2))
    path, cost = dtw_path(a, b)
    assert cost == pytest.approx(brute_force_dtw_cost(a, b))
    assert path[0] == (0, 0) and path[-1] == (n - 1, m - 1)
    steps = np.diff(np.array(path), axis=0)
    assert ((steps >= 0) & (steps <= 1)).all() and (steps.sum(axis=1) >= 1).all()
    assert sum(((a[i] - b[j]) ** 2).sum() for i, j in path) == pytest.approx(cost)


def test_identical_sequences_cluster_to_themselves_with_zero_spread():
    seq = np.array([[-50.0, 2.5, 10.0], [-20.0, 3.0, 9.0], [0.0, 4.0, 8.0], [30.0, 4.0, 10.0]])
    clustered = cluster_keyframes([seq, seq.copy(), seq.copy()], scale=np.array([5.0, 0.25, 0.5]))
    np.testing.assert_allclose(clustered.mean, seq)
    np.testing.assert_allclose(clustered.std, 0.0, atol=1e-12)


def test_offset_copies_average_to_the_middle():
    seq = np.array([[-50.0, 2.5, 10.0], [-20.0, 3.0, 9.0], [0.0, 4.0, 8.0], [30.0, 4.0, 10.0]])
    offset = np.array([0.0, 0.2, 0.0])
    clustered = cluster_keyframes([seq - offset, seq + offset], scale=np.array([5.0, 0.25, 0.5]))
    np.testing.assert_allclose(clustered.mean, seq)
    np.testing.assert_allclose(clustered.std[:, 1], np.full(4, np.std([-0.2, 0.2], ddof=1)))


def test_many_to_one_matches_count_once_per_demonstration():
    base = np.array([[0.0, 0.0, 10.0], [10.0, 1.0, 10.0], [20.0, 0.0, 10.0]])
    # The second demonstration has two key-frames where the first has one; their average is used.
    doubled = np.array([[0.0, 0.0, 10.0], [9.0, 1.0, 10.0], [11.0, 1.4, 10.0], [20.0, 0.0, 10.0]])
    clustered = cluster_keyframes([base, doubled, base], scale=np.array([5.0, 0.25, 0.5]), iterations=1)
    assert clustered.mean.shape == (3, 3)
    np.testing.assert_allclose(clustered.mean[1, 1], (1.0 + 1.2 + 1.0) / 3)


def test_cluster_rejects_empty_input():
    with pytest.raises(InvalidInputError, match="at least one"):
        cluster_keyframes([], scale=np.ones(3))
