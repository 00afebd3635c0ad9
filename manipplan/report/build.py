"""The report as plain data: every figure computed here, from the pipeline's Outcome, once."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from manipplan.pipeline import Outcome

SCHEMA_VERSION = 1
REFERENCES = [
    "S. M. LaValle, Planning Algorithms (2006)",
    "ISO 10218-1/-2 (industrial robot safety)",
    "MoveIt / OMPL (Sucan, Moll, Kavraki 2012)",
]


def _f(x: Any) -> Any:
    """JSON-safe number (NaN/inf → None)."""
    if x is None:
        return None
    if isinstance(x, bool | int | str):
        return x
    x = float(x)
    return x if math.isfinite(x) else None


def _why(planner: str, user_choice: bool) -> str:
    from manipplan.planning.registry import get_planner_spec

    spec = get_planner_spec(planner)
    base = spec.suits or spec.description
    if user_choice:
        return f"user's choice ({base})"
    return f"default: {base}; feasibility first, time budget small"


def _per_tip_manipulability(out: Outcome, samples: int = 101) -> dict[str, dict[str, float | None]]:
    """For a group of several chains (both arms): each tip's minimum manipulability over the
    trajectory (from the Jacobian columns of the joints that move it) and when."""
    robot, traj = out.problem.robot, out.trajectory
    ts = np.linspace(0.0, traj.duration, samples)
    Q = traj.sample(ts)[0]
    W = [robot.manipulability_per_tip(q) for q in Q]
    res: dict[str, dict[str, float | None]] = {}
    for tip in robot.tip_frames:
        w = np.array([x[tip] for x in W])
        k = int(np.argmin(w))
        res[tip] = {"min_manipulability": _f(w[k]), "at_time_s": _f(ts[k])}
    return res


def build_report(out: Outcome, *, user_planner: bool = False, source: str | None = None) -> dict[str, Any]:
    """Every field of the report as plain data (numbers in SI units, NaN as None)."""
    res = out.plan
    planned, held = _planned_joints(out)
    robot = out.problem.robot
    has_clearance = out.clearance is not None and bool(np.isfinite(out.min_clearance))
    return {
        "problem": _problem_json(out, source, planned, held),
        "algorithm": _algorithm_json(out, user_planner),
        "cspace": {
            "dimension": len(planned),
            "continuous_joints": [n for n, c in zip(robot.joint_names, robot.continuous, strict=True)
                                  if c and n in planned],
            "key_obstacles": _key_obstacles(out) if has_clearance else [],
        },
        "result": {
            "status": out.status.value,
            "found": res.raw_path is not None,
            "message": out.message,
            "planning_time_s": _f(res.timings.get("plan", math.nan)),
            "nodes": res.planner_data_vertices,
            "path_length_rad": _f(res.length),
            "waypoints": 0 if res.path is None else len(res.path),
        },
        "collision_checking": _collision_json(out),
        "simplification": {
            "length_before_rad": _f(res.length_raw),
            "length_after_rad": _f(res.length),
            "time_s": _f(res.timings.get("simplify")),
        },
        "optimization": {k: (_f(v) if isinstance(v, int | float) else v) for k, v in res.extra.items()}
        if res.extra else None,
        "time_parameterization": _timing_json(out) if out.trajectory is not None else None,
        "singularity": _singularity_json(out, out.singularity) if out.singularity is not None else None,
        "clearance": {  # computed once, by the pipeline (pipeline._clearance)
            "min_m": _f(out.min_clearance),
            "at_time_s": _f(out.min_clearance_time),
            "between": list(out.min_clearance_pair),
        } if has_clearance else None,
        "warnings": list(out.warnings),
        "references": REFERENCES,
    }


def _problem_json(out: Outcome, source: str | None, planned: list[str], held: dict[str, float]) -> dict[str, Any]:
    """The report's ``problem``: robot, joints and limits, start, goal, world, notes."""
    prob, robot = out.problem, out.problem.robot
    return {
        "source": source,
        "robot": robot.name,
        "dof": len(planned),  # the joints actually planned (see held_joints)
        "tip_frame": robot.tip_frame,
        "joint_names": planned,
        "group_joint_names": list(robot.joint_names),  # the column order of every vector
        "held_joints": held,  # group joints the planner kept still {name: value}
        "joint_limits": {
            "lower": [_f(v) for v in robot.lower],
            "upper": [_f(v) for v in robot.upper],
            "continuous": [bool(c) for c in robot.continuous],
        },
        "fixed_joints": dict(robot.fixed_values),
        "start": [_f(v) for v in prob.q_start],
        "goal": _goal_json(out),
        "goal_set_size": len(prob.q_goals),
        "obstacles": [_obstacle_json(o) for o in prob.scene.obstacles],
        "attached": [a.name for a in prob.scene.attached],
        "notes": [*prob.notes, *out.plan.notes],
    }


