"""The checker interface: declared capabilities, the base class's defaults, the backend registry,
and the backend-free analytic checker (no Pinocchio, no coal needed for its tests)."""

from __future__ import annotations

import numpy as np
import pytest

from manipplan.collision.analytic import AnalyticChecker
from manipplan.collision.base import Capabilities, CheckerProtocol


def _dense_segment(chk, a, b, n=4000):
    s = np.linspace(0.0, 1.0, n)[:, None]
    return bool(chk.is_valid_batch(a + s * (b - a)).all())


def test_analytic_checker_answers_in_closed_form():
    chk = AnalyticChecker(2, balls=[((0.0, 0.0), 0.5)], boxes=[((1.0, -1.0), (1.5, 1.0))])
    assert chk.is_valid([0.7, 0.0]) and not chk.is_valid([0.3, 0.3]) and not chk.is_valid([1.2, 0.0])
    assert chk.min_distance([0.7, 0.0]) == pytest.approx(0.2)
    assert chk.min_distance([1.25, 0.0]) == pytest.approx(-0.25)
    assert chk.min_distance([0.75, 0.0]) == pytest.approx(0.25)  # to the ball and to the box alike
    assert not chk.segment_valid([-1.0, 0.0], [1.0, 0.0])  # through the ball
    assert chk.segment_valid([-1.0, 0.6], [0.9, 0.6])  # above it
    assert "ball0" in chk.explain([0.0, 0.1]) and chk.explain([0.7, 0.0]) == ""
    np.testing.assert_array_equal(chk.is_valid_batch([[0.7, 0.0], [0.0, 0.0]]), [True, False])
    with pytest.raises(ValueError, match="radii"):
        AnalyticChecker(2, balls=[((0.0, 0.0), -1.0)])


def test_analytic_segment_check_matches_dense_sampling():
    rng = np.random.default_rng(0)
    chk = AnalyticChecker(3, balls=[(rng.uniform(-1, 1, 3), 0.3) for _ in range(3)],
                          boxes=[(c - 0.2, c + 0.2) for c in rng.uniform(-1, 1, (2, 3))])
    n_blocked = 0
    for _ in range(300):
        a, b = rng.uniform(-1.5, 1.5, (2, 3))
        exact = chk.segment_valid(a, b)
        n_blocked += not exact
        if exact:
            assert _dense_segment(chk, a, b)  # exact free => every sample free
        elif chk.is_valid(a) and chk.is_valid(b):
            # the dense walk may miss a grazing hit only by less than its step
            dense = _dense_segment(chk, a, b)
            assert not dense or min(chk.min_distance(q) for q in np.linspace(a, b, 4000)) < 1e-3
    assert 30 < n_blocked < 290


class _OnlyIsValid(CheckerProtocol):
    backend = "toy"

    def is_valid(self, q):
        return float(np.asarray(q)[0]) < 0.5


def test_base_class_defaults():
    chk = _OnlyIsValid()
    assert chk.capabilities == Capabilities()
    np.testing.assert_array_equal(chk.is_valid_batch([[0.0], [1.0]]), [True, False])
    assert chk.segment_valid(np.array([0.0]), np.array([0.4]), 0.01)
    assert not chk.segment_valid(np.array([0.0]), np.array([0.6]), 0.01)
    assert not chk.segment_valid(np.array([0.6]), np.array([0.6]), 0.01)  # the ends are checked too
    assert chk.explain([0.7]) == "in collision (toy checker)" and chk.explain([0.1]) == ""
    with pytest.raises(NotImplementedError, match="distance"):
        chk.min_distance([0.0])
    with pytest.raises(NotImplementedError, match="contacts"):
        chk.contacts([0.0])


def test_registry_lists_backends_and_refuses_unknown_names(panda):
    from manipplan.collision import BACKENDS, available_backends, make_checker
    from manipplan.errors import BackendNotFound

    names = available_backends()
    assert {"coal", "coal-plain", "fcl"} <= set(names) == set(BACKENDS)
    with pytest.raises(BackendNotFound, match="available: coal, coal-plain, fcl"):
        make_checker(panda, None, "bullet")
    for name in names:
        chk = make_checker(panda, None, name)
        assert chk.capabilities == BACKENDS[name].capabilities, name
    assert type(make_checker(panda, None, "coal", broadphase=False)).__name__ == "CoalChecker"


def test_backends_agree_on_segments(panda, rng):
    """Native (broadphase) and default (per-state) segment checks give the same answers."""
    from manipplan.collision import make_checker
    from manipplan.scene.model import Obstacle, Pose, Scene, Shape

    T = panda.fk(panda.home)
    scene = Scene(obstacles=(Obstacle("ball", Shape("sphere", radius=0.12), Pose(tuple(T[:3, 3] + [0.0, 0.2, 0.0]))),))
    fast, plain = make_checker(panda, scene, "coal"), make_checker(panda, scene, "coal-plain")
    assert fast.capabilities.segment and not plain.capabilities.segment
    blocked = 0
    for _ in range(60):
        a = panda.random_q(rng)
        b = a + rng.normal(scale=0.4, size=panda.dof)
        b = np.clip(b, panda.lower, panda.upper)
        x, y = fast.segment_valid(a, b, 0.02), plain.segment_valid(a, b, 0.02)
        assert x == y
        blocked += not x
    assert blocked > 0


def test_old_import_path_keeps_working():
    from manipplan.collision.broadphase import SphereBroadphaseChecker
    from manipplan.collision.fast import FastCoalChecker

    assert FastCoalChecker is SphereBroadphaseChecker
