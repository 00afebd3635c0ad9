"""The compiled exact checker (manipplan.collision.native) against coal's own full-model check
(``pin.computeCollisions``): the same answer on every state, batch and segment of MBM problems and
of the bundled scenes; and its build/fallback reporting."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from manipplan.collision import make_checker, native

REPO = Path(__file__).resolve().parents[1]


def _states(robot, rng, n: int) -> np.ndarray:
    """Uniform states plus short random walks from them (many near-contact states)."""
    Q = np.array([robot.random_q(rng) for _ in range(n // 2)])
    W = np.clip(Q + rng.normal(scale=0.15, size=Q.shape), robot.lower, robot.upper)
    return np.ascontiguousarray(np.vstack([Q, W]))


def _agree(robot, scene, rng, n: int = 400, n_seg: int = 40) -> tuple[int, int, int]:
    """Compare on n states and n_seg segments; returns (free, colliding, exact pair calls)."""
    nat = make_checker(robot, scene, "coal")
    assert nat.native is not None, nat.native_reason
    # the native request table takes the first request's fields and each pair's margin
    assert native.request_fields_uniform(nat.geom_data.collisionRequests, nat._pid_to_pin) == []
    plain = make_checker(robot, scene, "coal", broadphase=False)
    Q = _states(robot, rng, n)
    want = np.array([plain.is_valid(q) for q in Q])
    got = np.array([nat.is_valid(q) for q in Q])
    bad = np.flatnonzero(want != got)
    assert len(bad) == 0, f"{len(bad)} disagreements with coal, e.g. q={Q[bad[0]].tolist()} coal={want[bad[0]]}"
    np.testing.assert_array_equal(nat.is_valid_batch(Q), want)
    fallback = make_checker(robot, scene, "coal")
    fallback.native = None  # numba kernels + pin.computeCollision per pair
    for a, b in zip(Q[:n_seg], Q[n_seg:2 * n_seg], strict=True):
        b = a + 0.3 * (b - a)
        assert nat.segment_valid(a, b, 0.02) == fallback.segment_valid(a, b, 0.02)
    return int(want.sum()), int((~want).sum()), nat.n_exact


def test_matches_coal_on_mbm_problems(lib, mbm_dir, panda):
    from manipplan.resolve import mbm_pairs, problem_from_moveit
    from manipplan.scene import load_moveit

    rng = np.random.default_rng(7)
    free = hit = exact = 0
    for set_dir in sorted(p for p in (mbm_dir / "panda").iterdir() if p.is_dir()):
        for sc, rq in mbm_pairs(set_dir)[:2]:
            prob = problem_from_moveit(load_moveit(sc, rq), panda, time_limit=1.0, validation_backend="coal")
            if prob.issue is not None:
                continue
            f, h, x = _agree(prob.robot, prob.scene, rng)
            free, hit, exact = free + f, hit + h, exact + x
    # the comparison means something: both answers occur and coal decided many pairs
    assert free > 500 and hit > 200 and exact > 1000, (free, hit, exact)


@pytest.mark.parametrize("name", ["panda_bookshelf", "panda_cage", "panda_narrow_passage", "panda_shelf",
                                  "panda_table", "panda_thin_wall", "panda_upright_cup", "ur5_table",
                                  "xarm7_shelf", "planar_2r_posts", "planar_3r_shelf"])
def test_matches_coal_on_bundled_scenes(lib, name):
    from manipplan.resolve import problem_from_spec
    from manipplan.scene import load_scene

    prob = problem_from_spec(load_scene(REPO / "scenes" / f"{name}.yaml"))
    free, hit, exact = _agree(prob.robot, prob.scene, np.random.default_rng(3), n=300, n_seg=30)
    assert free > 0 and hit > 0 and exact > 0, (free, hit, exact)


def test_attached_objects_and_padding(lib, panda):
    """Box and mesh obstacles, an attached cylinder (on the hand), with and without padding (the
    requests' security margins)."""
    from manipplan.scene.model import AttachedObject, Obstacle, Pose, Scene, Shape

    T = panda.fk(panda.home)
    obs = tuple(Obstacle(f"b{i}", Shape("box", size=(0.3, 0.3, 0.3)), Pose(tuple(T[:3, 3] + off)))
                for i, off in enumerate(([0.25, 0.0, 0.0], [0.0, -0.3, 0.1], [0.0, 0.25, -0.3])))
    V = [(x, y, z) for x in (-0.1, 0.1) for y in (-0.05, 0.05) for z in (-0.2, 0.2)]
    F = [(0, 1, 3), (0, 3, 2), (4, 6, 7), (4, 7, 5), (0, 4, 5), (0, 5, 1), (2, 3, 7), (2, 7, 6),
         (0, 2, 6), (0, 6, 4), (1, 5, 7), (1, 7, 3)]
    mesh = Obstacle("slab", Shape("mesh", mesh_vertices=tuple(V), mesh_triangles=tuple(F)),
                    Pose(tuple(T[:3, 3] + [-0.2, 0.2, 0.0])))
    obs = (*obs, mesh)
    att = (AttachedObject("tool", "panda_hand", Shape("cylinder", radius=0.03, length=0.2), Pose((0.0, 0.0, 0.15))),)
    for pad in (0.0, 0.02):
        scene = Scene(obstacles=obs, attached=att, padding=pad)
        free, hit, _ = _agree(panda, scene, np.random.default_rng(11), n=300, n_seg=20)
        assert free > 0 and hit > 0


def test_reports_which_checker_runs(lib, panda, monkeypatch):
    from manipplan.scene.model import Scene

    chk = make_checker(panda, Scene(), "coal")
    assert chk.native is not None and chk.narrowphase.startswith("compiled")
    monkeypatch.setattr(native, "_STATE", {})
    monkeypatch.setenv("MANIPPLAN_NATIVE", "off")
    off = make_checker(panda, Scene(), "coal")
    assert off.native is None and "MANIPPLAN_NATIVE=off" in off.narrowphase
    q = panda.home
    assert off.is_valid(q) == chk.is_valid(q)


def test_failed_build_is_reported_not_retried(tmp_path, monkeypatch):
    """A compiler that fails: build() raises with the log's path, and the default mode then falls
    back with that reason instead of rebuilding in every process."""
    monkeypatch.setenv("MANIPPLAN_CACHE_DIR", str(tmp_path))
    monkeypatch.setenv("CXX", "false")
    monkeypatch.setattr(native, "_STATE", {})
    try:
        native._toolchain()
    except native.NativeUnavailable as exc:
        pytest.skip(f"no coal headers to build against: {exc}")
    with pytest.raises(native.NativeUnavailable, match="failed"):
        native.build()
    assert list((tmp_path / "native").glob("*.failed"))
    monkeypatch.setenv("MANIPPLAN_NATIVE", "auto")
    assert native.library() is None
    assert "earlier build failed" in native.status().reason
    assert not list((tmp_path / "native").glob("*.so"))


def test_build_without_the_module_when_python_headers_fail(lib, tmp_path, monkeypatch):
    """The CPython module is optional: when the compile with Python's headers fails, build()
    compiles the library again without them (the ctypes calls serve) instead of failing."""
    import dataclasses
    import stat

    monkeypatch.setenv("MANIPPLAN_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(native, "_STATE", {})
    tc = native._toolchain()
    if tc.python is None:
        pytest.skip("no Python headers here: the library is built without the module anyway")
    good = lib._name  # the library this session built (ctypes keeps its path)
    log = tmp_path / "calls.txt"
    cxx = tmp_path / "fake-c++"  # fails with the module's flags, else "compiles" (copies a good build)
    cxx.write_text(f"""#!/bin/sh
echo "$@" >> {log}
for a in "$@"; do [ "$a" = "-DMPN_PYTHON" ] && {{ echo "Python.h:1: error: broken" >&2; exit 1; }}; done
while [ $# -gt 0 ]; do [ "$1" = "-o" ] && {{ cp {good} "$2"; exit 0; }}; shift; done
exit 1
""")
    cxx.chmod(cxx.stat().st_mode | stat.S_IXUSR)
    monkeypatch.setenv("CXX", str(cxx))
    monkeypatch.setattr(native, "_toolchain", lambda: dataclasses.replace(tc))
    st = native.build()
    assert st.available and st.path and (tmp_path / "native").is_dir()
    calls = log.read_text().splitlines()
    assert len(calls) == 2 and "-DMPN_PYTHON" in calls[0] and "-DMPN_PYTHON" not in calls[1]
    assert f"-I{tc.python}" not in calls[1].split()
    assert not list((tmp_path / "native").glob("*.failed"))
    assert "without the CPython module" in st.reason
    (log_file,) = (tmp_path / "native").glob("*.nomodule")
    assert "Python.h:1: error: broken" in log_file.read_text()


def test_pair_distances_match_pin_compute_distance(lib, mbm_dir, panda):
    """The certified validator's per-pair distances (meshes and convex hulls), compiled, against
    pin.computeDistance on the same geometry models."""
    from manipplan.collision.certified import CertifiedValidator
    from manipplan.resolve import mbm_pairs, problem_from_moveit
    from manipplan.scene import load_moveit

    sc, rq = mbm_pairs(mbm_dir / "panda" / "bookshelf_small")[0]
    prob = problem_from_moveit(load_moveit(sc, rq), panda, time_limit=1.0, validation_backend="coal")
    v = CertifiedValidator(make_checker(prob.robot, prob.scene, "coal"))
    pd = v.distances
    assert pd.native is not None and v.native_search is pd.native
    py = pd._python()
    for gd in (py.gdata, py.gdata_hull):
        assert native.request_fields_uniform(gd.distanceRequests, pd.pin_idx, distance=True) == []
    rng = np.random.default_rng(5)
    pairs = np.arange(len(pd.pin_idx))
    n_neg, viol = 0, 0.0
    for q in _states(prob.robot, rng, 40):
        nat_m, nat_h = pd.exact_raw(q, pairs), pd.hull_raw(q, pairs)
        keep = pd.native
        pd.native = None  # Python: pin.updateGeometryPlacements + computeDistance
        try:
            py_m, py_h = pd.exact_raw(q, pairs), pd.hull_raw(q, pairs)
        finally:
            pd.native = keep
        np.testing.assert_allclose(nat_m, py_m, rtol=0, atol=1e-9)
        np.testing.assert_allclose(nat_h, py_h, rtol=0, atol=1e-9)
        viol = max(viol, float(np.max(nat_h - nat_m)))
        n_neg += int((nat_m < 0).sum())
    from manipplan.collision.certified.distances import _EXACT_TOL

    assert viol < _EXACT_TOL  # a hull's distance bounds its mesh's from below, within the tolerance
    assert n_neg > 0  # some states in contact: the signed (penetration) side is compared too


def test_auto_mode_builds_in_the_background_and_falls_back(tmp_path, monkeypatch):
    """Library missing, default mode: this process falls back at once (saying why) and starts one
    background build for the next process."""
    monkeypatch.setenv("MANIPPLAN_CACHE_DIR", str(tmp_path))
    monkeypatch.setenv("MANIPPLAN_NATIVE", "auto")
    monkeypatch.setattr(native, "_STATE", {})
    try:
        native._toolchain()
    except native.NativeUnavailable as exc:
        pytest.skip(f"no coal headers to build against: {exc}")
    calls = []
    monkeypatch.setattr(native, "_spawn_background_build", lambda: calls.append(1))
    assert native.library() is None and calls == [1]
    assert "background" in native.status().reason
    assert native.library() is None and calls == [1]  # decided once per process


@pytest.mark.parametrize("name", ["kinova", "z1", "ur10", "talos_arm"])
def test_matches_coal_on_other_registry_robots(lib, name):
    """Other arms (kinova has continuous joints; talos_arm is a group of a humanoid whose other
    joints are held), among boxes, a sphere and a cylinder placed around the arm's reach."""
    from manipplan.robot import Robot
    from manipplan.scene.model import Obstacle, Pose, Scene, Shape

    robot = Robot.load(name)
    rng = np.random.default_rng(21)
    tip = robot.fk(robot.home)[:3, 3]
    reach = max(0.3, float(np.linalg.norm(tip - robot.fk(robot.home * 0.0)[:3, 3])) + 0.2)
    shapes = [Shape("box", size=(0.2, 0.3, 0.15)), Shape("sphere", radius=0.1),
              Shape("cylinder", radius=0.06, length=0.4), Shape("box", size=(0.4, 0.1, 0.3))]
    obs = tuple(Obstacle(f"o{i}", s, Pose(tuple(tip + rng.uniform(-reach, reach, 3) * 0.5)))
                for i, s in enumerate(shapes))
    free, hit, exact = _agree(robot, Scene(obstacles=obs), rng, n=300, n_seg=20)
    assert free > 0 and hit > 0 and exact > 0, (free, hit, exact)


@pytest.mark.parametrize("missing", ["compiler", "eigen"])
def test_missing_toolchain_is_reported_not_rebuilt_forever(tmp_path, monkeypatch, missing):
    """No C++ compiler (CXX=/nonexistent, empty PATH) or no Eigen headers: the default mode falls
    back with that reason and starts no background build; build() records it in ``.failed`` (so a
    build started anyway is not repeated by every later process); stale ``.so.tmp`` files go."""
    import dataclasses
    import os
    import re
    import time

    monkeypatch.setenv("MANIPPLAN_CACHE_DIR", str(tmp_path))
    monkeypatch.setenv("MANIPPLAN_NATIVE", "auto")
    monkeypatch.setattr(native, "_STATE", {})
    try:
        tc = native._toolchain()
    except native.NativeUnavailable as exc:
        pytest.skip(f"no coal headers to build against: {exc}")
    if missing == "compiler":
        monkeypatch.setenv("CXX", "/nonexistent")
        monkeypatch.setenv("PATH", "")
        needle = "no C++ compiler"
    else:
        monkeypatch.setattr(native, "_toolchain", lambda: dataclasses.replace(tc, eigen=None))
        needle = "Eigen"
    calls = []
    monkeypatch.setattr(native, "_spawn_background_build", lambda: calls.append(1))
    assert native.library() is None and calls == []
    assert needle in native.status().reason and "background" not in native.status().reason
    assert "compiled checker unavailable" in native.describe() and needle in native.describe()

    folder = tmp_path / "native"
    folder.mkdir()
    stale = folder / "mpnative-old.so.tmp"
    stale.write_bytes(b"x")
    os.utime(stale, (time.time() - 7200, time.time() - 7200))
    fresh = folder / "mpnative-new.so.tmp"  # perhaps another build running now: kept
    fresh.write_bytes(b"x")
    with pytest.raises(native.NativeUnavailable, match=re.escape(needle)):
        native.build()
    failed = list(folder.glob("*.failed"))
    assert len(failed) == 1 and needle in failed[0].read_text()
    assert not stale.exists() and fresh.exists()


def test_check_batch_rejects_rows_of_the_wrong_width(lib, panda):
    """NativeModel.check_batch reads len(Q) * dof values: another width is a ValueError (it
    would read past the array, or answer for misaligned states), the right one still works."""
    from manipplan.scene.model import Scene

    chk = make_checker(panda, Scene(), "coal")
    assert chk.native is not None, chk.native_reason
    Q = np.array([panda.home, panda.home])
    with pytest.raises(ValueError, match=rf"shape \(n, {panda.dof}\), got \(2, {panda.dof - 1}\)"):
        chk.native.check_batch(Q[:, :-1])
    with pytest.raises(ValueError, match="got \\(2, 9\\)"):
        chk.native.check_batch(np.hstack([Q, Q[:, :2]]))
    with pytest.raises(ValueError, match="shape"):
        chk.native.check_batch(panda.home)  # one state, not a batch
    np.testing.assert_array_equal(chk.native.check_batch(Q), [chk.is_valid(q) for q in Q])


def test_build_key_covers_every_source(tmp_path, monkeypatch):
    """The library is one translation unit (mpnative.cpp) including its parts (mpn_*.hpp): the
    build key hashes each of them (editing any one rebuilds), they are exactly the files the
    sources include, and the wheel's package data ships them."""
    import fnmatch
    import re
    import shutil
    import tomllib

    try:
        tc = native._toolchain()
    except native.NativeUnavailable as exc:
        pytest.skip(f"no coal headers to build against: {exc}")
    files = native.sources()
    assert files[0] == native.SOURCE and all(f.is_file() for f in files)
    included = {n for f in files for n in re.findall(r'^#include "([^"]+)"', f.read_text(), re.M)}
    assert included == set(native.HEADERS)
    assert set(native.HEADERS) == {f.name for f in native.SOURCE.parent.glob("*.hpp")}
    data = tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["setuptools"]["package-data"]["manipplan"]
    for f in files:
        rel = f.relative_to(REPO / "manipplan").as_posix()
        assert any(fnmatch.fnmatch(rel, pat) for pat in data), f"{rel} is not package data"

    for f in files:
        shutil.copy(f, tmp_path / f.name)
    monkeypatch.setattr(native, "SOURCE", tmp_path / native.SOURCE.name)
    base = native._key(tc)
    assert native._key(tc) == base
    for f in files:
        p = tmp_path / f.name
        old = p.read_bytes()
        p.write_bytes(old + b"// edited\n")
        assert native._key(tc) != base, f"editing {f.name} does not change the build key"
        p.write_bytes(old)
    assert native._key(tc) == base


def test_module_calls_answer_as_the_ctypes_calls(lib, mbm_dir, panda):
    """The library's CPython module (mpn_python.hpp: ``check`` and ``segment_between`` without
    ctypes) is loaded from the same file as the ctypes library (one set of models) and answers
    exactly as the ctypes calls on the same model, for every way a state comes (a planner's list,
    a tuple, float64 rows, other dtypes, strided views); a wrong length or a non-number is a
    clear error, never a read past the values."""
    from manipplan.resolve import mbm_pairs, problem_from_moveit
    from manipplan.scene import load_moveit

    fm = native.fast()
    if fm is None:
        pytest.skip("the library was built without Python's headers (the ctypes calls serve)")
    assert fm.abi() == native.ABI
    sc, rq = mbm_pairs(mbm_dir / "panda" / "box")[0]
    prob = problem_from_moveit(load_moveit(sc, rq), panda, time_limit=1.0)
    chk = make_checker(prob.robot, prob.scene, "coal")
    nat = chk.native
    assert nat is not None and nat._fast_check is fm.check, chk.native_reason
    rng = np.random.default_rng(3)
    Q = _states(panda, rng, 300)
    slow = type(nat)(nat._lib, chk)  # the same model through ctypes only
    slow._fast_check = slow._fast_between = None
    want = np.array([slow.check(q) for q in Q])
    assert 30 < want.sum() < len(Q) - 30  # both answers occur
    for conv in (list, tuple, np.asarray, lambda q: np.asarray(q, dtype=np.float32).astype(np.float64),
                 lambda q: np.repeat(q, 2)[::2]):
        np.testing.assert_array_equal([nat.check(conv(q)) for q in Q], want)
    np.testing.assert_array_equal([chk.is_valid(q.tolist()) for q in Q], want)
    # np.float32 values: numbers, converted as float() converts them (the state rounded to float32)
    q32 = Q[0].astype(np.float32)
    assert nat.check(q32) == slow.check(q32.astype(np.float64))
    for a, b in zip(Q[:60], Q[60:120], strict=True):
        b = a + 0.4 * (b - a)
        for start_valid in (False, True):
            assert nat.segment_between(a.tolist(), list(b), 0.03, start_valid) == \
                slow.segment_between(a, b, 0.03, start_valid)
            assert nat.steps == slow.steps
    h, d = nat._h, nat.dof
    with pytest.raises(ValueError, match=f"expected {d} joint values, got {d - 1}"):
        fm.check(h, d, Q[0][:-1].tolist())
    with pytest.raises(ValueError, match=f"expected {d} joint values, got {d + 1}"):
        fm.check(h, d, np.r_[Q[0], 0.0])
    with pytest.raises(TypeError):
        fm.check(h, d, ["a"] * d)
    with pytest.raises(TypeError):
        fm.check(h, d, None)
    with pytest.raises(ValueError, match="dof must be"):
        fm.check(h, 0, [])
    with pytest.raises(TypeError):
        fm.check(h, d)
    with pytest.raises(native.NativeUnavailable, match="resolution must be > 0"):
        fm.segment_between(h, d, Q[0], Q[1], 0.0, False)


def test_indexed_calls_read_ompl_states(lib, mbm_dir, panda):
    """``indexed`` (mpn_python.hpp) reads a state as q[0] .. q[dof-1]: OMPL's RealVectorStates
    (the planner bridge's callbacks, ``SphereBroadphaseChecker.indexed_calls``) get the same
    verdicts as their values as a list, are counted in ``n_checks``, an item that is no number
    is a TypeError; after a held joint changes, the calls go through the rebuilt model."""
    from ompl import base as ob

    from manipplan.resolve import mbm_pairs, problem_from_moveit
    from manipplan.scene import load_moveit

    fm = native.fast()
    if fm is None:
        pytest.skip("the library was built without Python's headers (the ctypes calls serve)")
    sc, rq = mbm_pairs(mbm_dir / "panda" / "box")[0]
    prob = problem_from_moveit(load_moveit(sc, rq), panda, time_limit=1.0)
    chk = make_checker(prob.robot, prob.scene, "coal")
    calls = chk.indexed_calls()
    assert calls is not None, chk.native_reason
    state_valid, motion_valid = calls
    d = prob.robot.dof
    space = ob.RealVectorStateSpace(d)
    si = ob.SpaceInformation(space)

    def state(q):  # noqa: ANN001, ANN202
        s = si.allocState()
        for i, v in enumerate(q):
            s[i] = float(v)
        return s

    rng = np.random.default_rng(5)
    Q = _states(prob.robot, rng, 200)
    want = [chk.is_valid(q.tolist()) for q in Q]
    assert 20 < sum(want) < len(Q) - 20
    n0 = chk.n_checks
    assert [state_valid(state(q)) for q in Q] == want
    assert chk.n_checks == n0 + len(Q)
    free = [i for i, w in enumerate(want) if w]
    for i, j in zip(free[:30], free[30:60], strict=True):
        a, b = Q[i], Q[i] + 0.3 * (Q[j] - Q[i])
        assert motion_valid(state(a), state(b), 0.03) == chk.segment_valid(a, b, 0.03, start_valid=True)
    h = chk.native._h
    assert fm.check(h, d, Q[0].tolist(), True) == want[0]  # a list read by index: the same
    with pytest.raises(TypeError):
        fm.check(h, d, ["a"] * d, True)
    # a held joint changed (set_fixed_joints): the calls answer with the rebuilt model
    robot = prob.robot
    held = [n for n in robot.fixed_joint_names if n not in robot.mimic]
    assert held, "the Panda holds its finger joints"
    v0 = chk._held_version
    robot.set_fixed_joints({held[0]: 0.01})
    got = [state_valid(state(q)) for q in Q[:40]]
    assert chk._held_version == robot.held_version != v0  # the checker rebuilt its model
    assert got == [chk.is_valid(q.tolist()) for q in Q[:40]]


@pytest.mark.parametrize("name", ["panda", "kinova", "ur5", "torso"])
def test_compiled_fk_matches_pinocchio(lib, name, tmp_path):
    """Both compiled FKs (fk_into, which the certified search shares with the Python search, and
    check_state's fk_fast, fewer operations) give pinocchio's joint placements oMi to round-off,
    for revolute, continuous (kinova, torso's last joint) and prismatic (torso_lift) joints, at
    random states past the limits too."""
    import ctypes

    import pinocchio as pin

    from manipplan.robot import Robot
    from manipplan.scene.model import Scene

    if name == "torso":
        from test_any_robot import torso_arm

        robot = Robot.load(torso_arm(tmp_path))  # group arm_torso: the prismatic torso lift and the arm
    else:
        robot = Robot.load(name)
    nat = make_checker(robot, Scene(), "coal").native
    assert nat is not None
    m = robot.model
    data = m.createData()
    nj = m.njoints
    out = np.zeros((nj, 4, 4))
    kinds = {j.kind for j in robot.joints}
    assert name != "torso" or {"prismatic", "continuous"} <= kinds, kinds
    rng = np.random.default_rng(11)
    worst = 0.0
    for _ in range(50):
        q = robot.random_q(rng) + rng.normal(scale=0.5, size=robot.dof) * (rng.random() < 0.3)
        pin.forwardKinematics(m, data, robot.to_pin(q))
        want = np.array([data.oMi[j].homogeneous for j in range(nj)])
        qa = np.ascontiguousarray(q, dtype=float)
        for fast in (0, 1):
            assert lib.mpn_fk(nat._h, qa.ctypes.data_as(ctypes.c_void_p), fast,
                              out.ctypes.data_as(ctypes.c_void_p)) == nj
            worst = max(worst, float(np.abs(out - want).max()))
    assert worst < 1e-12, worst


@pytest.mark.parametrize("name", ["panda", "kinova", "mbm_ur5", "torso"])
def test_compiled_rnea_matches_pinocchio(lib, name, tmp_path, monkeypatch):
    """The library's RNEA (``mpn_rnea``, what ``inverse_dynamics_batch`` uses when the library is
    there) gives pinocchio's ``rnea`` torques (the full model, held joints at rest) to round-off:
    revolute, continuous (kinova) and prismatic (torso_lift) joints, held finger joints (panda:
    held open, the RNEA on the model with them locked),
    the MBM UR5 from its own URDF, gravity changed, a payload added; split over threads or not,
    every row the same; ``MANIPPLAN_NATIVE_RNEA=0`` gives Pinocchio's batch (the same torques)."""
    import pinocchio as pin

    from manipplan.robot import Robot

    if name == "torso":
        from test_any_robot import torso_arm

        robot = Robot.load(torso_arm(tmp_path))
    elif name == "mbm_ur5":
        path = Path(__file__).resolve().parents[2] / "shared" / "mbm" / "ur5" / "robot" / "ur5.urdf"
        if not path.is_file():
            pytest.skip(f"no {path}")
        robot = Robot.load(path)
    else:
        robot = Robot.load(name)
    # a private model: the gravity and payload below stay here (the Panda's fingers held open)
    robot = robot.with_fixed_joints({n: 0.03 for n in robot.fixed_joint_names if "finger" in n})
    km = robot._native_dynamics()
    assert km is not None, "the compiled RNEA is not used"
    # held joints (the Panda's fingers): the library's RNEA runs on the model with them locked,
    # their bodies merged into the hand (7 bodies instead of 9); nothing held (the UR5): the full one
    locked = robot._native_reduced_dynamics()
    assert (locked is not None) == (name == "panda")
    if locked is not None:
        assert locked[0].nj == km.nj - 2
    rng = np.random.default_rng(8)
    M = 60
    Q = np.array([robot.random_q(rng) for _ in range(M)])
    QD, QDD = rng.uniform(-2.0, 2.0, (M, robot.dof)), rng.uniform(-8.0, 8.0, (M, robot.dof))

    def reference() -> np.ndarray:
        data = robot.model.createData()
        return np.array([robot._v_map.T @ np.asarray(pin.rnea(robot.model, data, robot.to_pin(q), robot._v_map @ v,
                                                              robot._v_map @ a))
                         for q, v, a in zip(Q, QD, QDD, strict=True)])

    def check() -> np.ndarray:
        got = robot.inverse_dynamics_batch(Q, QD, QDD)
        want = reference()
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-10 * max(1.0, np.abs(want).max()))
        return got

    base = check()
    inert, g = robot._inertia_table(), np.asarray(robot.model.gravity.linear)
    np.testing.assert_array_equal(km.inverse_dynamics(Q, QD, QDD, inert, g, 1),
                                  km.inverse_dynamics(Q, QD, QDD, inert, g, 3))
    robot.model.gravity.linear = np.array([0.5, -0.2, -9.0])
    assert np.abs(check() - base).max() > 1e-3
    jid = robot.model.getJointId(robot.joint_names[-1])
    robot.model.appendBodyToJoint(jid, pin.Inertia(2.0, np.array([0.0, 0.05, 0.1]), np.eye(3) * 1e-2),
                                  pin.SE3.Identity())
    check()
    monkeypatch.setenv("MANIPPLAN_NATIVE_RNEA", "0")
    assert robot._native_dynamics() is None
    np.testing.assert_allclose(robot.inverse_dynamics_batch(Q, QD, QDD), reference(), rtol=0, atol=1e-9)
    with pytest.raises(ValueError, match="expected q, qd, qdd of one shape"):
        km.inverse_dynamics(Q, QD[:-1], QDD, inert, g)


@pytest.mark.parametrize("name", ["panda", "torso"])
def test_compiled_rnea_rows_do_not_depend_on_their_block(lib, name, tmp_path):
    """mpn_rnea runs its recursion on blocks of samples (the lanes of a vector): a sample's
    torques are the same to the bit in any block, in a partial last block, alone, and in any
    thread's share (61 rows: blocks of 4 leave one spare lane; permuted, one at a time, 3 threads)."""
    from manipplan.robot import Robot

    if name == "torso":
        from test_any_robot import torso_arm

        robot = Robot.load(torso_arm(tmp_path))
    else:
        robot = Robot.load(name)
    km = robot._native_dynamics()
    assert km is not None
    inert, g = robot._inertia_table(), np.asarray(robot.model.gravity.linear)
    rng = np.random.default_rng(11)
    M = 61
    Q = np.array([robot.random_q(rng) for _ in range(M)])
    QD, QDD = rng.uniform(-2.0, 2.0, (M, robot.dof)), rng.uniform(-8.0, 8.0, (M, robot.dof))
    full = km.inverse_dynamics(Q, QD, QDD, inert, g, 1)
    perm = rng.permutation(M)
    np.testing.assert_array_equal(km.inverse_dynamics(Q[perm], QD[perm], QDD[perm], inert, g, 1), full[perm])
    np.testing.assert_array_equal(km.inverse_dynamics(Q, QD, QDD, inert, g, 3), full)
    for k in (0, 29, 60):
        np.testing.assert_array_equal(km.inverse_dynamics(Q[k:k + 1], QD[k:k + 1], QDD[k:k + 1], inert, g, 1),
                                      full[k:k + 1])


def test_reduced_rnea_shared_by_robots_of_one_model_and_held_values(lib):
    """Robots of one loaded model with the same held values (a MoveIt problem's robot is a new
    Robot each time) share the locked model the compiled RNEA runs on; other held values get
    their own, and each gives the full model's torques (the fingers' position moves the hand's
    centre of mass: a model shared across held values would be caught)."""
    import pinocchio as pin

    from manipplan.robot import Robot

    base = Robot.load("panda")
    fingers = [n for n in base.fixed_joint_names if "finger" in n]
    a, b = (base.with_fixed_joints({n: 0.035 for n in fingers}) for _ in range(2))
    c = base.with_fixed_joints({n: 0.002 for n in fingers})
    ra, rb, rc = (r._native_reduced_dynamics() for r in (a, b, c))
    assert ra is not None and ra is rb and rc is not None and rc is not ra
    rng = np.random.default_rng(4)
    Q = np.array([a.random_q(rng) for _ in range(30)])
    QD, QDD = rng.uniform(-2.0, 2.0, Q.shape), rng.uniform(-8.0, 8.0, Q.shape)
    for r in (a, c):
        data = r.model.createData()
        want = np.array([r._v_map.T @ np.asarray(pin.rnea(r.model, data, r.to_pin(q), r._v_map @ v, r._v_map @ w))
                         for q, v, w in zip(Q, QD, QDD, strict=True)])
        np.testing.assert_allclose(r.inverse_dynamics_batch(Q, QD, QDD), want, rtol=1e-12, atol=1e-9)
    assert np.abs(a.inverse_dynamics_batch(Q, QD, QDD) - c.inverse_dynamics_batch(Q, QD, QDD)).max() > 1e-6
