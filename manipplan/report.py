"""The planning report: one plain dict (:func:`build_report`) rendered as terminal tables
(:func:`render_terminal`, rich) or written as JSON (:func:`to_json_document`).

The fields follow the "Output" section of the planning seed notes: the problem, the algorithm
and why it suits, C-space dimension, the result, collision checking, simplification, time
parameterization against the trapezoidal baseline, singularity analysis and clearance.
JSON schema: docs/json-schema.md.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from .fileio import atomic_write
from .pipeline import Outcome

__all__ = ["atomic_write", "build_report", "render_terminal", "to_json_document", "write_csv", "write_json"]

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
    from .planning.registry import get_planner_spec

    spec = get_planner_spec(planner)
    base = spec.suits or spec.description
    if user_choice:
        return f"user's choice ({base})"
    return f"default: {base}; feasibility first, time budget small"


def build_report(out: Outcome, *, user_planner: bool = False, source: str | None = None) -> dict[str, Any]:
    """Every field of the report as plain data (numbers in SI units, NaN as None)."""
    prob, res, robot = out.problem, out.plan, out.problem.robot
    checker = prob.checker
    world = [b for b in checker.bodies if b.kind == "world"]
    obstacles = []
    for o in prob.scene.obstacles:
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
        obstacles.append({"name": o.name, **dims, "position": list(o.pose.position)})
    plan_t = res.timings.get("plan", math.nan)
    n_checks = res.n_checks
    rep: dict[str, Any] = {
        "problem": {
            "source": source,
            "robot": robot.name,
            "dof": robot.dof,
            "tip_frame": robot.tip_frame,
            "joint_names": robot.joint_names,
            "joint_limits": {
                "lower": [_f(v) for v in robot.lower],
                "upper": [_f(v) for v in robot.upper],
                "continuous": [bool(c) for c in robot.continuous],
            },
            "fixed_joints": dict(robot.fixed_values),
            "start": [_f(v) for v in prob.q_start],
            "goal": _goal_json(out),
            "goal_set_size": len(prob.q_goals),
            "obstacles": obstacles,
            "attached": [a.name for a in prob.scene.attached],
            "notes": [*prob.notes, *res.notes],
        },
        "algorithm": {
            "planner": res.planner,
            "why": _why(res.planner, user_planner),
            "parameters": res.params,
            "seed": res.seed,
            "time_limit_s": prob.settings.time_limit,
            "motion_resolution_rad": prob.settings.resolution,
            "planning_padding_m": prob.settings.planning_padding if prob.planning_checker is not None else 0.0,
        },
        "cspace": {
            "dimension": robot.dof,
            "continuous_joints": [n for n, c in zip(robot.joint_names, robot.continuous, strict=True) if c],
            "key_obstacles": [],
        },
        "result": {
            "status": out.status.value,
            "found": res.raw_path is not None,
            "message": out.message,
            "planning_time_s": _f(plan_t),
            "nodes": res.planner_data_vertices,
            "path_length_rad": _f(res.length),
            "waypoints": 0 if res.path is None else len(res.path),
        },
        "collision_checking": {
            "backend": f"{checker.backend}" + (" + sphere broadphase" if getattr(prob.planner_checker, "broadphase", None) else ""),
            "method": "GJK/EPA on primitives, BVH (OBBRSS) on meshes; compiled conservative sphere "
                      "broadphase decides the pairs it can clear",
            "collision_objects": len(checker.bodies),
            "world_objects": len(world),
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
        },
        "simplification": {
            "length_before_rad": _f(res.length_raw),
            "length_after_rad": _f(res.length),
            "time_s": _f(res.timings.get("simplify")),
        },
        "optimization": {k: (_f(v) if isinstance(v, int | float) else v) for k, v in res.extra.items()}
        if res.extra else None,
        "time_parameterization": None,
        "singularity": None,
        "clearance": None,
        "warnings": list(out.warnings),
        "references": REFERENCES,
    }
    traj = out.trajectory
    if traj is not None:
        rep["time_parameterization"] = _timing_json(out)
    sing = out.singularity
    if sing is not None:
        r = sing.report
        rep["singularity"] = {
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
        }
    if out.clearance is not None and np.isfinite(out.min_clearance):
        rep["clearance"] = {  # computed once, by the pipeline (pipeline._clearance)
            "min_m": _f(out.min_clearance),
            "at_time_s": _f(out.min_clearance_time),
            "between": list(out.min_clearance_pair),
        }
        rep["cspace"]["key_obstacles"] = _key_obstacles(out)
    return rep


def _timing_json(out: Outcome) -> dict[str, Any]:
    """The time-parameterization section: what was enforced, the peaks and what they are of."""
    traj, lim, timed = out.trajectory, out.limit_report, getattr(out, "timing", None)
    jerk_limited = hasattr(traj, "sample_with_jerk")
    torque_mode = getattr(timed, "torque", "constrained" if out.options.torque_limits else "not_checked")
    enforced = ["velocity", "acceleration"]
    if torque_mode in ("constrained", "retimed"):
        enforced.append("torque")
    if jerk_limited:
        enforced.append("jerk")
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


def _goal_json(out: Outcome) -> dict[str, Any]:
    from .scene.model import PoseGoal

    g = out.problem.goal
    reached = out.plan.q_goal
    if isinstance(g, PoseGoal):
        return {"type": "pose", "frame": g.frame or out.problem.robot.tip_frame,
                "position": list(g.pose.position), "quat_xyzw": list(g.pose.quat_xyzw),
                "position_tolerance": g.position_tolerance, "orientation_tolerance": g.orientation_tolerance,
                "ik_solution": None if reached is None else [_f(v) for v in reached]}
    q = out.problem.q_goals[0] if out.problem.q_goals else None
    return {"type": "joint", "values": None if q is None else [_f(v) for v in q]}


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


def write_json(out: Outcome, report: dict[str, Any], path: str | Path, *, rate_hz: float = 100.0) -> Path:
    return atomic_write(path, json.dumps(to_json_document(out, report, rate_hz=rate_hz), indent=1))


def write_csv(out: Outcome, path: str | Path, *, rate_hz: float = 100.0) -> Path:
    """CSV: ``t, q_<joint>..., qd_<joint>..., qdd_<joint>...`` at ``rate_hz``."""
    traj = out.trajectory
    names = traj.joint_names
    t, q, qd, qdd = traj.sample_uniform(rate_hz)
    header = ["t"] + [f"q_{n}" for n in names] + [f"qd_{n}" for n in names] + [f"qdd_{n}" for n in names]
    rows = np.column_stack([t, q, qd, qdd])
    lines = [",".join(header)] + [",".join(f"{v:.9g}" for v in r) for r in rows]
    return atomic_write(path, "\n".join(lines) + "\n")


def render_terminal(rep: dict[str, Any], console: Any = None) -> None:
    """Concise rich tables of the report."""
    from rich.console import Console
    from rich.table import Table

    con = console or Console()
    P, A, R = rep["problem"], rep["algorithm"], rep["result"]

    def fmt(x: Any, unit: str = "", nd: int = 3) -> str:
        if x is None:
            return "—"
        if isinstance(x, float):
            return f"{x:.{nd}f}{unit}"
        return f"{x}{unit}"

    def vec(v: list | None) -> str:
        return "—" if v is None else "[" + ", ".join(f"{x:.3f}" for x in v) + "]"

    t = Table(title=f"manipplan — {P['robot']} ({P['dof']} DOF)", show_header=False, title_justify="left")
    t.add_column(style="bold cyan")
    t.add_column()
    status = R["status"]
    color = "green" if status == "solved" else "red"
    t.add_row("status", f"[{color}]{status}[/{color}]" + (f" — {R['message']}" if R["message"] else ""))
    if P.get("source"):
        t.add_row("scene", str(P["source"]))
    t.add_row("joints", ", ".join(P["joint_names"]))
    lim = P["joint_limits"]
    t.add_row("limits [rad]", " ".join(
        f"{'∞' if c else f'[{lo:.2f},{hi:.2f}]'}" for lo, hi, c in zip(lim["lower"], lim["upper"], lim["continuous"], strict=True)))
    t.add_row("start", vec(P["start"]))
    g = P["goal"]
    if g["type"] == "pose":
        t.add_row("goal", f"pose of {g['frame']} at {vec(g['position'])} (quat xyzw {vec(g['quat_xyzw'])}), "
                          f"goal set of {P['goal_set_size']} IK solutions")
    else:
        t.add_row("goal", vec(g["values"]))
    obs = P["obstacles"]
    t.add_row("obstacles", f"{len(obs)}: " + ", ".join(o["name"] for o in obs[:8]) + (" …" if len(obs) > 8 else ""))
    t.add_row("planner", f"{A['planner']} (seed {A['seed']}, {A['time_limit_s']:g} s budget) — {A['why']}")
    C = rep["cspace"]
    t.add_row("C-space", f"{C['dimension']}-D" + (f", continuous: {', '.join(C['continuous_joints'])}" if C["continuous_joints"] else "")
              + ("; closest obstacles: " + ", ".join(f"{k['name']} ({1000 * k['min_distance_m']:.0f} mm)" for k in C["key_obstacles"] if k["min_distance_m"] is not None) if C["key_obstacles"] else ""))
    t.add_row("result", f"found: {'yes' if R['found'] else 'no'}; path {fmt(R['path_length_rad'], ' rad')} "
                        f"({R['waypoints']} waypoints); planning {fmt(R['planning_time_s'] and 1e3 * R['planning_time_s'], ' ms', 1)}; "
                        f"{R['nodes']} nodes")
    K = rep["collision_checking"]
    t.add_row("collision", f"{K['backend']}; {K['collision_objects']} objects, {K['checked_pairs']} pairs; "
                           f"{K['checks']} checks ({fmt(K['check_rate_khz'], ' kHz', 1)})")
    if K["validation"].get("checks"):
        t.add_row("checks passed", "; ".join(K["validation"]["checks"]))
    S = rep["simplification"]
    t.add_row("simplification", f"{fmt(S['length_before_rad'], ' rad')} → {fmt(S['length_after_rad'], ' rad')} "
                                f"in {fmt(S['time_s'] and 1e3 * S['time_s'], ' ms', 1)}")
    opt = rep.get("optimization")
    if opt and "objective_before" in opt:
        t.add_row("optimization", f"objective {fmt(opt.get('objective_before'))} → {fmt(opt.get('objective_after'))}"
                                  + (f" in {opt['iterations']} iterations" if "iterations" in opt else ""))
    T = rep["time_parameterization"]
    if T:
        t.add_row("timing", _timing_row(T, fmt))
    G = rep["singularity"]
    if G:
        joints = ", ".join(G["implicated_joints"]) or "none"
        t.add_row("singularity", f"min manipulability {G['min_manipulability']:.4f} at t={fmt(G['at_time_s'], ' s', 2)} "
                                 f"(σ_min {G['min_sigma']:.3f}); " + (f"near {G['kind']} singularity, joints {joints}; " if G["below_threshold"] else "no joint near a singularity; ")
                                 + f"mitigation: {G['mitigation']}")
    L = rep["clearance"]
    if L:
        t.add_row("clearance", f"min {1000 * L['min_m']:.1f} mm at t={fmt(L['at_time_s'], ' s', 2)} ({L['between'][0]} – {L['between'][1]})")
    for w in rep["warnings"]:
        t.add_row("[yellow]warning[/yellow]", w)
    for n in P.get("notes", []):
        t.add_row("note", n)
    con.print(t)


def _timing_row(T: dict[str, Any], fmt: Any) -> str:
    """The terminal's timing row: durations, then every peak with what it is a percentage of."""
    if T["jerk_limited"]:
        head = (f"TOPP-RA + jerk limit {fmt(T['duration_s'], ' s')} (unlimited jerk "
                f"{fmt(T['unlimited_jerk_duration_s'], ' s')}, +{fmt(T['jerk_cost_pct'], ' %', 1)}); "
                f"trapezoidal {fmt(T['trapezoidal_duration_s'], ' s')}")
    else:
        head = (f"TOPP-RA {fmt(T['duration_s'], ' s')} vs trapezoidal {fmt(T['trapezoidal_duration_s'], ' s')} "
                f"(saving {fmt(T['saving_pct'], ' %', 1)})")
    scaled_v = "" if T["velocity_scaling"] == 1 else " scaled"
    scaled_a = "" if T["acceleration_scaling"] == 1 else " scaled"
    peaks = [f"velocity {fmt(T['peak_velocity_pct'], ' %', 0)} of the{scaled_v} velocity limit",
             f"acceleration {fmt(T['peak_acceleration_pct'], ' %', 0)} of the{scaled_a} acceleration limit"]
    if T["peak_jerk_pct"] is not None:
        peaks.append(f"jerk {fmt(T['peak_jerk_pct'], ' %', 0)} of the jerk limit")
    mode = T["torque"]
    if mode == "not_checked":
        peaks.append("torque not checked (the robot declares no effort limits)")
    else:
        peaks.append(f"torque {fmt(T['peak_torque_pct'], ' %', 0)} of the URDF effort limit")
    text = head + "; peaks: " + ", ".join(peaks)
    if mode == "retimed":
        text += (f"; re-timed under torque limits (the velocity/acceleration-only timing reached "
                 f"{fmt(T['torque_before_retime_pct'], ' %', 0)})")
    elif mode == "constrained":
        text += "; timed under torque limits (--torque)"
    return text