def _obstacle_json(o: Any) -> dict[str, Any]:
    """One obstacle: name, shape type and dimensions [m], position [m]."""
    s = o.shape
    dims: dict[str, Any] = {"type": s.kind}
    if s.kind == "box":
        dims["size"] = list(s.size or ())
    elif s.kind == "sphere":
        dims["radius"] = s.radius
    elif s.kind in ("cylinder", "capsule"):
        dims.update(radius=s.radius, length=s.length)
    else:
        dims["mesh"] = s.mesh_path
    return {"name": o.name, **dims, "position": list(o.pose.position)}


def _algorithm_json(out: Outcome, user_planner: bool) -> dict[str, Any]:
    """The report's ``algorithm``: the planner, why it was chosen, its parameters and budget."""
    prob, res = out.problem, out.plan
    return {
        "planner": res.planner,
        "why": _why(res.planner, user_planner),
        "parameters": res.params,
        "seed": res.seed,
        "time_limit_s": prob.settings.time_limit,
        "motion_resolution_rad": prob.resolution,
        "dense_resolution_rad": prob.dense_resolution,
        "planning_padding_m": prob.settings.planning_padding if prob.planning_checker is not None else 0.0,
    }


def _collision_json(out: Outcome) -> dict[str, Any]:
    """The report's ``collision_checking``: backend, narrowphase, objects and pairs, checks and
    their rate, and how the answer was validated."""
    prob, res = out.problem, out.plan
    checker = prob.checker
    plan_t = res.timings.get("plan", math.nan)
    n_checks = res.n_checks
    return {
        "backend": f"{checker.backend}" + (" + sphere broadphase" if getattr(prob.planner_checker, "broadphase", None) else ""),
        "method": "GJK/EPA on primitives, BVH (OBBRSS) on meshes; compiled conservative sphere "
                  "broadphase decides the pairs it can clear",
        "narrowphase": getattr(prob.planner_checker, "narrowphase", None),
        "collision_objects": len(checker.bodies),
        "world_objects": len([b for b in checker.bodies if b.kind == "world"]),
        "checked_pairs": checker.n_pairs,
        "checks": n_checks,
        "check_rate_khz": _f(n_checks / plan_t / 1e3) if plan_t and plan_t > 0 else None,
        "validation": {
            "edge_validation": prob.settings.edge_validation,
            "resolution_rad": prob.settings.validation_resolution,
            "backend": prob.settings.validation_backend,
            "states": getattr(res.validation, "n_checked", 0),
            "independent_trajectory_samples": out.independent_samples,
            "checks": list(out.checks),
        },
    }


def _singularity_json(out: Outcome, sing: Any) -> dict[str, Any]:
    """The report's ``singularity`` from ``sing`` (the outcome's singularity result): the worst
    manipulability along the trajectory, where, what kind, the policy's verdict (and per tip for
    a group of several chains)."""
    r = sing.report
    rep: dict[str, Any] = {
        "min_manipulability": _f(r.min_manipulability),
        "at_time_s": _f(r.min_time),
        "min_sigma": _f(r.sigma_min),
        "score": _f(r.score),
        "kind": r.kind,
        "implicated_joints": list(r.implicated_joints),
        "below_threshold": r.below_threshold,
        "policy": sing.policy.value,
        "status": sing.status.value,
        "mitigation": _mitigation(out),
        "configuration": _singular_configuration(out.problem.robot, r.q_at_min),
    }
    if len(out.problem.robot.tip_frames) > 1:
        rep["per_tip"] = _per_tip_manipulability(out)
    return rep


