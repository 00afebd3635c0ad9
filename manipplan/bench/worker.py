"""One benchmark run, executed inside a worker process (local pool or Ray).

A worker builds its own robot and problem (cached per process), seeds OMPL through the planner
settings, runs :func:`manipplan.pipeline.run` and returns a plain ``dict`` of run properties
(see :data:`manipplan.bench.arena.RUN_PROPERTIES`). Exceptions become records with
``fault = "exception"``; a worker that dies or hangs is recorded by the parent.
"""

from __future__ import annotations

import math
import os
import socket
import time
import traceback
from dataclasses import dataclass
from typing import Any

from .arena import STATUS_CODE
from .options import PlannerConfig
from .problem_sets import ProblemRef

_ROBOTS: dict[str, Any] = {}
_SOURCES: dict[tuple[str, ...], Any] = {}


@dataclass(frozen=True, kw_only=True)
class RunTask:
    """Everything a worker needs for one run (picklable, no heavy objects)."""

    problem: ProblemRef
    planner: PlannerConfig
    run_index: int
    seed: int
    time_limit: float
    simplify_time_limit: float = 0.5
    collision_backend: str = "coal"
    validation_backend: str = "coal"
    independent_check: bool = False
    planner_spec: Any = None  # the PlannerSpec of planner.planner (registered in the worker if missing)

    @property
    def key(self) -> tuple[str, str, int]:
        """(experiment name, planner configuration name, run index)."""
        return (self.problem.name, self.planner.name, self.run_index)


def worker_id() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"


def base_record(task: RunTask) -> dict[str, Any]:
    """The properties every record has, whatever happened."""
    return {"run index": task.run_index, "seed": task.seed, "worker": worker_id()}


def fault_record(task: RunTask, fault: str, message: str, elapsed: float | None, *,
                 worker: str | None = "") -> dict[str, Any]:
    """A run lost to a worker fault: ``crash`` / ``exception`` → status Crash, ``timeout`` → Timeout.
    ``worker`` names the worker that lost it ("" = this process, None = unknown)."""
    outcome = "timeout" if fault == "timeout" else "crashed"
    rec = base_record(task)
    if worker != "":
        rec["worker"] = worker
    rec.update({"status": STATUS_CODE[outcome], "outcome": outcome, "solved": False,
                "approximate solution": False, "trajectory valid": False, "fault": fault,
                "message": message, "total time": elapsed})
    return rec


def _ensure_planner(spec: Any) -> None:  # noqa: ANN401 - a PlannerSpec or None
    """Register in this worker a planner the batch's process registered at run time
    (:func:`manipplan.planning.register_planner` with an importable ``impl``)."""
    if spec is None:
        return
    from ..planning.registry import PLANNERS, register_planner

    if PLANNERS.get(spec.name) != spec:
        register_planner(spec)


def _robot(name: str) -> Any:
    from ..robot import Robot

    r = _ROBOTS.get(name)
    if r is None:
        r = _ROBOTS[name] = Robot.load(name)
    return r


def _source(ref: ProblemRef) -> Any:
    """The parsed scene file / MoveIt pair, cached per worker process."""
    key = ref.files
    src = _SOURCES.get(key)
    if src is None:
        from ..scene import load_moveit, load_scene

        src = load_moveit(ref.scene, ref.request) if ref.kind == "moveit" else load_scene(ref.scene)
        if len(_SOURCES) > 256:
            _SOURCES.clear()
        _SOURCES[key] = src
    return src


def build(task: RunTask) -> tuple[Any, Any]:
    """The planning problem and pipeline options of a run (through :func:`manipplan.loader.load`)."""
    from ..loader import load

    ref = task.problem
    settings = dict(name=task.planner.planner, time_limit=task.time_limit, seed=task.seed,
                    params=task.planner.params_dict, simplify_time_limit=task.simplify_time_limit,
                    validation_backend=task.validation_backend, backend=task.collision_backend)
    loaded = load(_source(ref), robot=_robot(ref.robot) if ref.kind == "moveit" else None, settings=settings,
                  pipeline={"independent_check": task.independent_check}, check_params=False)
    return loaded.problem, loaded.options


