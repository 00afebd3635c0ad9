"""The terminal report: text from the report dict only (no computation here)."""

from __future__ import annotations

from typing import Any


def render_terminal(rep: dict[str, Any], console: Any = None) -> None:
    """Concise rich tables of the report."""
    from rich.table import Table

    con = _console(console)
    P = rep["problem"]
    t = Table(title=f"manipplan — {P['robot']} ({P['dof']} DOF)", show_header=False, title_justify="left")
    t.add_column(style="bold cyan")
    t.add_column()
    for label, text in [*_problem_rows(rep), *_plan_rows(rep), *_motion_rows(rep)]:
        t.add_row(label, text)
    for w in rep["warnings"]:
        t.add_row("[yellow]warning[/yellow]", w)
    for n in P.get("notes", []):
        t.add_row("note", n)
    con.print(t)


def _console(console: Any) -> Any:  # noqa: ANN401 (a rich Console)
    """``console``, else a new rich Console (piped or redirected: no 80-column wrapping of words)."""
    from rich.console import Console

    con = console
    if con is None:
        con = Console()
        if not con.is_terminal:
            con = Console(width=100_000, soft_wrap=False)
    return con


def _fmt(x: Any, unit: str = "", nd: int = 3) -> str:
    if x is None:
        return "—"
    if isinstance(x, float):
        return f"{x:.{nd}f}{unit}"
    return f"{x}{unit}"


def _vec(v: list | None) -> str:
    return "—" if v is None else "[" + ", ".join(f"{x:.3f}" for x in v) + "]"


def _problem_rows(rep: dict[str, Any]) -> list[tuple[str, str]]:
    """Status, scene, joints, limits, start, goal, obstacles."""
    P, R = rep["problem"], rep["result"]
    status = R["status"]
    color = "green" if status == "solved" else "red"
    rows = [("status", f"[{color}]{status}[/{color}]" + (f" — {R['message']}" if R["message"] else ""))]
    if P.get("source"):
        rows.append(("scene", str(P["source"])))
    rows.append(("joints", ", ".join(P["joint_names"]) + (
        "; held still: " + ", ".join(f"{k} = {v:.3f}" for k, v in P["held_joints"].items()) if P.get("held_joints") else "")))
    lim = P["joint_limits"]
    rows.append(("limits \\[rad]", " ".join(
        f"{'∞' if c else f'[{lo:.2f},{hi:.2f}]'}" for lo, hi, c in zip(lim["lower"], lim["upper"], lim["continuous"], strict=True))))
    rows.append(("start", _vec(P["start"])))
    g = P["goal"]
    if g["type"] == "pose":
        reached = ""
        if g.get("position_error_m") is not None:
            reached = (f"; reached with IK solution {g['ik_solution_index']} of the goal set: position error "
                       f"{1000 * g['position_error_m']:.2f} mm, orientation error {g['orientation_error_rad']:.4f} rad")
        rows.append(("goal", f"pose of {g['frame']} at {_vec(g['position'])} (quat xyzw {_vec(g['quat_xyzw'])}), "
                             f"goal set of {P['goal_set_size']} IK solutions" + reached))
    else:
        rows.append(("goal", _vec(g["values"])))
    obs = P["obstacles"]
    rows.append(("obstacles", f"{len(obs)}: " + ", ".join(o["name"] for o in obs[:8]) + (" …" if len(obs) > 8 else "")))
    return rows


def _plan_rows(rep: dict[str, Any]) -> list[tuple[str, str]]:
    """Planner, C-space, result, collision checking, checks passed, simplification, optimization."""
    A, R, C, K = rep["algorithm"], rep["result"], rep["cspace"], rep["collision_checking"]
    rows = [("planner", f"{A['planner']} (seed {A['seed']}, {A['time_limit_s']:g} s budget) — {A['why']}")]
    rows.append(("C-space", f"{C['dimension']}-D" + (f", continuous: {', '.join(C['continuous_joints'])}" if C["continuous_joints"] else "")
                 + ("; closest obstacles: " + ", ".join(f"{k['name']} ({1000 * k['min_distance_m']:.0f} mm)" for k in C["key_obstacles"] if k["min_distance_m"] is not None) if C["key_obstacles"] else "")))
    planning = f"planning {_fmt(R['planning_time_s'] and 1e3 * R['planning_time_s'], ' ms', 1)}; {R['nodes']} nodes"
    if R["waypoints"]:
        rows.append(("result", f"found: yes; path {_fmt(R['path_length_rad'], ' rad')} ({R['waypoints']} waypoints); {planning}"))
    else:
        rows.append(("result", f"found: {'yes, but not returned' if R['found'] else 'no'}; {planning}"))
    rows.append(("collision", f"{K['backend']}; {K['collision_objects']} objects, {K['checked_pairs']} pairs; "
                              f"{K['checks']} checks ({_fmt(K['check_rate_khz'], ' kHz', 1)})"
                              + (f"; exact checker: {K['narrowphase'].split(' (')[0]}" if K.get("narrowphase") else "")))
    if K["validation"].get("checks"):
        rows.append(("checks passed", "; ".join(K["validation"]["checks"])))
    S = rep["simplification"]
    if S["length_before_rad"] is not None and S["length_after_rad"] is not None:  # only when it ran
        rows.append(("simplification", f"{_fmt(S['length_before_rad'], ' rad')} → {_fmt(S['length_after_rad'], ' rad')} "
                                       f"in {_fmt(S['time_s'] and 1e3 * S['time_s'], ' ms', 1)}"))
    opt = rep.get("optimization")
    if opt and "objective_before" in opt:
        rows.append(("optimization", f"objective {_fmt(opt.get('objective_before'))} → {_fmt(opt.get('objective_after'))}"
                                     + (f" in {opt['iterations']} iterations" if "iterations" in opt else "")))
    return rows


