"""A planned segment that passes within the certificate's tolerance (0.1 mm) of a body: the
sampled check accepts it, the certified check cannot prove it free, and neither can any timed
spline around it. solve re-plans such a segment with certified edges; if it cannot, the path and
its timed spline are both checked densely, and the report says so (never a timing failure, never
an unchecked trajectory)."""

from __future__ import annotations

import numpy as np
import pytest

from manipplan.collision import make_checker
from manipplan.collision.certified import CertifiedValidator
from manipplan.planning.problem import PlannerSettings, build_problem
from manipplan.scene.model import Obstacle, Pose, Scene, Shape
from manipplan.timing import collision_samples

GAP = 5e-5  # [m] closest approach of the straight segment to the box (within 0.1 mm)


@pytest.fixture(scope="module")
def grazing(panda):
    """(robot, scene, qa, qb): joint 1 sweeps the arm past a box whose face is GAP from the
    arm's closest point at the middle of the sweep (the ends are centimetres clear)."""
    robot = panda
    q_mid = robot.home.copy()
    qa, qb = q_mid.copy(), q_mid.copy()
    qa[0], qb[0] = q_mid[0] - 0.5, q_mid[0] + 0.5
    far = Scene(obstacles=(Obstacle("post", Shape("box", size=(0.02, 0.3, 1.5)), Pose((1.0, 0.0, 0.5))),))
    d0 = make_checker(robot, far).min_distance(q_mid)  # the post's face at x = 0.99
    scene = Scene(obstacles=(Obstacle("post", Shape("box", size=(0.02, 0.3, 1.5)),
                                      Pose((1.0 - d0 + GAP, 0.0, 0.5))),))
    chk = make_checker(robot, scene)
    assert abs(chk.min_distance(q_mid) - GAP) < 2e-5
    assert chk.min_distance(qa) > 0.01 and chk.min_distance(qb) > 0.01
    return robot, scene, qa, qb


def test_a_grazing_segment_passes_sampling_but_not_the_certificate(grazing):
    robot, scene, qa, qb = grazing
    checker = make_checker(robot, scene)
    Q = qa + np.linspace(0, 1, 2001)[:, None] * (qb - qa)
    assert checker.is_valid_batch(Q).all() and make_checker(robot, scene, "fcl").is_valid_batch(Q).all()
    res = CertifiedValidator(checker).validate_path(robot, np.array([qa, qb]))
    assert not res.ok and 0 < res.min_clearance <= 1e-4 and "post" in res.evidence
    # solve's return check: accepted by the dense check, and the segment named as grazing
    from manipplan.planning.solve import validate_for_return

    notes: list[str] = []
    grazing: list[int] = []
    chk = validate_for_return(_straight_problem(robot, scene, qa, qb), np.array([qa, qb]), notes=notes,
                              grazing=grazing)
    assert chk.ok and grazing == [0] and any("not certifiable" in n for n in notes)


def _straight_problem(robot, scene, qa, qb):
    """A problem whose planner answers with the straight segment (what a sampling planner's
    direct connection returns when it passes the sampled motion check)."""
    return build_problem(robot, scene, qa, qb, PlannerSettings(planning_padding=0.0, seed=1, time_limit=2.0,
                                                               name="RRTConnect"))


def test_solve_replans_a_grazing_segment_with_certified_edges(grazing):
    from manipplan.planning.solve import solve

    robot, scene, qa, qb = grazing
    prob = _straight_problem(robot, scene, qa, qb)
    res = solve(prob)
    assert res.solved, res.message
    # the shortcut path was the straight segment; it was re-planned
    assert res.extra["segment_repairs"] >= 1 and res.extra["grazing_segments"] == []
    assert not any("not certifiable" in n for n in res.notes)
    cert = CertifiedValidator(prob.checker)
    assert cert.validate_path(robot, res.path).ok  # every segment now proven free
    # the detour's waypoints were reduced (RRTConnect's raw sub-plan is not spliced in): no
    # waypoint can be skipped by a segment the certificate proves free
    assert len(res.path) >= 3
    for i in range(len(res.path) - 2):
        assert not cert.segment_valid(res.path[i], res.path[i + 2]), f"waypoint {i + 1} is redundant"
    # and so is the timed trajectory of the pipeline
    from manipplan.pipeline import run

    out = run(prob)
    assert out.ok, out.message
    assert any("certified free" in c for c in out.checks if c.startswith("timed trajectory"))
    _t, Q = collision_samples(out.trajectory, max_step=0.002)
    assert make_checker(robot, scene, "fcl").is_valid_batch(Q).all()


def test_pipeline_checks_densely_what_cannot_be_certified(grazing, monkeypatch):
    """No repair possible (no time, or no detour): the densely checked path is timed with the
    sampled check instead of failing on a certificate no spline can get; the report says so."""
    import importlib

    solve_mod = importlib.import_module("manipplan.planning.solve")
    from manipplan.pipeline import run

    robot, scene, qa, qb = grazing
    monkeypatch.setattr(solve_mod, "_replan_segment", lambda *a, **k: None)
    prob = _straight_problem(robot, scene, qa, qb)
    out = run(prob)
    assert out.ok, out.message
    assert out.plan.extra["grazing_segments"] == [0]
    assert any("not certifiable" in n for n in out.plan.notes)
    timed = [c for c in out.checks if c.startswith("timed trajectory")]
    assert timed and "not certifiable" in timed[0] and "certified free" not in timed[0]
    _t, Q = collision_samples(out.trajectory, max_step=0.001)
    assert make_checker(robot, scene, "fcl").is_valid_batch(Q).all()
    assert make_checker(robot, scene).is_valid_batch(Q).all()
    lo, hi = robot.lower - 1e-9, robot.upper + 1e-9
    assert np.all((Q >= lo) & (Q <= hi))
    # before: the certified retiming densified 8 times around a piece no spline can clear
    certified = CertifiedValidator(prob.checker)
    assert not certified.validate_path(robot, out.plan.path).ok