def _timing_json(out: Outcome) -> dict[str, Any]:
    """The time-parameterization section: what was enforced, the peaks and what they are of."""
    traj, lim, timed = out.trajectory, out.limit_report, getattr(out, "timing", None)
    jerk_limited = hasattr(traj, "sample_with_jerk")
    torque_mode = getattr(timed, "torque", "constrained" if out.options.torque_limits else "not_checked")
    enforced = ["velocity", "acceleration"]
    if torque_mode in ("constrained", "retimed"):
        enforced.append("torque")
    peak = lambda u: _f(100 * float(np.max(u))) if u is not None else None  # noqa: E731
    return {
        "method": "TOPP-RA (" + ", ".join(enforced) + " limits)"
        + (" + jerk-bounded time law on the same path" if jerk_limited else ""),
        "duration_s": _f(traj.duration),
        "trapezoidal_duration_s": _f(out.trapezoidal_duration),
        "saving_pct": _f(out.saving_pct),
        "peak_velocity_pct": peak(lim.velocity_utilisation) if lim else None,
        "peak_acceleration_pct": peak(lim.acceleration_utilisation) if lim else None,
        "peak_jerk_pct": peak(lim.jerk_utilisation) if lim else None,
        "peak_torque_pct": _f(out.peak_torque_pct),
        "torque_pct_per_joint": {k: _f(v) for k, v in out.torque_per_joint_pct.items()},
        "percent_of": {
            "velocity": "the scaled velocity limit (velocity_scaling x URDF/config limit)",
            "acceleration": "the scaled acceleration limit (acceleration_scaling x config limit)",
            "jerk": "the scaled jerk limit (limits.jerk)",
            "torque": "the URDF effort limit",
        },
        "torque": torque_mode,
        "torque_before_retime_pct": _f(getattr(timed, "torque_before_pct", math.nan)),
        "jerk_limited": jerk_limited,
        "unlimited_jerk_duration_s": _f(getattr(timed, "unlimited_jerk_duration", math.nan)),
        "jerk_cost_pct": _f(getattr(timed, "jerk_cost_pct", math.nan)) if timed is not None else None,
        "start_acceleration_max": _f(float(np.max(np.abs(lim.start_acceleration))))
        if lim is not None and lim.start_acceleration is not None else None,
        "end_acceleration_max": _f(float(np.max(np.abs(lim.end_acceleration))))
        if lim is not None and lim.end_acceleration is not None else None,
        "velocity_scaling": out.options.velocity_scaling,
        "acceleration_scaling": out.options.acceleration_scaling,
        "jerk_scaling": out.options.jerk_scaling,
        "torque_limits": out.options.torque_limits,
        "repairs": {"limit": traj.limit_repairs, "path_passes": traj.path_repairs,
                    "inserted_waypoints": traj.inserted_waypoints},
        "time_s": _f(out.timings.get("retime")),
    }


def _planned_joints(out: Outcome) -> tuple[list[str], dict[str, float]]:
    """The group joints the planner searched (a grid planner's ``joints`` parameter may name a
    subset: the others are held at the start values) and the held ones with their values."""
    robot, prob = out.problem.robot, out.problem
    names = list(robot.joint_names)
    chosen = (out.plan.params or {}).get("joints")
    if isinstance(chosen, str):
        sub = [j.strip() for j in chosen.split(",") if j.strip()]
        if sub and set(sub) <= set(names):
            held = {n: _f(v) for n, v in zip(names, prob.q_start, strict=True) if n not in sub}
            return [n for n in names if n in sub], held
    return names, {}


def _singular_configuration(robot: Any, q: Any) -> list[dict[str, Any]]:
    """The joints that put the arm in its singular configuration at the manipulability minimum:
    revolute joints between the first and the last (the Jacobian's rank does not depend on
    those two) within 0.15 rad of 0 or ±pi (a straight elbow, aligned wrist axes, ...)."""
    if q is None or len(q) < 3:
        return []
    out = []
    for i in range(1, len(q) - 1):
        if robot.joints[i].kind == "prismatic":
            continue
        v = float(q[i])
        w = (v + math.pi) % (2 * math.pi) - math.pi
        for near, ref in (("0", 0.0), ("π", math.pi), ("-π", -math.pi)):
            if abs(w - ref) < 0.15:
                out.append({"joint": robot.joint_names[i], "value": _f(v), "near": near})
                break
    return out


def _goal_json(out: Outcome) -> dict[str, Any]:
    from manipplan.scene.model import PoseGoal

    g = out.problem.goal
    reached = out.plan.q_goal
    if isinstance(g, PoseGoal):
        robot = out.problem.robot
        frame = g.frame or robot.tip_frame
        doc = {"type": "pose", "frame": frame,
               "position": list(g.pose.position), "quat_xyzw": list(g.pose.quat_xyzw),
               "position_tolerance": g.position_tolerance, "orientation_tolerance": g.orientation_tolerance,
               "point": list(g.point),
               "ik_solution": None if reached is None else [_f(v) for v in reached],
               "ik_solution_index": None, "position_error_m": None, "orientation_error_rad": None}
        if reached is not None:
            goals = out.problem.q_goals
            if len(goals):
                d = [float(np.max(np.abs(robot.distance(reached, qg)))) for qg in goals]
                doc["ik_solution_index"] = int(np.argmin(d))
            q_end = out.trajectory.sample(out.trajectory.duration)[0] if out.trajectory is not None else reached
            doc["position_error_m"], doc["orientation_error_rad"] = _pose_error(robot, q_end, frame, g)
        return doc
    q = out.problem.q_goals[0] if out.problem.q_goals else None
    return {"type": "joint", "values": None if q is None else [_f(v) for v in q]}


