"""The one loader: any problem source → :class:`Loaded` (planning problem + pipeline options).

Sources: a ``scene.yaml`` (path or loaded :class:`~manipplan.scene.SceneSpec`), a MoveIt
``PlanningScene`` + ``MotionPlanRequest`` pair (paths, or a loaded
:class:`~manipplan.scene.moveit.MoveItProblem`), or objects (robot + start + goal [+ world]). A
benchmark suite entry is one of the first two. :func:`manipplan.plan`, the CLI (``plan``,
``check``, ``cspace``) and the benchmark worker all build their problems here, so a scene means
the same thing everywhere: the file's planner block and limits, then the caller's overrides.

Parsing stays with :mod:`manipplan.scene` (``load_scene``, ``load_moveit``) and robots with
:class:`~manipplan.robot.Robot`; resolving a file against its robot (joint names, frames,
constraints) with :mod:`manipplan.resolve`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .pipeline import PipelineOptions
    from .planning.problem import PlanningProblem
    from .robot import Robot
    from .scene.model import Scene
    from .scene.moveit import MoveItProblem
    from .scene.spec import SceneSpec

#: pipeline options a caller may override (None = the source's value, else the default)
PIPELINE_KEYS = ("velocity_scaling", "acceleration_scaling", "torque_limits", "jerk_scaling",
                 "singularity_policy", "independent_check")


@dataclass(frozen=True)
class Loaded:
    """A loaded problem: what to plan and how to run the pipeline on it. ``source``: the file
    the problem came from (for reports; "" for objects); ``spec``: the parsed source (a
    SceneSpec or a MoveItProblem; None for objects)."""

    problem: PlanningProblem
    options: PipelineOptions
    source: str = ""
    spec: Any = None


def load(
    scene: str | Path | SceneSpec | MoveItProblem | None = None,
    *,
    moveit_scene: str | Path | None = None,
    moveit_request: str | Path | None = None,
    robot: str | Path | Robot | None = None,
    start: Any = None,
    goal: Any = None,
    world: Scene | None = None,
    settings: dict[str, Any] | None = None,
    pipeline: dict[str, Any] | None = None,
    check_params: bool = True,
    params_from: str | None = None,
) -> Loaded:
    """Load one problem (see the module docstring for the sources).

    ``settings``: :class:`~manipplan.planning.PlannerSettings` fields overriding the source's
    planner block (None values are ignored); ``pipeline``: :class:`~manipplan.pipeline.PipelineOptions`
    fields overriding the source's limits (None values are ignored). ``robot``: the robot of a
    MoveIt pair (registry name, config/URDF path or Robot; default panda), of the object form,
    or a pre-loaded robot for a scene file that names the same one. With ``check_params`` the
    planner parameters are checked before anything is built; the error names ``params_from``
    (default: the scene file's ``planner.params``, or ``params (--param)`` for given params).
    Raises :class:`~manipplan.errors.ManipplanError` subclasses for bad input.
    """
    from .errors import PlanningError
    from .scene.moveit import MoveItProblem
    from .scene.spec import SceneSpec

    overrides = {k: v for k, v in (settings or {}).items() if v is not None}
    where = params_from or "params (--param)"
    if isinstance(scene, str | Path):
        from .scene import load_scene

        scene = load_scene(scene)
    if isinstance(scene, SceneSpec):
        return _from_spec(scene, overrides, pipeline, robot=robot, check=check_params,
                          where=params_from or ("params (--param)" if "params" in overrides
                                                else f"{scene.source or '<scene>'}: planner.params"))
    if scene is not None and not isinstance(scene, MoveItProblem):
        raise PlanningError(f"load: scene must be a scene.yaml path, a SceneSpec or a MoveItProblem, got "
                            f"{type(scene).__name__}")
    if scene is None and (moveit_scene is not None or moveit_request is not None):
        if moveit_scene is None or moveit_request is None:
            raise PlanningError("give both moveit_scene and moveit_request")
        from .scene import load_moveit

        scene = load_moveit(moveit_scene, moveit_request)
    if isinstance(scene, MoveItProblem):
        return _from_moveit(scene, overrides, pipeline, robot=robot, check=check_params, where=where)
    if robot is None or start is None or goal is None:
        raise PlanningError("give a scene file, a MoveIt scene/request pair, or robot + start + goal")
    return _from_objects(robot, start, goal, world, overrides, pipeline, check=check_params, where=where)


def robot_of(spec: SceneSpec) -> Robot:
    """The robot a scene.yaml names, with its overrides (URDF, SRDF, group, joints, tip, fixed
    joints); pass it back as ``load(spec, robot=...)`` to load it once."""
    from .resolve import robot_for_spec

    return robot_for_spec(spec)


def _options(defaults: dict[str, Any], pipeline: dict[str, Any] | None) -> PipelineOptions:
    from .errors import PlanningError
    from .pipeline import PipelineOptions

    given = {k: v for k, v in (pipeline or {}).items() if v is not None}
    unknown = sorted(set(given) - set(PIPELINE_KEYS))
    if unknown:
        raise PlanningError(f"load: unknown pipeline option {unknown[0]!r}; options: {', '.join(PIPELINE_KEYS)}")
    return PipelineOptions(**{**defaults, **given})


def _check(name: str, params: dict[str, Any], where: str) -> None:
    from .resolve import check_planner_params

    check_planner_params(name, params, where=where)


def _from_spec(spec: SceneSpec, overrides: dict[str, Any], pipeline: dict[str, Any] | None, *,
               robot: Any, check: bool, where: str) -> Loaded:
    from .resolve import problem_from_spec
    from .robot import Robot

    if check:
        _check(overrides.get("name", spec.planner.name), overrides.get("params", spec.planner.params), where)
    problem = problem_from_spec(spec, robot=robot if isinstance(robot, Robot) else None, **overrides)
    lim = spec.limits
    opts = _options({"velocity_scaling": lim.velocity_scaling, "acceleration_scaling": lim.acceleration_scaling,
                     "torque_limits": lim.torque, "jerk_scaling": lim.jerk}, pipeline)
    return Loaded(problem, opts, str(spec.source or ""), spec)


def _from_moveit(mp: MoveItProblem, overrides: dict[str, Any], pipeline: dict[str, Any] | None, *,
                 robot: Any, check: bool, where: str) -> Loaded:
    from .planning.problem import PlannerSettings
    from .resolve import problem_from_moveit

    if check:
        _check(overrides.get("name", PlannerSettings().name), overrides.get("params", {}), where)
    problem = problem_from_moveit(mp, robot if robot is not None else "panda", **overrides)
    opts = _options({"velocity_scaling": mp.velocity_scaling, "acceleration_scaling": mp.acceleration_scaling},
                    pipeline)
    return Loaded(problem, opts, str(mp.request_source or ""), mp)


def _from_objects(robot: Any, start: Any, goal: Any, world: Scene | None, overrides: dict[str, Any],
                  pipeline: dict[str, Any] | None, *, check: bool, where: str) -> Loaded:
    from .planning.problem import PlannerSettings, build_problem
    from .robot import Robot
    from .scene.model import Scene as _Scene

    settings = PlannerSettings(**overrides)
    if check:
        _check(settings.name, settings.params, where)
    r = Robot.load(robot) if isinstance(robot, str | Path) else robot
    problem = build_problem(r, world or _Scene(), start, goal, settings)
    return Loaded(problem, _options({}, pipeline))
