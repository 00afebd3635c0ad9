"""manipplan._arrays: numpy's unique / unique(axis=0) / median, without numpy.ma."""

from __future__ import annotations

import numpy as np
import pytest

from manipplan._arrays import median, unique_rows, unique_sorted


@pytest.mark.parametrize("seed", range(5))
def test_the_helpers_answer_as_numpy(seed):
    rng = np.random.default_rng(seed)
    ints = rng.integers(-5, 6, size=rng.integers(0, 40))
    floats = np.r_[rng.normal(size=30).round(1), 0.0, -0.0, 1.5, 1.5]
    for a in (ints, floats, ints.reshape(-1, 1) if len(ints) else ints, np.array([3.0])):
        got, want = unique_sorted(a), np.unique(a)
        assert got.dtype == want.dtype
        np.testing.assert_array_equal(got, want)
    rows = rng.integers(0, 3, size=(50, 3)).astype(float)
    rows[::7, 1] = -0.5
    np.testing.assert_array_equal(unique_rows(rows), np.unique(rows, axis=0))
    np.testing.assert_array_equal(unique_rows(rows[:1]), rows[:1])
    for a in (floats, floats[:-1], ints.astype(float) if len(ints) else np.array([2.0]), np.array([7.0])):
        assert median(a) == float(np.median(a))
    with pytest.raises(ValueError, match="empty"):
        median(np.zeros(0))
    with pytest.raises(ValueError, match="2-D"):
        unique_rows(np.zeros(3))