def _num(v: Any) -> float | None:
    try:
        f = float(v)
    except (TypeError, ValueError):
        return None
    return f if math.isfinite(f) else None


def record_from_outcome(task: RunTask, out: Any, wall: float) -> dict[str, Any]:
    """Run properties of a pipeline :class:`~manipplan.pipeline.Outcome`."""
    plan = out.plan
    pt, ot = plan.timings, out.timings
    rec = base_record(task)
    status = out.status.value
    has_path = plan.raw_path is not None
    sing = out.singularity
    rec.update({
        "status": STATUS_CODE.get(status, 0),
        "outcome": status,
        "solved": plan.solved,
        "approximate solution": plan.status.value == "approximate",
        "correct solution": (bool(plan.validation.ok) if plan.validation is not None else None) if has_path else None,
        "trajectory valid": bool(out.ok),
        "time": pt.get("plan"),
        "ik time": pt.get("ik"),
        "simplification time": pt.get("simplify", 0.0 if pt.get("plan") is not None else None),
        "validation time": pt.get("validate"),
        "retiming time": ot.get("retime"),
        "check time": ot.get("check"),
        "analysis time": ot.get("analysis"),
        "total time": wall,
        "solution length": _num(plan.length_raw),
        "solution segments": len(plan.raw_path) - 1 if has_path else None,
        "simplified solution length": _num(plan.length),
        "simplified solution segments": len(plan.path) - 1 if plan.path is not None else None,
        "trajectory duration": _num(out.trajectory.duration) if out.trajectory is not None else None,
        "graph states": plan.planner_data_vertices,
        "validity checks": plan.n_checks,
        "motion checks": plan.n_motion_checks,
        "min manipulability": _num(sing.report.min_manipulability) if sing is not None else None,
        "min clearance": _num(out.min_clearance),
        "planner parameters": ",".join(f"{k}={v}" for k, v in sorted(plan.params.items())) or None,
        "fault": None,
        "message": out.message or ("; ".join(out.warnings) if out.warnings else None),
    })
    return rec


def execute_run(task: RunTask) -> dict[str, Any]:
    """Run one benchmark run; never raises (exceptions become ``fault = "exception"`` records)."""
    t0 = time.perf_counter()
    try:
        _ensure_planner(task.planner_spec)
        from ..pipeline import run

        problem, opts = build(task)
        out = run(problem, opts)
        rec = record_from_outcome(task, out, time.perf_counter() - t0)
        del problem, out
        return rec
    except Exception as exc:  # noqa: BLE001 - recorded with its evidence, the batch goes on
        tb = traceback.extract_tb(exc.__traceback__)
        where = f" (at {tb[-1].filename.rsplit('/', 1)[-1]}:{tb[-1].lineno})" if tb else ""
        return fault_record(task, "exception", f"{type(exc).__name__}: {exc}{where}", time.perf_counter() - t0)


def warm_up(problems: list[ProblemRef] | tuple[ProblemRef, ...] = ()) -> None:
    """Import the pipeline, load robots and compiled kernels, and run the pipeline once per
    problem (RRTConnect, 0.1 s), so that the first timed run pays no start-up costs."""
    import manipplan.pipeline  # noqa: F401
    import manipplan.singularity  # noqa: F401
    import manipplan.timing  # noqa: F401
    from manipplan.pipeline import run
    from manipplan.planning.ompl_bridge import _ompl

    _ompl()
    for ref in problems:
        task = RunTask(problem=ref, planner=PlannerConfig(name="RRTConnect", planner="RRTConnect"),
                       run_index=0, seed=0, time_limit=0.1, simplify_time_limit=0.1)
        try:
            problem, opts = build(task)
            run(problem, opts)
        except Exception:  # noqa: BLE001, S112 - the real runs report it with evidence
            continue
