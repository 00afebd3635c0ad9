"""The compiled clearance profile (``mpn_clearance``) is the Python one (numba sphere bounds +
coal pair distances) on scenes with every obstacle kind and an attached object, so that a
``manipplan plan`` process with the compiled library loads no numba kernel for its report."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from manipplan.collision import make_checker
from manipplan.collision.certified import CertifiedValidator

SCENES = Path(__file__).resolve().parents[1] / "scenes"


def _mesh_scene(tmp_path: Path) -> Path:
    import trimesh

    trimesh.creation.icosphere(subdivisions=2, radius=0.08).export(tmp_path / "ball.stl")
    (tmp_path / "s.yaml").write_text(
        "robot: panda\nstart: ready\ngoal: ready\npadding: 0.01\n"
        "attached:\n  - {name: stick, link: panda_hand, type: capsule, radius: 0.02, length: 0.1,"
        " pose: {position: [0, 0, 0.12]}, touch_links: [panda_leftfinger, panda_rightfinger]}\n"
        "obstacles:\n"
        "  - {name: ball, type: mesh, path: ball.stl, scale: [1, 2, 1], pose: {position: [0.5, 0.3, 0.6], rpy: [0.1, 0.2, 0.3]}}\n"
        "  - {name: pole, type: cylinder, radius: 0.03, length: 0.5, pose: {position: [0.4, -0.4, 0.3]}}\n"
        "  - {name: orb, type: sphere, radius: 0.05, pose: {position: [-0.4, -0.4, 0.3]}}\n"
        "  - {name: table, type: box, size: [0.6, 1.2, 0.04], pose: {position: [0.6, 0, 0.1]}}\n")
    return tmp_path / "s.yaml"


@pytest.mark.parametrize("scene", ["panda_thin_wall", "mesh"])
def test_compiled_clearance_profile_is_the_python_one(scene, tmp_path):
    from manipplan.resolve import robot_for_spec
    from manipplan.scene import load_scene

    spec = load_scene(_mesh_scene(tmp_path) if scene == "mesh" else SCENES / f"{scene}.yaml")
    robot = robot_for_spec(spec)
    checker = make_checker(robot, spec.scene)
    native = CertifiedValidator(checker)
    if native.native_search is None:
        pytest.skip("the compiled library is not available here (tests/test_native.py says why)")
    python = CertifiedValidator(checker, search="python")
    assert python.native_search is None
    if scene == "mesh":  # from home towards the ball and the table
        qa, qb = robot.home, robot.home + np.array([0.5, 0.9, 0.0, 0.3, 0.0, 0.4, 0.0])
    else:  # start to goal: through the thin wall
        qa, qb = robot.q_from_dict(dict(spec.start)), robot.q_from_dict(dict(spec.goal.values))
    Q = np.vstack([np.random.default_rng(7).uniform(robot.lower, robot.upper, (240, robot.dof)),
                   qa + np.linspace(0, 1, 60)[:, None] * (qb - qa)])
    z = np.zeros((len(python.tables.pa), robot.dof))
    lb, ub, _A = python._evaluate(Q, z, z)
    world = np.flatnonzero(python.tables.pw)
    if scene == "mesh":  # a mesh obstacle's pairs have no sphere upper bound
        assert np.isinf(ub[:, world]).any() and np.isfinite(ub[:, world]).any()
    assert lb[:, world].min() < 0.01 and lb[:, world].min(axis=1).max() > 0.1  # near and far states
    d_n, a_n = native.clearance_profile(Q)
    d_p, a_p = python.clearance_profile(Q)
    assert np.allclose(d_n, d_p, rtol=0, atol=1e-9) and np.array_equal(a_n, a_p)


def test_clearance_started_on_the_library_thread_is_the_same(tmp_path):
    """``clearance_profile_start`` (the profile on the library's own thread, read later) gives the
    synchronous profile; a call made on the model meanwhile waits for it and is still right."""
    from manipplan.resolve import robot_for_spec
    from manipplan.scene import load_scene

    spec = load_scene(_mesh_scene(tmp_path))
    robot = robot_for_spec(spec)
    v = CertifiedValidator(make_checker(robot, spec.scene))
    if v.native_search is None:
        pytest.skip("the compiled library is not available here (tests/test_native.py says why)")
    Q = np.random.default_rng(3).uniform(robot.lower, robot.upper, (200, robot.dof))
    want_d, want_a = v.clearance_profile(Q)
    read = v.clearance_profile_start(Q)
    pairs = np.arange(min(5, v.native_search.P))
    mid = v.native_search.distances(Q[0], pairs)  # waits for the profile, then answers
    np.testing.assert_array_equal(mid, v.native_search.distances(Q[0], pairs))
    d, a = read()
    np.testing.assert_array_equal(d, want_d)
    np.testing.assert_array_equal(a, want_a)
    again = v.clearance_profile_start(Q[:50])  # one after another on the same model
    np.testing.assert_array_equal(again()[0], want_d[:50])


def test_the_answer_reports_the_clearance_of_its_own_trajectory():
    """The pipeline begins the profile on each timed trajectory while it is checked: the report's
    profile is the certified validator's on the returned trajectory's samples."""
    from manipplan.pipeline import run
    from manipplan.resolve import problem_from_spec
    from manipplan.scene import load_scene

    prob = problem_from_spec(load_scene(SCENES / "panda_table.yaml"))
    out = run(prob)
    assert out.ok, out.message
    ts = np.linspace(0.0, out.trajectory.duration, len(out.clearance))
    np.testing.assert_allclose(out.clearance_t, ts)
    v = CertifiedValidator(prob.checker)
    d, _arg = v.clearance_profile(out.trajectory.sample(ts)[0])
    np.testing.assert_allclose(out.clearance, d, rtol=0, atol=1e-12)
    assert out.min_clearance == pytest.approx(float(d.min()), abs=1e-12)


def _exhaustive_profile(v: CertifiedValidator, Q: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
    """The profile's rule without pruning: every candidate pair's hull distance, coal's mesh
    distance wherever the hull is within CLEARANCE_EXACT_WITHIN, every pair's own distance at the
    minimum row; (values, pairs, mesh distances asked)."""
    from manipplan.collision.certified import CLEARANCE_EXACT_WITHIN

    pd = v.distances
    z = np.zeros((len(v.tables.pa), v.robot.dof))
    lb, ub, _A = v._evaluate(Q, z, z)
    world = np.flatnonzero(v.tables.pw)
    out, arg, asked = np.full(len(Q), np.inf), np.full(len(Q), -1), 0
    cands = []
    for m in range(len(Q)):
        cand = world[lb[m, world] <= ub[m, world].min()]
        cands.append(cand)
        h = pd.hull_raw(Q[m], cand)
        need = ~pd.hull_exact[cand] & (h < CLEARANCE_EXACT_WITHIN)
        if need.any():
            h[need] = pd.exact_raw(Q[m], cand[need])
            asked += int(need.sum())
        out[m], arg[m] = h.min(), cand[int(np.argmin(h))]
    m = int(np.argmin(out))
    d = pd.exact_raw(Q[m], cands[m])
    asked += len(cands[m])
    out[m], arg[m] = d.min(), cands[m][int(np.argmin(d))]
    return out, arg, asked


def test_pruned_clearance_profile_is_the_exhaustive_one(mbm_ur5_problem):
    """The profile asks a mesh distance only while the pair's hull distance can beat the smallest
    value found: the same values and pairs as asking every one (compiled and Python), for fewer
    mesh distances, on the MBM UR5 (40k-triangle gripper meshes) near its table."""
    prob = mbm_ur5_problem("table_pick")
    v = CertifiedValidator(prob.checker)
    python = CertifiedValidator(prob.checker, search="python")
    qa, qb = prob.q_start, prob.q_goals[0]
    rng = np.random.default_rng(4)
    Q = np.vstack([qa + np.linspace(0, 1, 40)[:, None] * (qb - qa),
                   np.clip(qb + rng.normal(scale=0.05, size=(40, prob.robot.dof)), prob.robot.lower, prob.robot.upper)])
    want_d, want_a, asked = _exhaustive_profile(v, Q)
    for val in ([v] if v.native_search is None else [v, python]):
        n0 = val.distances.n_exact
        d, a = val.clearance_profile(Q)
        np.testing.assert_allclose(d, want_d, rtol=0, atol=1e-12)
        np.testing.assert_array_equal(a, want_a)
        assert val.distances.n_exact - n0 < asked, (val.distances.n_exact - n0, asked)
    assert np.isfinite(want_d).all() and want_d.min() < 0.02  # near contact: mesh distances asked
