"""Tasks (manipplan.task): the bundled pick-and-place tasks solve for 10 seeds, every stage is
collision-free under python-fcl at <= 0.01 rad with the object attached or placed as the task
says, placed objects land within 1 mm, LIN stages stay within 1 mm of their line, the IK
solution is chosen so that the approach line is feasible."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from manipplan.collision import make_checker
from manipplan.task import load_task, plan_task
from manipplan.task.spec import LinStage, PlaceTarget

ROOT = Path(__file__).resolve().parents[1]
TASKS = ROOT / "scenes" / "tasks"
DATA = Path(__file__).resolve().parent / "data"
SEEDS = range(10)


def _fcl_samples(traj, max_step: float = 0.01) -> np.ndarray:
    """States along the timed trajectory, consecutive ones <= max_step [rad] apart (every joint,
    Euclidean), from a 1 kHz sampling: the python-fcl check below uses these."""
    n = max(2, int(np.ceil(traj.duration * 1000.0)) + 1)
    Q = traj.sample(np.linspace(0.0, traj.duration, n))[0]
    assert np.max(np.linalg.norm(np.diff(Q, axis=0), axis=1)) < max_step  # 1 kHz is fine enough
    keep = [0]
    for i in range(1, len(Q)):
        if np.linalg.norm(Q[i] - Q[keep[-1]]) > 0.9 * max_step:
            keep.append(i - 1 if i - 1 > keep[-1] else i)
    keep.append(len(Q) - 1)
    S = Q[sorted(set(keep))]
    assert np.max(np.linalg.norm(np.diff(S, axis=0), axis=1)) <= max_step + 1e-12
    return S


_FCL: dict = {}


def _fcl(robot, scene):
    key = (id(robot), scene)
    if key not in _FCL:
        _FCL[key] = make_checker(robot, scene, "fcl")
    return _FCL[key]


def independent_check(res) -> int:
    """Every stage collision-free under python-fcl at <= 0.01 rad in the world it was planned
    in; objects never jump between stages (they move with their link or stay put). Returns the
    number of states checked."""
    n = 0
    prev = None
    for s in res.stages:
        w = s.world
        scene = w.scene(s.allow)
        # the world is the one the previous stage left: objects where they were
        if prev is not None:
            for name in w.object_names():
                a = prev.world_after.object_pose(name, prev.q_end)
                b = w.object_pose(name, s.q_start)
                assert np.allclose(a, b, atol=1e-9), (s.name, name)
            assert np.allclose(prev.q_end, s.q_start)
        if s.trajectory is not None:
            traj = s.trajectory
            q0, qd0, _ = traj.sample(0.0)
            q1, qd1, _ = traj.sample(traj.duration)
            r = w.robot  # continuous joints: equal up to whole turns
            assert np.abs(r.distance(q0, s.q_start)).max() < 1e-9 and np.abs(r.distance(q1, s.q_end)).max() < 1e-9
            assert np.abs(qd0).max() < 1e-6 and np.abs(qd1).max() < 1e-6  # at rest at both ends
            chk = _fcl(w.robot, scene)
            S = _fcl_samples(traj)
            ok = chk.is_valid_batch(S)
            assert ok.all(), f"stage {s.name}: {chk.explain(S[int(np.argmin(ok))])}"
            n += len(S)
        elif s.kind == "gripper":  # the finger sweep at <= 1 mm steps, arm at rest
            probe = w.robot.with_fixed_joints({})  # its held joints are set per sample below
            chk = make_checker(probe, scene, "fcl")
            span = max(abs(s.held_end[k] - s.held_start[k]) for k in s.held_end)
            for j in np.linspace(0.0, 1.0, max(2, int(np.ceil(span / 0.001)) + 1)):
                vals = {k: (1 - j) * s.held_start[k] + j * s.held_end[k] for k in s.held_end}
                probe.set_fixed_joints(vals)
                assert chk.is_valid(s.q_start), (s.name, vals, chk.explain(s.q_start))
                n += 1
        else:  # attach / detach: the state it leaves, with the next stage's allowed pairs
            nxt = res.stages[s.index + 1] if s.index + 1 < len(res.stages) else None
            allow = nxt.allow if nxt is not None else ()
            assert _fcl(s.world_after.robot, s.world_after.scene(allow)).is_valid(s.q_end), s.name
        prev = s
    return n


def line_deviation(s, tool: str) -> float:
    """Largest distance [m] of the tool from the straight line of a lin stage (1 kHz samples)."""
    traj = s.trajectory
    r = s.world.robot
    frame = s.line_frame
    Q = traj.sample(np.linspace(0.0, traj.duration, max(2, int(traj.duration * 1000) + 1)))[0]
    P = np.array([r.fk(q, frame)[:3, 3] for q in Q])
    a, b = P[0], P[-1]
    d = b - a
    u = np.clip((P - a) @ d / (d @ d), 0.0, 1.0)
    return float(np.max(np.linalg.norm(P - (a + u[:, None] * d), axis=1)))


def _check_lines_and_places(res) -> None:
    spec = res.spec
    for s in res.stages:
        st = spec.stages[s.index]
        if isinstance(st, LinStage):
            assert line_deviation(s, spec.tool) < 1e-3, s.name
            r = s.world.robot
            T0, T1 = r.fk(s.q_start, s.line_frame), r.fk(s.q_end, s.line_frame)
            if st.by is not None:  # the line has the length and direction asked for
                want = T0[:3, :3] @ np.array(st.by) if st.axes == "tool" else np.array(st.by)
                assert np.linalg.norm((T1[:3, 3] - T0[:3, 3]) - want) < 1e-3, s.name
    # every place target: the object lands within 1 mm (and 0.01 rad) of it
    for s in res.stages:
        st = spec.stages[s.index]
        t = st.target if isinstance(st, LinStage) else getattr(st, "goal", None)
        if isinstance(t, PlaceTarget):
            name = t.object or s.world.attached[0].name
            T = s.world.object_pose(name, s.q_end)
            assert np.linalg.norm(T[:3, 3] - np.array(t.pose.position)) < 1e-3, s.name
            R = T[:3, :3].T @ t.pose.rotation
            assert np.arccos(np.clip((np.trace(R) - 1) / 2, -1, 1)) < 1e-2, s.name


@pytest.fixture(scope="module", params=["panda_pick_place.yaml", "ur5_pick_place.yaml"])
def solved(request):
    spec = load_task(TASKS / request.param)
    return spec, [plan_task(spec, seed=seed) for seed in SEEDS]


def test_bundled_tasks_solve_for_10_seeds(solved):
    spec, results = solved
    for seed, res in zip(SEEDS, results, strict=True):
        assert res.ok, f"seed {seed}: {res.message}"
        assert len(res.stages) == len(spec.stages)
        assert all(s.ok for s in res.stages)


def test_bundled_tasks_independent_fcl_check(solved):
    _, results = solved
    for res in results:
        assert independent_check(res) > 100


def test_bundled_tasks_lines_and_placement(solved):
    spec, results = solved
    for res in results:
        _check_lines_and_places(res)
        # the placed object stays where it was put until the end, within 1 mm of its place pose
        placed = [s for s in res.stages if s.placed]
        assert placed
        for s in placed:
            for name, pose in s.placed.items():
                end = res.object_poses(np.array([res.duration]))[name][0]
                assert np.linalg.norm(end[:3, 3] - np.array(pose.position)) < 1e-9
        last_place = [st for st in spec.stages if isinstance(getattr(st, "target", None), PlaceTarget)][-1]
        name = last_place.target.object or "box"
        end = res.object_poses(np.array([res.duration]))[name][0]
        assert np.linalg.norm(end[:3, 3] - np.array(last_place.target.pose.position)) < 1e-3


def test_stage_limits(solved):
    """A stage's `limits` scale that stage's velocity limits (the Panda's approach at 0.2)."""
    spec, results = solved
    for st in spec.stages:
        lim = getattr(st, "limits", None)
        if not lim:
            continue
        for res in results:
            s = res.stages[spec.stages.index(st)]
            r = s.world.robot
            traj = s.trajectory
            qd = traj.sample(np.linspace(0.0, traj.duration, 500))[1]
            vmax = r.velocity_limits * lim["velocity_scaling"]
            assert np.all(np.abs(qd) <= vmax * (1 + 1e-3) + 1e-9), s.name
            assert s.outcome.options.velocity_scaling == lim["velocity_scaling"]


def test_carried_object_moves_with_the_hand(solved):
    _, res = solved[0], solved[1][0]
    attach = next(s for s in res.stages if s.kind == "attach")
    detach = next(s for s in res.stages if s.kind == "detach")
    link = attach.world_after.held_object("box").link
    ts = np.linspace(attach.t_start, detach.t_start, 40)
    poses = res.object_poses(ts)["box"]
    Q, _, idx = res.sample(ts)
    rel = [np.linalg.inv(res.stages[i].world.robot.fk(q, link)) @ P for q, P, i in zip(Q, poses, idx, strict=True)]
    assert all(np.allclose(r, rel[0], atol=1e-9) for r in rel)  # rigid on the link while carried
    moved = np.linalg.norm(poses[-1][:3, 3] - poses[0][:3, 3])
    assert moved > 0.2
    before = res.object_poses(np.array([0.0, attach.t_start]))["box"]
    assert np.allclose(before[0], before[1])  # on the table until grasped


def test_second_ik_solution_is_used_when_the_first_blocks_the_approach():
    res = plan_task(DATA / "task_second_ik.yaml")
    assert res.ok, res.message
    ik = res.stages[0].ik
    assert ik["solutions"] == 2 and ik["used"] == 2
    assert "approach" in ik["rejected"][0]["reason"] and "post" in ik["rejected"][0]["reason"]
    assert independent_check(res) > 10
    assert line_deviation(res.stages[1], None) < 1e-3
    # without the post, the nearer solution is the one used
    from dataclasses import replace

    spec = load_task(DATA / "task_second_ik.yaml")
    free = replace(spec, scene=replace(spec.scene, scene=replace(spec.scene.scene, obstacles=())))
    res2 = plan_task(free)
    assert res2.ok and res2.stages[0].ik["used"] == 1
    # the report says which solution was used
    from manipplan.task.report import task_report

    rep = task_report(res)
    assert rep["stages"][0]["ik"]["used"] == 2


def test_task_json_document(tmp_path):
    from manipplan.task.report import task_document, task_report

    res = plan_task(DATA / "task_second_ik.yaml")
    doc = task_document(res, task_report(res), rate_hz=50)
    assert doc["status"] == "solved" and [s["name"] for s in doc["stages"]] == ["pregrasp", "approach"]
    tl = doc["timeline"]
    assert tl["t"][0] == 0 and abs(tl["t"][-1] - res.duration) < 1e-6  # rounded to 1 µs
    assert len(tl["q"]) == len(tl["t"]) == len(tl["stage"])
    assert doc["stages"][1]["line"]["max_deviation_m"] < 1e-3
    assert doc["objects"] == {} and list(doc["static_objects"]) == ["post"]
    assert doc["static_objects"]["post"]["position"] == [0.4535, 0.175, 0.0]


def test_place_relative_to_another_object(tmp_path):
    """A place pose in the frame of another object (the table): the box lands there, within 1 mm."""
    import yaml

    d = yaml.safe_load((TASKS / "ur5_pick_place.yaml").read_text())
    table = np.array([0.55, 0.0, -0.02])  # the table's pose in the file (identity rotation)
    for st in d["stages"]:
        if st.get("name") in ("over_wall", "lower"):
            p = np.array(st["place"]["position"])
            st["place"]["position"] = (p - table).tolist()
            st["place"]["relative_to"] = "table"
    f = tmp_path / "rel.yaml"
    f.write_text(yaml.safe_dump(d, sort_keys=False))
    res = plan_task(f)
    assert res.ok, res.message
    end = res.object_poses(np.array([res.duration]))["box"][0]
    assert np.linalg.norm(end[:3, 3] - np.array([0.45, 0.28, 0.04])) < 1e-3
    assert independent_check(res) > 100
