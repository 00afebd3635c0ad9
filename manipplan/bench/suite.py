"""Suite files: a YAML file naming a whole batch (problems, planners, settings).

::

    name: mbm-planners
    problems:
      - ../shared/mbm/panda                 # a folder of sets, a set, a scene.yaml, or scene:request
      - {path: scenes/panda_table.yaml, set: demo}
      - {scene: s.yaml, request: r.yaml, set: mine, name: p1, robot: panda}
    robot: panda                            # robot of MoveIt problems
    limit: 0                                # first N problems of each set (0: all)
    planners:
      - RRTConnect
      - {planner: RRT, name: RRT_r05, params: {range: 0.5}}
    runs: 10
    time_limit: 1.0
    seed: 0
    db: results.db                          # paths are relative to the suite file
    log_dir: results_logs
    report: results_report
    workers: 2
    backend: local                          # or ray (ray_address: ...)
    independent_check: false
    validation_backend: coal
    collision_backend: coal
    simplify_time_limit: 0.5
    timeout_margin: 30

Unknown keys are errors naming the key path and the allowed keys.
"""

from __future__ import annotations

import difflib
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..errors import PlanningError, SceneError
from .errors import BenchError
from .options import PlannerConfig, check_unique
from .problem_sets import ProblemRef, dedupe, expand_path

TOP_KEYS = ("name", "problems", "robot", "limit", "planners", "runs", "time_limit", "seed", "db", "log_dir",
            "report", "workers", "backend", "ray_address", "independent_check", "validation_backend",
            "collision_backend", "simplify_time_limit", "timeout_margin")
PROBLEM_KEYS = ("path", "scene", "request", "set", "name", "robot", "limit")
PLANNER_KEYS = ("planner", "name", "params")
#: suite keys that are BenchOptions fields as they are
OPTION_KEYS = ("name", "runs", "time_limit", "seed", "workers", "backend", "ray_address", "independent_check",
               "validation_backend", "collision_backend", "simplify_time_limit", "timeout_margin")
_TYPES: dict[str, tuple[type, ...]] = {
    "name": (str,), "robot": (str,), "limit": (int,), "runs": (int,), "time_limit": (int, float), "seed": (int,),
    "db": (str,), "log_dir": (str,), "report": (str,), "workers": (int,), "backend": (str,),
    "ray_address": (str,), "independent_check": (bool,), "validation_backend": (str,),
    "collision_backend": (str,), "simplify_time_limit": (int, float), "timeout_margin": (int, float),
}


@dataclass(frozen=True)
class Suite:
    """A parsed suite file: problems, planner configurations and option values it sets."""

    source: Path
    problems: tuple[ProblemRef, ...] = ()
    planners: tuple[PlannerConfig, ...] = ()
    options: dict[str, Any] = field(default_factory=dict)  # BenchOptions fields given in the file
    db: Path | None = None
    log_dir: Path | None = None
    report: Path | None = None
    robot: str = "panda"
    limit: int = 0


def _unknown(where: str, keys: Any, allowed: tuple[str, ...], src: Path) -> None:
    for k in keys:
        if k not in allowed:
            shown = _show(k)
            close = difflib.get_close_matches(k, allowed, n=1) if isinstance(k, str) else []
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise BenchError(f"{src}: {where}{k if isinstance(k, str) else shown}: unknown key {shown}{hint} "
                             f"(allowed: {', '.join(allowed)})")


def _show(v: Any) -> str:
    from ..scene.spec import show_value

    return show_value(v)


def _typed(src: Path, key: str, v: Any) -> Any:
    types = _TYPES[key]
    if isinstance(v, bool) and bool not in types or not isinstance(v, types):
        want = " or ".join(t.__name__ for t in types)
        raise BenchError(f"{src}: {key}: expected {want}, got {type(v).__name__} {_show(v)}")
    if isinstance(v, float) and not math.isfinite(v):
        raise BenchError(f"{src}: {key}: expected a finite number, got {_show(v)}")
    if key == "limit" and v < 0:
        raise BenchError(f"{src}: {key}: expected a number of problems >= 0 (0: all), got {v}")
    if isinstance(v, str) and not v.strip():
        raise BenchError(f"{src}: {key}: expected a non-empty string")
    return v


def _problem_fields(item: dict[str, Any]) -> None:
    """Types of a problem mapping's values (raised as BenchError; the caller adds file and index)."""
    for k in ("path", "scene", "request", "set", "name", "robot"):
        if k in item and (not isinstance(item[k], str) or not item[k].strip()):
            raise BenchError(f"{k}: expected a non-empty string, got {type(item[k]).__name__} {_show(item[k])}")
    if "limit" in item and (isinstance(item["limit"], bool) or not isinstance(item["limit"], int)
                            or item["limit"] < 0):
        raise BenchError(f"limit: expected an integer >= 0 (0: all), got {_show(item['limit'])}")


def parse_suite(data: Any, source: str | Path, *, check_planners: bool = True) -> Suite:
    """Validate the parsed YAML of a suite file."""
    src = Path(source)
    base = src.resolve().parent
    if not isinstance(data, dict):
        raise BenchError(f"{src}: a suite file is a mapping (name, problems, planners, ...), got {type(data).__name__}")
    _unknown("", data, TOP_KEYS, src)
    vals = {k: _typed(src, k, v) for k, v in data.items() if k not in ("problems", "planners") and v is not None}
    robot = vals.get("robot", "panda")
    limit = vals.get("limit", 0)
    problems = _problems(data, src, base, robot, limit)
    planners = _planners(data, src, check_planners)
    return Suite(
        source=src, problems=tuple(dedupe(problems)), planners=tuple(planners),
        options={k: vals[k] for k in OPTION_KEYS if k in vals},
        db=_rel(base, vals["db"]) if "db" in vals else None,
        log_dir=_rel(base, vals["log_dir"]) if "log_dir" in vals else None,
        report=_rel(base, vals["report"]) if "report" in vals else None,
        robot=robot, limit=limit,
    )


