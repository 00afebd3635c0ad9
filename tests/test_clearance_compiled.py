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