def _pose_error(robot: Any, q: Any, frame: str, goal: Any) -> tuple[float | None, float | None]:
    """Position [m] (of the goal's point of ``frame``) and orientation [rad] error of ``frame`` at
    ``q`` against the goal pose."""
    from scipy.spatial.transform import Rotation

    try:
        T = robot.fk_se3(np.asarray(q, dtype=float), frame)
    except Exception:  # noqa: BLE001 - a report figure, never a failure
        return None, None
    point = np.asarray(T.translation) + np.asarray(T.rotation) @ np.asarray(getattr(goal, "point", (0.0, 0.0, 0.0)))
    p_err = float(np.linalg.norm(point - np.asarray(goal.pose.position)))
    R_goal = Rotation.from_quat(list(goal.pose.quat_xyzw))
    R = Rotation.from_matrix(np.asarray(T.rotation))
    return _f(p_err), _f(float((R_goal.inv() * R).magnitude()))


def _mitigation(out: Outcome) -> str:
    sing = out.singularity
    if out.replanned:
        return (f"re-planned with manipulability >= {out.options.min_manipulability:g} enforced"
                + ("" if sing is None or not sing.report.below_threshold else " (still below: rejected)"))
    if sing is None or not sing.report.below_threshold:
        return "none needed"
    if sing.policy.value == "warn":
        return "warned only; use --singularity-policy reject/replan to refuse it"
    if sing.policy.value == "reject":
        return "trajectory rejected"
    return "rejected; replan with a manipulability-aware cost or another goal"


def _key_obstacles(out: Outcome, k: int = 3) -> list[dict[str, Any]]:
    """The obstacles that come closest to the robot along the trajectory (from the pipeline's
    clearance profile: the closest pair of each sample)."""
    if out.trajectory is None or out.clearance is None or not out.clearance_pairs:
        return []
    world = {bb.owner for bb in out.problem.checker.bodies if bb.kind == "world"}
    best: dict[str, float] = {}
    for d, (a, b) in zip(out.clearance, out.clearance_pairs, strict=True):
        name = a if a in world else b
        if name and np.isfinite(d):
            best[name] = min(best.get(name, math.inf), float(d))
    return [{"name": n, "min_distance_m": _f(d)} for n, d in sorted(best.items(), key=lambda x: x[1])[:k]]


def to_json_document(out: Outcome, report: dict[str, Any], *, rate_hz: float = 100.0) -> dict[str, Any]:
    """The ``--json`` document (see docs/json-schema.md)."""
    prob, res, robot = out.problem, out.plan, out.problem.robot
    doc: dict[str, Any] = {
        "schema_version": SCHEMA_VERSION,
        "status": out.status.value,
        "solved": out.ok,
        "message": out.message,
        "robot": robot.name,
        "planner": res.planner,
        "seed": res.seed,
        "joint_names": list(robot.joint_names),
        "path": None if res.path is None else [[float(v) for v in q] for q in res.path],
        "timings_s": {
            "plan": _f(res.timings.get("plan", 0.0)),
            "simplify": _f(res.timings.get("simplify", 0.0)),
            "retime": _f(out.timings.get("retime", 0.0)),
            "total": _f(out.timings.get("total", 0.0)),
        },
        "trajectory": None,
        "limits": {
            "velocity": [float(v) for v in robot.velocity_limits * out.options.velocity_scaling],
            "acceleration": [float(v) for v in robot.acceleration_limits * out.options.acceleration_scaling],
            "effort": [float(v) for v in robot.effort_limits],
            "jerk": None if out.options.jerk_scaling is None
            else [float(v) for v in robot.jerk_limits * out.options.jerk_scaling],
            "position_lower": [_f(v) for v in np.where(robot.continuous, -np.inf, robot.lower)],
            "position_upper": [_f(v) for v in np.where(robot.continuous, np.inf, robot.upper)],
        },
        "report": report,
    }
    if out.trajectory is not None:
        t, q, qd, qdd = out.trajectory.sample_uniform(rate_hz)
        doc["trajectory"] = {
            "duration_s": float(out.trajectory.duration),
            "rate_hz": rate_hz,
            "t": t.tolist(), "q": q.tolist(), "qd": qd.tolist(), "qdd": qdd.tolist(),
        }
    _ = prob
    return doc