def _rel(base: Path, p: str) -> Path:
    """A suite file's path: ``~`` expanded, relative to the suite file's folder ``base``."""
    q = Path(p).expanduser()
    return q if q.is_absolute() else base / q


def _entries(data: dict, key: str, what: str, src: Path) -> list:
    """The list under ``key`` (absent or null: empty)."""
    raw = data.get(key) or []
    if not isinstance(raw, list):
        raise BenchError(f"{src}: {key}: expected a list of {what}, got {type(raw).__name__}")
    return raw


def _problems(data: dict, src: Path, base: Path, robot: str, limit: int) -> list[ProblemRef]:
    """``problems:``, every entry expanded (errors name the entry's index)."""
    problems: list[ProblemRef] = []
    for i, item in enumerate(_entries(data, "problems", "paths or mappings", src)):
        where = f"problems[{i}]"
        try:
            problems.extend(_problem(item, src, base, where, robot, limit))
        except BenchError as exc:
            msg = str(exc)
            raise BenchError(msg if msg.startswith(str(src)) else f"{src}: {where}: {msg}") from None
        except (OSError, ValueError) as exc:  # a NUL byte, a name too long for the file system
            raise BenchError(f"{src}: {where}: not a usable path: {str(exc)[:200]}") from None
    return problems


def _problem(item: Any, src: Path, base: Path, where: str, robot: str, limit: int) -> list[ProblemRef]:
    """One ``problems:`` entry: a path (``scene:request`` for a MoveIt pair) or a mapping
    (path, or scene + request; set, name, robot, limit)."""
    if isinstance(item, str):
        text = item
        if not _rel(base, text).exists() and ":" in text:
            a, _, b = text.rpartition(":")
            text = f"{_rel(base, a)}:{_rel(base, b)}"
        else:
            text = str(_rel(base, text))
        return expand_path(text, robot=robot, limit=limit)
    if not isinstance(item, dict):
        raise BenchError(f"expected a path or a mapping, got {type(item).__name__} {_show(item)}")
    _unknown(where + ".", item, PROBLEM_KEYS, src)
    _problem_fields(item)
    r = item.get("robot", robot)
    lim = item.get("limit", limit)
    if "path" in item and ("scene" in item or "request" in item):
        raise BenchError("give either path or scene (+ request), not both")
    if "path" in item:
        return expand_path(_rel(base, str(item["path"])), robot=r, set_name=item.get("set"),
                           limit=lim, name=item.get("name"))
    if "scene" in item:
        spec = str(_rel(base, str(item["scene"])))
        if "request" in item:
            spec = f"{spec}:{_rel(base, str(item['request']))}"
        return expand_path(spec, robot=r, set_name=item.get("set"), name=item.get("name"))
    raise BenchError("a problem mapping needs path, or scene (and request for MoveIt)")


def _planners(data: dict, src: Path, check_planners: bool) -> list[PlannerConfig]:
    """``planners:``, every entry a configuration, their names unique."""
    planners: list[PlannerConfig] = []
    for i, item in enumerate(_entries(data, "planners", "names or mappings", src)):
        where = f"planners[{i}]"
        try:
            planners.append(_planner(item, src, where, check_planners))
        except BenchError as exc:
            raise BenchError(f"{src}: {where}: {exc}") from None
        except PlanningError as exc:  # unknown planner name (with a did-you-mean hint)
            raise BenchError(f"{src}: {where}: {exc}") from None
    try:
        check_unique(tuple(planners))
    except BenchError as exc:
        raise BenchError(f"{src}: planners: {exc}") from None
    return planners


def _planner(item: Any, src: Path, where: str, check_planners: bool) -> PlannerConfig:
    """One ``planners:`` entry: a registry name or a mapping (planner, name, params)."""
    if isinstance(item, str):
        return PlannerConfig.make(item, check=check_planners)
    if not isinstance(item, dict):
        raise BenchError(f"expected a planner name or a mapping, got {type(item).__name__} {_show(item)}")
    _unknown(where + ".", item, PLANNER_KEYS, src)
    if "planner" not in item:
        raise BenchError("a planner mapping needs 'planner' (a registry name)")
    for k in ("planner", "name"):
        if k in item and (not isinstance(item[k], str) or not item[k].strip()):
            raise BenchError(f"{k}: expected a non-empty string, got {type(item[k]).__name__} "
                             f"{_show(item[k])}")
    params = item.get("params") or {}
    if not isinstance(params, dict):
        raise BenchError(f"params: expected a mapping, got {type(params).__name__}")
    return PlannerConfig.make(str(item["planner"]), name=item.get("name"), params=params, check=check_planners)


def load_suite(path: str | Path, *, check_planners: bool = True) -> Suite:
    """Read and validate a suite file (raises :class:`BenchError` with the key path)."""
    from ..scene.load import read_yaml

    try:
        data = read_yaml(path, what="suite file")
    except SceneError as exc:
        raise BenchError(str(exc)) from None
    return parse_suite(data, path, check_planners=check_planners)
