"""The task report: one plain dict (every figure the terminal, JSON and the viewer show) and
the JSON document with the combined timeline and the objects' poses over time
(``docs/tasks.md``)."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from .result import StageResult, TaskResult

TASK_SCHEMA_VERSION = 1


def _f(x: Any) -> float | None:  # noqa: ANN401
    try:
        v = float(x)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


def _pose(T: np.ndarray) -> dict[str, list[float]]:
    from ..scene.model import Pose

    p = Pose.from_matrix(T)
    return {"position": [round(v, 6) for v in p.position], "quat_xyzw": [round(v, 6) for v in p.quat_xyzw]}


def _stage(s: StageResult) -> dict[str, Any]:
    o = s.outcome
    d: dict[str, Any] = {
        "index": s.index, "name": s.name, "type": s.kind, "status": s.status.value, "message": s.message,
        "t_start_s": _f(s.t_start), "duration_s": _f(s.duration),
        "planning_time_s": _f(s.timings.get("planning")), "time_s": _f(s.timings.get("total")),
        "allowed_pairs": [list(p) for p in s.allow],
        "checks": list(s.checks), "notes": list(dict.fromkeys(s.notes)),
    }
    if o is not None:
        d["planner"] = o.plan.planner
        d["seed"] = o.plan.seed
        d["path"] = None if s.path is None else [[round(float(v), 6) for v in q] for q in s.path]
        d["min_clearance_m"] = _f(o.min_clearance)
        d["clearance_pair"] = list(o.min_clearance_pair) if o.min_clearance_pair[0] else None
        d["peak_torque_pct"] = _f(o.peak_torque_pct)  # None: not checked (no effort limits)
        if s.world is not None and s.world.attached:
            d["torque_model"] = s.world.payload_text()
    if s.ik is not None:
        d["ik"] = {k: v for k, v in s.ik.items()}
    if s.line is not None:
        d["line"] = {"frame": s.line_frame, "start": [round(float(v), 6) for v in s.line[0]],
                     "end": [round(float(v), 6) for v in s.line[1]],
                     "length_m": _f(np.linalg.norm(s.line[1] - s.line[0])),
                     "max_deviation_m": _f(s.line_deviation)}
    if s.held_start != s.held_end:
        d["held_joints"] = {"from": dict(s.held_start), "to": dict(s.held_end)}
    if s.placed:
        d["placed"] = {n: {"position": list(p.position), "quat_xyzw": list(p.quat_xyzw)} for n, p in s.placed.items()}
    if s.world is not None:
        d["attached"] = [{"object": a.name, "link": a.link, "touch_links": list(a.touch_links)}
                         for a in s.world.attached]
    return d


def task_report(res: TaskResult) -> dict[str, Any]:
    """The report dict of a planned task."""
    spec = res.spec
    robot = res.stages[0].world.robot if res.stages and res.stages[0].world is not None else None
    return {
        "schema_version": TASK_SCHEMA_VERSION,
        "task": spec.name,
        "source": str(spec.source) if spec.source else None,
        "description": spec.description,
        "robot": robot.name if robot is not None else spec.scene.robot.name,
        "joint_names": list(res.joint_names),
        "held_joint_names": list(res.held_names),
        "tool": spec.tool or (robot.tip_frame if robot is not None else None),
        "status": res.status.value,
        "message": res.message,
        "failed_stage": res.failed_stage,
        "stages_total": len(spec.stages),
        "stages_planned": len(res.stages),
        "duration_s": _f(res.duration),
        "timings_s": {k: _f(v) for k, v in res.timings.items()},
        "stages": [_stage(s) for s in res.stages],
        "not_planned": [{"index": i, "name": st.name, "type": st.kind}
                        for i, st in enumerate(spec.stages) if i >= len(res.stages)],
        "notes": list(dict.fromkeys(res.notes)),
    }


def task_document(res: TaskResult, rep: dict[str, Any] | None = None, *, rate_hz: float = 100.0) -> dict[str, Any]:
    """The JSON document: the report plus the combined timeline (``t``, joint values, held
    joint values, stage index), the pose at those times of every object attached at some point
    (``objects``) and the pose of the others (``static_objects``), when the task solved."""
    doc = dict(rep or task_report(res))
    if res.ok and res.stages:
        ts = res.timeline(rate_hz)
        Q, H, idx = res.sample(ts)
        poses = res.object_poses(ts)
        doc["timeline"] = {
            "rate_hz": rate_hz, "t": [round(float(t), 6) for t in ts],
            "q": [[round(float(v), 6) for v in q] for q in Q],
            "held": {n: [round(float(v), 6) for v in H[:, j]] for j, n in enumerate(res.held_names)},
            "stage": [int(i) for i in idx],
        }
        moving = {a.name for s in res.stages for w in (s.world, s.world_after) if w is not None for a in w.attached}
        doc["objects"] = {n: [_pose(T) for T in P] for n, P in poses.items() if n in moving}
        doc["static_objects"] = {n: _pose(P[0]) for n, P in poses.items() if n not in moving}
    return doc


def write_task_json(res: TaskResult, rep: dict[str, Any], path: str | Path, *, rate_hz: float = 100.0) -> Path:
    from ..fileio import atomic_write

    return atomic_write(path, json.dumps(task_document(res, rep, rate_hz=rate_hz), indent=1))
