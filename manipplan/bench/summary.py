"""Summaries of a results database: per problem set × planner configuration.

``success`` counts runs whose final trajectory passed every check; plan times are over every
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
        rows = conn.execute(
            f"SELECT r.*, e.name AS experiment, {set_col} AS problem_set FROM runs r "
            "JOIN experiments e ON e.id = r.experimentid ORDER BY r.id").fetchall()
        out = []
        for r in rows:
            d = dict(r)
            d["planner"] = display.get(d["plannerid"], str(d["plannerid"]))
            out.append(d)
        return out
    finally:
        conn.close()


def summarize(db_path: str | Path) -> list[SummaryRow]:
    """One row per (problem set, planner configuration), by set, then configuration id."""
    groups: dict[tuple[str, int, str], list[dict[str, Any]]] = defaultdict(list)
    for r in load_runs(db_path):
        groups[(str(r["problem_set"]), int(r["plannerid"]), r["planner"])].append(r)
    out = []
    for (s, _, p), rs in sorted(groups.items()):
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
        ))
    return out


def _f(v: float, scale: float = 1.0, digits: int = 1) -> str:
    return "–" if not math.isfinite(v) else f"{v * scale:.{digits}f}"


COLUMNS = ("set", "planner", "runs", "success %", "solved %", "invalid", "crash", "hang",
           "plan med [ms]", "plan p95 [ms]", "length med [rad]", "duration med [s]")


def table_cells(r: SummaryRow) -> list[str]:
    return [r.problem_set, r.planner, str(r.runs), _f(r.success_pct), _f(100.0 * r.solved / r.runs if r.runs else math.nan),
            str(r.invalid), str(r.crashes), str(r.timeouts), _f(r.plan_time_median, 1e3),
            _f(r.plan_time_p95, 1e3), _f(r.length_median, digits=2), _f(r.duration_median, digits=2)]


def render_table(rows: Sequence[SummaryRow], *, title: str = "benchmark summary") -> Any:
    """A rich Table of the summary."""
    from rich.markup import escape
    from rich.table import Table

    t = Table(title=escape(title))
    for c in COLUMNS:
        t.add_column(escape(c), justify="left" if c in ("set", "planner") else "right")
    for r in rows:
        t.add_row(*[escape(c) for c in table_cells(r)])
    return t


def write_html(rows: Sequence[SummaryRow], path: str | Path, *, images: Sequence[Path] = (),
               title: str = "manipplan benchmark", note: str = "") -> Path:
    """A self-contained HTML summary (PNG plots embedded as base64)."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    head = "".join(f"<th>{html.escape(c)}</th>" for c in COLUMNS)
    body = "".join("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in table_cells(r)) + "</tr>" for r in rows)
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
figure {{ display: inline-block; margin: 1em; }} img {{ max-width: 900px; }}
</style></head><body>
<h1>{html.escape(title)}</h1>
<p>{html.escape(note)}</p>
<p>success: the final trajectory passed every check; plan times over all runs that planned;
length and duration over successful runs.</p>
<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>
{imgs}
</body></html>
""", encoding="utf-8")
    return p
