"""Self pairs' cell tables (``collision/native/tables.py``, ``mpn_tables.hpp``): a pair of meshes
whose relative pose one or two joints set is skipped at a state when its table's distance bound
at the state's cell exceeds how far the state lies from the cell's centre. Each proof is checked
against coal on the pair's own meshes, the checker's verdicts against the checker without tables
and coal's full model, and the tables' disk cache against a damaged entry."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from manipplan.collision import make_checker
from manipplan.collision.native import tables


def _ur5(request, which: str):  # noqa: ANN202 - Robot
    from manipplan.robot import Robot

    if which == "mbm_ur5":
        urdf = request.getfixturevalue("mbm_dir") / "ur5" / "robot" / "ur5.urdf"
        if not urdf.exists():
            pytest.skip("the MBM UR5 robot is not here")
        return Robot.load(str(urdf))
    return Robot.load(which)


def _pair_of(checker, sp: int) -> tuple[int, str, str]:  # noqa: ANN001
    """(pin pair index, names) of the checker's self pair ``sp`` (sphere-model order)."""
    nw = len(checker.model.wp_g)
    first, second, _ = checker._pair_info[int(checker._pid_to_pin[nw + sp])]
    gm = checker.geom_model
    k = gm.findCollisionPair(pin.CollisionPair(min(first, second), max(first, second)))
    return k, gm.geometryObjects[first].name, gm.geometryObjects[second].name


@pytest.mark.parametrize("which", ["ur5", "mbm_ur5"])
def test_a_table_proves_a_pair_apart_only_where_coal_finds_it_apart(lib, request, which):
    """Seeded configurations over each table's joints (the MBM UR5's base and upper arm come within
    2 cm at every one, and touch at some): wherever a table proves its pair apart, coal finds the
    pair's meshes apart; the tables prove most of the free ones; colliding ones are among the
    samples (a bound 10x too small proves some of them: this test then fails)."""
    robot = _ur5(request, which)
    checker = make_checker(robot, None, "coal")
    nat = checker.native
    assert nat.table_pairs >= 2 and len(nat.table_sp) == nat.table_pairs
    gm, gd = checker.geom_model, checker.geom_data
    rng = np.random.default_rng(5)
    Q = rng.uniform(robot.lower, robot.upper, (2500, robot.dof))
    names, hits, proven, free = set(), 0, 0, 0
    for q in Q:
        ok = tables.proofs(nat, q)
        pin.updateGeometryPlacements(robot.model, robot.data, gm, gd, robot.to_pin(q))
        for t, sp in enumerate(nat.table_sp):
            k, a, b = _pair_of(checker, sp)
            names.add(frozenset((a, b)))
            hit = pin.computeCollision(gm, gd, k)
            assert not (hit and ok[t]), f"{a}-{b} proven apart in collision at {q.tolist()}"
            hits += hit
            proven += bool(ok[t])
            free += not hit
    if which == "mbm_ur5":  # (the registry's SRDF disables this pair)
        assert frozenset(("base_link_0", "upper_arm_link_0")) in names
        # pairs moved by three joints, one side swept about its own joint (forearm / wrist 3, ...)
        assert sum(s > 0 for s in nat.table_swept) >= 2, nat.table_swept
    assert hits > 100, hits
    assert proven > 0.75 * free, (proven, free)


def test_tables_leave_the_verdicts_unchanged(lib, request):
    """The MBM UR5 with and without tables, and coal's full model: the same verdict at every one of
    seeded random states and states near self-contact; the tables decide many pair tests."""
    robot = _ur5(request, "mbm_ur5")
    on = make_checker(robot, None, "coal")
    off = make_checker(robot, None, "coal")
    off.native = type(on.native)(on.native._lib, off, pair_tables=False)
    assert off.native.table_pairs == 0 and on.native.table_pairs > 0
    plain = make_checker(robot, None, "coal", broadphase=False)
    rng = np.random.default_rng(11)
    Q = rng.uniform(robot.lower, robot.upper, (1500, robot.dof))
    # near self-contact: the shoulder lift and the elbow swept around configurations at contact
    near = [q for q in Q if not plain.is_valid(q)][:60]
    Q = np.vstack([Q, *[q + rng.normal(0.0, 0.05, (8, robot.dof)) for q in near]])
    Q = np.clip(Q, robot.lower, robot.upper)
    for q in Q:
        v = plain.is_valid(q)
        assert on.native.check(q) == v and off.native.check(q) == v, q.tolist()
    decided, _ = on.native.table_cleared()
    assert decided > len(Q) // 2, decided


