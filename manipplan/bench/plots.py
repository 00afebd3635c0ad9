"""Plots of a results database (matplotlib, the optional ``plots`` extra; imported only here)."""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ..errors import BackendNotFound
from .summary import SummaryRow, load_runs


def _plt() -> Any:
    try:
        import matplotlib
    except ImportError as exc:
        raise BackendNotFound("plots need matplotlib: pip install 'manipplan[plots]'") from exc
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _box(plt: Any, data: dict[str, dict[str, list[float]]], order: list[str], ylabel: str, title: str,
         path: Path) -> Path:
    sets = sorted(data)
    fig, axes = plt.subplots(1, len(sets), figsize=(max(4.0, 3.2 * len(sets)), 4.0), squeeze=False, sharey=True)
    for ax, s in zip(axes[0], sets, strict=True):
        planners = [p for p in order if p in data[s]] + [p for p in data[s] if p not in order]
        vals = [data[s][p] or [float("nan")] for p in planners]
        ax.boxplot(vals, showfliers=True)
        ax.set_xticks(range(1, len(planners) + 1), planners, rotation=30, ha="right")
        ax.set_title(s)
        ax.grid(axis="y", alpha=0.3)
    axes[0][0].set_ylabel(ylabel)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def make_plots(db_path: str | Path, out_dir: str | Path, rows: Sequence[SummaryRow]) -> list[Path]:
    """Box plots of planning time and path length per planner (one panel per problem set) and
    success-rate bars; PNG files in ``out_dir``. Raises BackendNotFound without matplotlib."""
    plt = _plt()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    times: dict[str, dict[str, list[float]]] = defaultdict(lambda: defaultdict(list))
    lengths: dict[str, dict[str, list[float]]] = defaultdict(lambda: defaultdict(list))
    label = {(r.robot, r.problem_set): r.set_label for r in rows}
    for r in load_runs(db_path):
        robot = str(r.get("robot") or "")
        robot = "" if robot in ("-", "None") else robot
        s, p = label.get((robot, str(r["problem_set"])), str(r["problem_set"])), r["planner"]
        times[s][p]
        lengths[s][p]
        if r.get("time") is not None and not r.get("fault"):
            times[s][p].append(1e3 * float(r["time"]))  # [ms], as in the tables
        if r.get("trajectory_valid") and r.get("simplified_solution_length") is not None:
            lengths[s][p].append(float(r["simplified_solution_length"]))
    planners = list(dict.fromkeys(r.planner for r in rows))  # by configuration id
    paths = [
        _box(plt, times, planners, "planning time [ms]", "planning time per planner", out / "plan_time.png"),
        _box(plt, lengths, planners, "path length [rad]", "simplified path length (successful runs)",
             out / "path_length.png"),
    ]
    sets = list(dict.fromkeys(r.set_label for r in rows))
    fig, ax = plt.subplots(figsize=(max(5.0, 1.2 * len(sets) * max(1, len(planners)) * 0.6 + 2) + 2.5, 4.0))
    width = 0.8 / max(1, len(planners))
    by = {(r.set_label, r.planner): r.success_pct for r in rows}
    for j, p in enumerate(planners):
        xs = [i + (j - (len(planners) - 1) / 2) * width for i in range(len(sets))]
        ax.bar(xs, [by.get((s, p), 0.0) for s in sets], width=width, label=p)
    ax.set_xticks(range(len(sets)), sets, rotation=20, ha="right")
    ax.set_ylim(0, 105)
    ax.set_ylabel("success [%]")
    ax.set_title("success rate (valid final trajectory)")
    # outside the axes, so it never covers a bar (a 100 % bar reaches the top)
    ax.legend(fontsize="small", loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
    ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / "success.png", dpi=100, bbox_inches="tight")  # keeps the outside legend
    plt.close(fig)
    paths.append(out / "success.png")
    return paths
