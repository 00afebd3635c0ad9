"""Summaries of a results database: per (robot, problem set) × planner configuration, and per
problem × planner configuration.

A set is a robot's problems from one source: a folder of scene files of different robots is
several sets (one per robot), so figures of different robots or problem families are never
pooled. ``success`` counts runs whose final trajectory passed every check; plan times are over every
run that planned (failed runs count with the time they spent, as in OMPL's benchmarks); path
length (after simplification) and trajectory duration are over successful runs.
"""

from __future__ import annotations

import base64
import html
import math
import sqlite3
from collections import defaultdict
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

_INVALID = ("invalid_start", "invalid_goal", "no_ik_solution")


def quantile(xs: Sequence[float], q: float) -> float:
    """Linear-interpolated quantile (numpy's default); NaN for no data."""
    v = sorted(x for x in xs if x is not None and math.isfinite(x))
    if not v:
        return math.nan
    pos = q * (len(v) - 1)
    lo = int(math.floor(pos))
    hi = min(lo + 1, len(v) - 1)
    return v[lo] + (v[hi] - v[lo]) * (pos - lo)


@dataclass(frozen=True)
class SummaryRow:
    problem_set: str
    planner: str
    runs: int
    success: int  # final trajectory valid
    solved: int  # the planner returned a valid path
    invalid: int  # invalid start / goal / no IK solution under our model
    crashes: int  # worker crashes and exceptions
    timeouts: int  # runs killed after time limit + margin (hangs)
    plan_time_median: float  # [s]
    plan_time_p95: float  # [s]
    length_median: float  # [rad] simplified path length
    duration_median: float  # [s] trajectory duration
    robot: str = ""  # the robot the set's problems are for
    problem: str = ""  # set only in per-problem rows

    @property
    def set_label(self) -> str:
        """``robot / set`` (the unit the summary is grouped by)."""
        return f"{self.robot} / {self.problem_set}" if self.robot else self.problem_set

    @property
    def success_pct(self) -> float:
        return 100.0 * self.success / self.runs if self.runs else math.nan


def load_runs(db_path: str | Path) -> list[dict[str, Any]]:
    """Every run with its experiment's problem set and its planner configuration's display name."""
    conn = sqlite3.connect(str(db_path), timeout=30.0)
    conn.row_factory = sqlite3.Row
    try:
        cfgs = conn.execute("SELECT id, name FROM plannerConfigs ORDER BY id").fetchall()
        count: dict[str, int] = defaultdict(int)
        for c in cfgs:
            count[c["name"]] += 1
        display = {}
        for c in cfgs:
            n = c["name"].removeprefix("geometric_")
            display[c["id"]] = n if count[c["name"]] == 1 else f"{n}#{c['id']}"
        exp_cols = {r[1] for r in conn.execute("PRAGMA table_info(experiments)")}
        set_col = "e.problem_set" if "problem_set" in exp_cols else "e.name"
        robot_col = "e.robot" if "robot" in exp_cols else "''"
        problem_col = "e.problem" if "problem" in exp_cols else "e.name"
        rows = conn.execute(
            f"SELECT r.*, e.name AS experiment, {set_col} AS problem_set, {robot_col} AS robot, "
            f"{problem_col} AS problem FROM runs r "
            "JOIN experiments e ON e.id = r.experimentid ORDER BY r.id").fetchall()
        out = []
        for r in rows:
            d = dict(r)
            d["planner"] = display.get(d["plannerid"], str(d["plannerid"]))
            out.append(d)
        return out
    finally:
        conn.close()


def summarize(db_path: str | Path, *, per_problem: bool = False) -> list[SummaryRow]:
    """One row per (robot, problem set, planner configuration), by robot and set, then
    configuration id; with ``per_problem``, one row per (robot, set, problem, configuration)."""
    groups: dict[tuple[str, str, str, int, str], list[dict[str, Any]]] = defaultdict(list)
    for r in load_runs(db_path):
        robot = str(r.get("robot") or "")
        if robot in ("-", "None"):
            robot = ""
        prob = str(r.get("problem") or r.get("experiment") or "") if per_problem else ""
        groups[(robot, str(r["problem_set"]), prob, int(r["plannerid"]), r["planner"])].append(r)
    out = []
    for (robot, s, prob, _, p), rs in sorted(groups.items()):
        ok = [r for r in rs if r.get("trajectory_valid")]
        planned = [r["time"] for r in rs if r.get("time") is not None and not r.get("fault")]
        out.append(SummaryRow(
            problem_set=s, planner=p, runs=len(rs), success=len(ok),
            solved=sum(1 for r in rs if r.get("solved")),
            invalid=sum(1 for r in rs if r.get("outcome") in _INVALID),
            crashes=sum(1 for r in rs if r.get("fault") in ("crash", "exception")),
            timeouts=sum(1 for r in rs if r.get("fault") == "timeout"),
            plan_time_median=quantile(planned, 0.5), plan_time_p95=quantile(planned, 0.95),
            length_median=quantile([r["simplified_solution_length"] for r in ok], 0.5),
            duration_median=quantile([r["trajectory_duration"] for r in ok], 0.5),
            robot=robot, problem=prob,
        ))
    return out