def _mesh_torso(tmp_path):  # noqa: ANN202 - Path
    """A base, a prismatic torso and a yaw joint on it carrying a boom over the base: the base-boom
    pair is moved by the torso's travel (bounded) and the swing (periodic), all meshes."""
    import trimesh

    box = tmp_path / "box.stl"
    trimesh.creation.box((1.0, 1.0, 1.0)).export(box)

    def link(name: str, size, xyz) -> str:  # noqa: ANN001
        return (f'<link name="{name}"><inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" '
                f'ixy="0" ixz="0" iyz="0"/></inertial><collision><origin xyz="{xyz}"/><geometry>'
                f'<mesh filename="{box}" scale="{size}"/></geometry></collision></link>')

    urdf = tmp_path / "torso_mesh.urdf"
    urdf.write_text(
        '<?xml version="1.0"?><robot name="torso_mesh">'
        + link("base_link", "0.6 0.6 0.1", "0 0 0.05") + link("torso", "0.1 0.1 0.4", "0 0 0.2")
        + link("boom", "0.5 0.06 0.06", "0.25 0 0")
        + '<joint name="lift" type="prismatic"><parent link="base_link"/><child link="torso"/>'
          '<origin xyz="0 0 0.1"/><axis xyz="0 0 1"/><limit lower="0" upper="0.3" effort="50" velocity="1"/></joint>'
        + '<joint name="yaw" type="continuous"><parent link="torso"/><child link="boom"/>'
          '<origin xyz="0 0 0.2"/><axis xyz="0 1 0"/><limit effort="50" velocity="1"/></joint></robot>')
    (tmp_path / "torso_mesh.srdf").write_text(
        '<?xml version="1.0"?><robot name="torso_mesh"><group name="arm"><joint name="lift"/>'
        '<joint name="yaw"/></group></robot>')
    return urdf


def test_a_prismatic_and_a_continuous_joint(lib, tmp_path):
    """The boom, swung down on its (pitch) joint, hits the base: the table's grid
    is bounded in the torso's travel and periodic in the yaw; proofs hold against coal at seeded
    states (the limits and yaw turns beyond 2 pi included), and none is given outside the travel."""
    from manipplan.robot import Robot

    robot = Robot.load(str(_mesh_torso(tmp_path)))
    checker = make_checker(robot, None, "coal")
    nat = checker.native
    assert nat.table_pairs == 1
    k, a, b = _pair_of(checker, nat.table_sp[0])
    assert {a, b} == {"base_link_0", "boom_0"}
    gm, gd = checker.geom_model, checker.geom_data
    rng = np.random.default_rng(2)
    Q = np.column_stack([rng.uniform(0.0, 0.3, 3000), rng.uniform(-9.0, 9.0, 3000)])
    Q[:100, 0] = 0.0
    Q[100:200, 0] = 0.3
    hits = proven = 0
    for q in Q:
        pin.updateGeometryPlacements(robot.model, robot.data, gm, gd, robot.to_pin(q))
        hit = pin.computeCollision(gm, gd, k)
        ok = bool(tables.proofs(nat, q)[0])
        assert not (hit and ok), q.tolist()
        hits += hit
        proven += ok
    assert hits > 100 and proven > 1000, (hits, proven)
    assert not tables.proofs(nat, np.array([0.31, 0.0]))[0]
    assert not tables.proofs(nat, np.array([-0.01, 0.0]))[0]


