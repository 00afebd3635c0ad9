"""The timing's numpy cubic spline against scipy's CubicSpline / PPoly (the reference it replaces)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.interpolate import CubicSpline, PPoly

from manipplan.timing.spline import PiecewiseCubic, not_a_knot


@pytest.mark.parametrize("n", [2, 3, 4, 5, 9, 40])
def test_not_a_knot_matches_scipy(n):
    rng = np.random.default_rng(n)
    for _ in range(10):
        x = np.cumsum(rng.uniform(1e-3, 2.0, n))
        y = rng.normal(size=(n, 7))
        ref, got = CubicSpline(x, y), not_a_knot(x, y)
        np.testing.assert_allclose(got.c, ref.c, rtol=1e-9, atol=1e-9 * np.abs(ref.c).max())
        s = np.linspace(x[0] - 0.3, x[-1] + 0.3, 101)  # inside, at the knots and extrapolated
        s = np.concatenate([s, x])
        for order in range(5):
            np.testing.assert_allclose(got(s, order), ref(s, order), rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(got(x), y, atol=1e-12)  # interpolates


def test_fitted_splines_are_kept_read_only_and_leave_the_inputs_alone():
    """The same knots give the spline fitted before (retiming fits them twice), whose arrays are
    read-only; the caller's arrays stay writable, and other knots get their own spline."""
    rng = np.random.default_rng(3)
    x = np.cumsum(rng.uniform(0.1, 1.0, 6))
    y = rng.normal(size=(6, 7))
    a = not_a_knot(x, y)
    assert not_a_knot(x.copy(), y.copy()) is a
    with pytest.raises(ValueError):
        a.c[0, 0, 0] = 1.0
    with pytest.raises(ValueError):
        a.x[0] = 1.0
    x[0] -= 0.05  # the caller's breakpoints are still its own
    y[2, 3] += 1.0
    b = not_a_knot(x, y)
    assert b is not a and b.x[0] == x[0]
    np.testing.assert_allclose(b(x), y, atol=1e-12)


def test_shapes_and_toppra_interface():
    x = np.array([0.0, 0.5, 2.0, 2.5])
    y = np.arange(12.0).reshape(4, 3) ** 1.5
    sp = not_a_knot(x, y)
    assert sp(1.0).shape == (3,) and sp(np.zeros((2, 5)), order=2).shape == (2, 5, 3)
    assert sp.dof == 3 and list(sp.path_interval) == [0.0, 2.5]
    s = np.linspace(0, 2.5, 7)
    np.testing.assert_array_equal(sp.eval(s), sp(s, 0))
    np.testing.assert_array_equal(sp.evald(s), sp(s, 1))
    np.testing.assert_array_equal(sp.evaldd(s), sp(s, 2))
    with pytest.raises(ValueError, match="strictly increasing"):
        not_a_knot([0.0, 1.0, 1.0], np.zeros((3, 2)))
    with pytest.raises(ValueError, match="N >= 2"):
        not_a_knot([0.0], np.zeros((1, 2)))


def test_join_matches_ppoly():
    rng = np.random.default_rng(3)
    a = not_a_knot([0.0, 1.0, 2.0, 3.5], rng.normal(size=(4, 2)))
    b = not_a_knot([3.5, 4.0, 5.0], rng.normal(size=(3, 2)))
    j = PiecewiseCubic.join([a, b])
    ref = PPoly(np.concatenate([a.c, b.c], axis=1), np.concatenate([a.x, b.x[1:]]))
    s = np.linspace(-1, 6, 301)
    for order in range(4):
        np.testing.assert_allclose(j(s, order), ref(s, order), rtol=1e-12, atol=1e-12)
    assert PiecewiseCubic.join([a]) is a


def test_piece_position_range_is_exact():
    """The per-piece joint range used for the position limits of a certified timed spline: never
    narrower than dense sampling finds, and equal to it (parabola pieces included, whose cubic
    coefficient is round-off)."""
    from manipplan.timing.validated import _piece_position_range

    rng = np.random.default_rng(7)
    for n in (2, 3, 3, 4, 9):
        x = np.cumsum(rng.uniform(0.1, 1.0, n))
        sp = not_a_knot(x, rng.normal(size=(n, 5)))
        lo, hi = _piece_position_range(sp)
        for k in range(n - 1):
            q = sp(np.linspace(x[k], x[k + 1], 20001))
            assert np.all(q.min(axis=0) >= lo[k] - 1e-12) and np.all(q.max(axis=0) <= hi[k] + 1e-12)
            np.testing.assert_allclose(q.min(axis=0), lo[k], atol=1e-6)
            np.testing.assert_allclose(q.max(axis=0), hi[k], atol=1e-6)
