"""The one segment walk (paths.segment_order / walk_segment): every point once, coarse to fine,
both ends checked, the same order in the fallback, the checker base class and the broadphase."""

from __future__ import annotations

import numpy as np
import pytest

from manipplan.paths import segment_order, segment_valid, walk_segment


@pytest.mark.parametrize("n", [1, 2, 3, 8, 13, 64])
def test_segment_order_visits_every_point_once_ends_last(n):
    order = segment_order(n)
    assert sorted(order.tolist()) == list(range(n + 1))
    assert order[-2:].tolist() == [n, 0]
    if n >= 2:
        assert n / 4 <= order[0] <= 3 * n / 4  # near the middle first: a collision there is found early


def test_walk_checks_both_ends_and_stops_at_the_first_failure(panda):
    a, b = panda.home.copy(), panda.home.copy()
    b[0] += 0.1
    seen: list[float] = []

    def ok(q):
        seen.append(float(q[0]))
        return True

    assert walk_segment(panda, ok, a, b, 0.01)
    assert len(seen) == 11 and seen[-2] == pytest.approx(b[0]) and seen[-1] == pytest.approx(a[0])
    # a plain predicate (no checker behind it): paths.segment_valid walks the same way, ends included
    assert not segment_valid(panda, lambda q: q[0] < b[0] - 1e-9, a, b, 0.01)
    assert not segment_valid(panda, lambda q: q[0] > a[0] + 1e-9, a, b, 0.01)
    calls = []
    assert not walk_segment(panda, lambda q: calls.append(1) or False, a, b, 0.01)
    assert len(calls) == 1


def test_broadphase_walks_in_the_same_order():
    from manipplan.collision.broadphase import _segment_order

    for n in (1, 5, 16):
        np.testing.assert_array_equal(_segment_order(n), segment_order(n).astype(float))