def test_tables_are_cached_on_disk_and_a_damaged_entry_is_refused(lib, tmp_path, monkeypatch):
    from manipplan import _cache
    from manipplan.robot import Robot

    monkeypatch.setenv("MANIPPLAN_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setattr(tables, "_TABLES", {})
    robot = Robot.load(str(_mesh_torso(tmp_path)))
    first = make_checker(robot, None, "coal").native
    assert first.table_cleared()[1] > 0  # filled here
    entries = list((tmp_path / "cache" / "tables").glob("*.npz"))
    assert len(entries) == 1
    cells = np.asarray(first._keep[-1]).copy()
    tables._TABLES.clear()
    again = make_checker(robot, None, "coal").native
    assert again.table_cleared()[1] == 0  # loaded
    np.testing.assert_array_equal(np.asarray(again._keep[-1]), cells)
    # a damaged entry (one cell changed, the digest kept) is computed again
    hit = _cache.load_arrays("tables", entries[0].stem)
    damaged = hit["cells"].copy()
    damaged[0] = 255 - damaged[0]
    _cache.save_arrays("tables", entries[0].stem, cells=damaged, digest=hit["digest"])
    tables._TABLES.clear()
    third = make_checker(robot, None, "coal").native
    assert third.table_cleared()[1] > 0
    np.testing.assert_array_equal(np.asarray(third._keep[-1]), cells)


def test_swept_hulls_are_built_once_and_cached_on_disk(lib, request, tmp_path, monkeypatch):
    """The MBM UR5's swept hulls: built (qhull on every turned copy) by the first checker only;
    the next checker in the process reuses them, a new process (the in-process caches emptied)
    rebuilds them from the vertices and triangles saved in the cache folder (without qhull), and
    from an older entry's vertices alone; every time the same tables, with the same proofs at
    seeded states."""
    robot = _ur5(request, "mbm_ur5")
    monkeypatch.setenv("MANIPPLAN_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setattr(tables, "_TABLES", {})
    monkeypatch.setattr(tables, "_SWEPT", {})
    built = []
    real = tables._turned_copies

    def counting(P, a):  # noqa: ANN001, ANN202 - one call per hull built from the turned copies
        built.append(len(P))
        return real(P, a)

    monkeypatch.setattr(tables, "_turned_copies", counting)
    Q = np.random.default_rng(2).uniform(robot.lower, robot.upper, (300, robot.dof))
    first = make_checker(robot, None, "coal").native
    n_swept = sum(s > 0 for s in first.table_swept)
    assert n_swept >= 2 and len(built) == n_swept
    assert len(list((tmp_path / "cache" / "tables").glob("swept-*.npz"))) == n_swept
    want = [tables.proofs(first, q) for q in Q]
    second = make_checker(robot, None, "coal").native  # same process: nothing built
    tables._TABLES.clear()
    tables._SWEPT.clear()
    third = make_checker(robot, None, "coal").native  # "new process": from the saved vertices
    assert len(built) == n_swept
    # entries of an older kind (the hull's vertices only, no triangles): hulled again from those
    # vertices (not from the turned copies) and stored with their triangles
    import hashlib

    from manipplan import _cache

    for f in (tmp_path / "cache" / "tables").glob("swept-*.npz"):
        with np.load(f) as z:
            pts = np.ascontiguousarray(z["pts"])
        _cache.save_arrays("tables", f.stem, pts=pts, digest=np.array(hashlib.sha256(pts.tobytes()).hexdigest()))
    tables._TABLES.clear()
    tables._SWEPT.clear()
    fourth = make_checker(robot, None, "coal").native
    assert len(built) == n_swept
    assert all("tris" in np.load(f).files for f in (tmp_path / "cache" / "tables").glob("swept-*.npz"))
    for nat in (second, third, fourth):
        assert nat.table_swept == first.table_swept
        for q, w in zip(Q, want, strict=True):
            np.testing.assert_array_equal(tables.proofs(nat, q), w)