def _motion_rows(rep: dict[str, Any]) -> list[tuple[str, str]]:
    """Timing, singularity (per tip), clearance."""
    rows: list[tuple[str, str]] = []
    T = rep["time_parameterization"]
    if T:
        rows.append(("timing", _timing_row(T, _fmt)))
    G = rep["singularity"]
    if G:
        joints = ", ".join(G["implicated_joints"]) or "none"
        conf = ", ".join(f"{c['joint']} ≈ {c['near']} ({c['value']:.3f} rad)" for c in G.get("configuration") or [])
        near = (f"near {G['kind']} singularity" + (f" ({conf})" if conf else "") + f", joints {joints}; "
                if G["below_threshold"] else "not near a singularity (thresholds not crossed); ")
        rows.append(("singularity", f"min manipulability {G['min_manipulability']:.4f} at t={_fmt(G['at_time_s'], ' s', 2)} "
                                    f"(σ_min {G['min_sigma']:.3f}); " + near + f"mitigation: {G['mitigation']}"))
        for tip, v in (G.get("per_tip") or {}).items():
            rows.append(("", f"tip {tip}: min manipulability {v['min_manipulability']:.4f} at t={_fmt(v['at_time_s'], ' s', 2)}"))
    L = rep["clearance"]
    if L:
        rows.append(("clearance", f"min {1000 * L['min_m']:.1f} mm at t={_fmt(L['at_time_s'], ' s', 2)} ({L['between'][0]} – {L['between'][1]})"))
    return rows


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


def render_task(rep: dict[str, Any], console: Any = None) -> None:
    """The task report (``manipplan.task.report.task_report``): one row per stage."""
    from rich.table import Table

    con = _console(console)
    ok = rep["status"] == "solved"
    color = "green" if ok else "red"
    title = f"manipplan task — {rep['task']} ({rep['robot']}, tool {rep['tool']})"
    t = Table(title=title, title_justify="left")
    for col in ("#", "stage", "type", "status", "t [s]", "duration [s]", "planning [ms]", "details"):
        t.add_column(col)
    for s in rep["stages"]:
        sc = "green" if s["status"] == "solved" else "red"
        t.add_row(str(s["index"]), s["name"], s["type"], f"[{sc}]{s['status']}[/{sc}]",
                  f"{s['t_start_s']:.2f}", f"{s['duration_s']:.2f}",
                  "—" if s["planning_time_s"] is None else f"{1000 * s['planning_time_s']:.0f}",
                  _stage_details(s))
    for s in rep["not_planned"]:
        t.add_row(str(s["index"]), s["name"], s["type"], "not planned", "", "", "", "")
    con.print(t)
    T = rep["timings_s"]
    con.print(f"status: [{color}]{rep['status']}[/{color}]" + (f" — {rep['message']}" if rep["message"] else "")
              + f"; {rep['stages_planned']} of {rep['stages_total']} stages planned; task duration "
              f"{rep['duration_s']:.2f} s; planning {1000 * (T.get('planning') or 0):.0f} ms, "
              f"whole answer {1000 * (T.get('total') or 0):.0f} ms")
    for n in rep["notes"]:
        con.print(f"note: {n}")


def _stage_details(s: dict[str, Any]) -> str:
    parts: list[str] = []
    if s["status"] != "solved" and s["message"]:
        parts.append(s["message"])
    if "planner" in s and s["status"] == "solved":
        parts.append(s["planner"])
    ik = s.get("ik")
    if ik and ik.get("used") and ik.get("note"):
        parts.append(f"IK solution {ik['used']} of {ik['solutions']}: {ik['note']}")
    elif ik and ik.get("used"):
        parts.append(f"IK solution {ik['used']} of {ik['solutions']} ({ik['order']})"
                     + (f"; {len(ik['rejected'])} rejected: " + "; ".join(
                         f"{r['solution']}: {r['reason']}" for r in ik["rejected"][:2]) if ik["rejected"] else ""))
    line = s.get("line")
    if line and line.get("max_deviation_m") is not None:
        parts.append(f"{1000 * line['length_m']:.0f} mm line of {line['frame']}, off it by at most "
                     f"{1000 * line['max_deviation_m']:.3f} mm")
    if s.get("held_joints"):
        h = s["held_joints"]
        parts.append(", ".join(f"{j} {h['from'].get(j, float('nan')):.3f} → {v:.3f}" for j, v in h["to"].items()
                               if h["from"].get(j) != v))
    for n, p in (s.get("placed") or {}).items():
        parts.append(f"{n} left at [{', '.join(f'{v:.3f}' for v in p['position'])}]")
    if s["type"] == "attach" and s["status"] == "solved":
        parts.append("object now moves with the hand")
    if s.get("min_clearance_m") is not None and s["status"] == "solved":
        pair = s.get("clearance_pair") or ["", ""]
        parts.append(f"clearance {1000 * s['min_clearance_m']:.1f} mm ({pair[0]} – {pair[1]})")
    if s.get("torque_model") and s.get("peak_torque_pct") is not None and s["status"] == "solved":
        parts.append(f"torque {s['peak_torque_pct']:.0f} % of the effort limit, {s['torque_model']}")
    if s.get("allowed_pairs"):
        parts.append("allowed: " + ", ".join(f"{a}–{b}" for a, b in s["allowed_pairs"]))
    return "; ".join(parts)
