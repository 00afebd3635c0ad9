"""The one-call Python API: :func:`plan` from a scene file, a MoveIt pair, or objects."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .pipeline import Outcome
    from .robot import Robot
    from .scene.model import Scene
    from .scene.spec import SceneSpec


def plan(
    scene: str | Path | SceneSpec | None = None,
    *,
    robot: str | Robot | None = None,
    start: Any = None,
    goal: Any = None,
    world: Scene | None = None,
    moveit_scene: str | Path | None = None,
    moveit_request: str | Path | None = None,
    planner: str | None = None,
    time_limit: float | None = None,
    seed: int | None = None,
    params: dict[str, Any] | None = None,
    velocity_scaling: float | None = None,
    acceleration_scaling: float | None = None,
    torque_limits: bool | None = None,
    jerk: bool | float | None = None,
    singularity_policy: str = "warn",  # warn | reject | replan (or a SingularityPolicy)
    independent_check: bool = False,
) -> Outcome:
    """Plan, time-parameterize and validate one motion; returns a :class:`~manipplan.pipeline.Outcome`.

    ``independent_check=True`` adds python-fcl's second opinion: the returned path and the timed
    trajectory re-checked at 0.01 rad by an independent narrowphase (tens to hundreds of ms);
    without it, both are certified free by the default (coal + sphere bounds) checks.

    Give one of: ``scene`` (a scene.yaml path or a loaded SceneSpec); ``moveit_scene`` +
    ``moveit_request`` (+ ``robot`` registry name, default panda); or ``robot`` + ``start`` +
    ``goal`` (+ ``world``). Keyword settings override the file's. Bad input raises a
    :class:`~manipplan.errors.ManipplanError`; planning failures are ``outcome.status``.
    """
    from .loader import load
    from .pipeline import run

    _check_args(scene=scene, robot=robot, world=world, moveit_scene=moveit_scene, moveit_request=moveit_request,
                planner=planner, params=params, torque_limits=torque_limits, jerk=jerk,
                independent_check=independent_check)
    settings: dict[str, Any] = {"name": planner, "time_limit": time_limit, "seed": seed,
                                "params": None if params is None else dict(params)}
    if independent_check:
        settings["validation_backend"] = "fcl"
    loaded = load(scene, moveit_scene=moveit_scene, moveit_request=moveit_request,
                  robot=robot if scene is None else None, start=start, goal=goal, world=world, settings=settings,
                  pipeline={"velocity_scaling": velocity_scaling, "acceleration_scaling": acceleration_scaling,
                            "torque_limits": torque_limits,
                            "jerk_scaling": None if isinstance(jerk, bool) or jerk is None else float(jerk),
                            "singularity_policy": singularity_policy,
                            "independent_check": independent_check})
    options = loaded.options
    if isinstance(jerk, bool):  # True: the robot's jerk limits; False: no jerk limit (whatever the file says)
        options = dataclasses.replace(options, jerk_scaling=1.0 if jerk else None)
    return run(loaded.problem, options)


def _check_args(**kw: Any) -> None:
    """Types of :func:`plan`'s arguments, as :class:`~manipplan.errors.ManipplanError`s (not
    ``AttributeError``s from deep inside)."""
    from .errors import PlanningError
    from .robot import Robot
    from .scene.model import Scene
    from .scene.spec import SceneSpec

    def bad(name: str, want: str) -> PlanningError:
        v = kw[name]
        return PlanningError(f"plan(): {name} must be {want}, got {type(v).__name__} {v!r:.80}")

    if kw["scene"] is not None and not isinstance(kw["scene"], str | Path | SceneSpec):
        raise bad("scene", "a scene.yaml path or a SceneSpec")
    if kw["robot"] is not None and not isinstance(kw["robot"], str | Path | Robot):
        raise bad("robot", "a registry name, a robot config / URDF path, or a Robot")
    if kw["world"] is not None and not isinstance(kw["world"], Scene):
        raise bad("world", "a manipplan.scene.Scene")
    for k in ("moveit_scene", "moveit_request"):
        if kw[k] is not None and not isinstance(kw[k], str | Path):
            raise bad(k, "a file path")
    if kw["planner"] is not None and not isinstance(kw["planner"], str):
        raise bad("planner", "a planner name (see `manipplan planners`)")
    if kw["torque_limits"] is not None and not isinstance(kw["torque_limits"], bool):
        raise bad("torque_limits", "True, False or None")
    j = kw.get("jerk")
    if j is not None and not isinstance(j, bool) and not (isinstance(j, int | float) and 0 < j <= 1):
        raise bad("jerk", "True, False, None or a jerk-limit scaling in (0, 1]")
    if not isinstance(kw["independent_check"], bool):
        raise bad("independent_check", "True or False")
    p = kw["params"]
    if p is not None and (not isinstance(p, dict) or not all(isinstance(k, str) for k in p)):
        raise bad("params", "a mapping {name: value}")


def plan_task(
    task: str | Path | Any,
    *,
    planner: str | None = None,
    time_limit: float | None = None,
    seed: int | None = None,
    velocity_scaling: float | None = None,
    acceleration_scaling: float | None = None,
    independent_check: bool = False,
) -> Any:  # noqa: ANN401 (manipplan.task.TaskResult)
    """Plan a task (a task file path or a loaded :class:`~manipplan.task.TaskSpec`): every stage
    in order, each against the world as it is at that point; returns a
    :class:`~manipplan.task.TaskResult` (``docs/tasks.md``). Keyword settings override the
    file's. Bad input raises a :class:`~manipplan.errors.ManipplanError`; a stage that cannot be
    planned is ``result.status`` with ``result.failed_stage`` and the reason in ``result.message``.
    """
    from .errors import PlanningError
    from .task import TaskSpec
    from .task import plan_task as _plan_task

    if not isinstance(task, str | Path | TaskSpec):
        raise PlanningError(f"plan_task(): task must be a task file path or a TaskSpec, got {type(task).__name__}")
    if planner is not None and not isinstance(planner, str):
        raise PlanningError("plan_task(): planner must be a planner name (see `manipplan planners`)")
    if not isinstance(independent_check, bool):
        raise PlanningError("plan_task(): independent_check must be True or False")
    for name, v in (("velocity_scaling", velocity_scaling), ("acceleration_scaling", acceleration_scaling)):
        if v is not None and not (isinstance(v, int | float) and not isinstance(v, bool) and 0 < v <= 1):
            raise PlanningError(f"plan_task(): {name} must be in (0, 1], got {v!r}")
    if time_limit is not None and not (isinstance(time_limit, int | float) and time_limit > 0):
        raise PlanningError(f"plan_task(): time_limit must be a positive number of seconds, got {time_limit!r}")
    if seed is not None and (not isinstance(seed, int) or isinstance(seed, bool) or seed < 0):
        raise PlanningError(f"plan_task(): seed must be a non-negative integer, got {seed!r}")
    return _plan_task(task, planner=planner, time_limit=time_limit, seed=seed, velocity_scaling=velocity_scaling,
                      acceleration_scaling=acceleration_scaling, independent_check=independent_check)