def _f(v: float, scale: float = 1.0, digits: int = 1) -> str:
    return "–" if not math.isfinite(v) else f"{v * scale:.{digits}f}"


# one unit per quantity everywhere (tables and plots): times [ms] of planning, durations [s] of
# trajectories, lengths [rad]
COLUMNS = ("robot / set", "planner", "runs", "success %", "solved %", "invalid", "crash", "hang",
           "plan med [ms]", "plan p95 [ms]", "length med [rad]", "duration med [s]")


PROBLEM_COLUMNS = ("robot / set", "problem", *COLUMNS[1:])


def table_cells(r: SummaryRow) -> list[str]:
    if r.problem:
        return [r.set_label, r.problem, *_cells(r)[1:]]
    return _cells(r)


def _cells(r: SummaryRow) -> list[str]:
    return [r.set_label, r.planner, str(r.runs), _f(r.success_pct), _f(100.0 * r.solved / r.runs if r.runs else math.nan),
            str(r.invalid), str(r.crashes), str(r.timeouts), _f(r.plan_time_median, 1e3),
            _f(r.plan_time_p95, 1e3), _f(r.length_median, digits=2), _f(r.duration_median, digits=2)]


def render_table(rows: Sequence[SummaryRow], *, title: str = "benchmark summary") -> Any:
    """A rich Table of the summary."""
    from rich.markup import escape
    from rich.table import Table

    t = Table(title=escape(title))
    cols = PROBLEM_COLUMNS if rows and rows[0].problem else COLUMNS
    for c in cols:
        t.add_column(escape(c), justify="left" if c in ("robot / set", "problem", "planner") else "right")
    for r in rows:
        t.add_row(*[escape(c) for c in table_cells(r)])
    return t


def _html_table(rows: Sequence[SummaryRow], cols: Sequence[str]) -> str:
    head = "".join(f"<th>{html.escape(c)}</th>" for c in cols)
    body = "".join("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in table_cells(r)) + "</tr>" for r in rows)
    return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def write_html(rows: Sequence[SummaryRow], path: str | Path, *, images: Sequence[Path] = (),
               title: str = "manipplan benchmark", note: str = "",
               problem_rows: Sequence[SummaryRow] = ()) -> Path:
    """A self-contained HTML summary: the per-set table, the per-problem table beside it (when
    given) and the PNG plots embedded as base64."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    tables = "<h2>per set (robot / problem set)</h2>" + _html_table(rows, COLUMNS)
    if problem_rows:
        tables += "<h2>per problem</h2>" + _html_table(problem_rows, PROBLEM_COLUMNS)
    imgs = "".join(
        f'<figure><img alt="{html.escape(i.stem)}" src="data:image/png;base64,'
        f'{base64.b64encode(i.read_bytes()).decode("ascii")}"><figcaption>{html.escape(i.stem)}</figcaption></figure>'
        for i in images)
    p.write_text(f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{html.escape(title)}</title>
<style>
body {{ font-family: system-ui, sans-serif; margin: 2em; color: #222; }}
table {{ border-collapse: collapse; }} th, td {{ border: 1px solid #ccc; padding: 4px 8px; text-align: right; }}
th {{ background: #f0f0f0; }} td:nth-child(1), td:nth-child(2) {{ text-align: left; }}
h2 {{ font-size: 1.1em; margin-top: 1.5em; }}
figure {{ display: inline-block; margin: 1em; }} img {{ max-width: 900px; }}
</style></head><body>
<h1>{html.escape(title)}</h1>
<p>{html.escape(note)}</p>
<p>success: the final trajectory passed every check; plan times over all runs that planned;
length and duration over successful runs.</p>
{tables}
{imgs}
</body></html>
""", encoding="utf-8")
    return p
