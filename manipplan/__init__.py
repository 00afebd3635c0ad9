"""manipplan: collision-free, time-optimal motion planning for robot arms.

    import manipplan
    out = manipplan.plan("scenes/panda_table.yaml")
    print(out.status, out.trajectory.duration)

Heavy modules (Pinocchio, OMPL, toppra) load on first use, so ``import manipplan`` is fast.
"""

from __future__ import annotations

from importlib import import_module
from typing import Any

from .errors import (
    BackendNotFound,
    ManipplanError,
    PlanningError,
    RobotError,
    SceneError,
    TimingError,
)

__version__ = "0.1.0"

_LAZY = {
    "plan": "manipplan.api",
    "plan_task": "manipplan.api",
    "load_task": "manipplan.task",
    "TaskResult": "manipplan.task",
    "Robot": "manipplan.robot",
    "available_robots": "manipplan.registry",
    "solve_ik": "manipplan.ik",
    "solve_ik_many": "manipplan.ik",
    "IKOptions": "manipplan.ik",
    "make_checker": "manipplan.collision",
    "load_scene": "manipplan.scene",
    "load_moveit": "manipplan.scene",
    "Scene": "manipplan.scene.model",
    "Obstacle": "manipplan.scene.model",
    "Shape": "manipplan.scene.model",
    "Pose": "manipplan.scene.model",
    "PoseGoal": "manipplan.scene.model",
    "PlannerSettings": "manipplan.planning.problem",
    "PlanningProblem": "manipplan.planning.problem",
    "PlanResult": "manipplan.planning.problem",
    "Status": "manipplan.planning.problem",
    "build_problem": "manipplan.planning.problem",
    "solve": "manipplan.planning.solve",
    "available_planners": "manipplan.planning.registry",
    "PipelineOptions": "manipplan.pipeline",
    "Outcome": "manipplan.pipeline",
    "run": "manipplan.pipeline",
    "problem_from_spec": "manipplan.resolve",
    "problem_from_moveit": "manipplan.resolve",
    "retime": "manipplan.timing",
    "Trajectory": "manipplan.timing",
}

__all__ = [
    "BackendNotFound",
    "ManipplanError",
    "PlanningError",
    "RobotError",
    "SceneError",
    "TimingError",
    "__version__",
    *_LAZY,
]


def __getattr__(name: str) -> Any:
    mod = _LAZY.get(name)
    if mod is None:
        raise AttributeError(f"module 'manipplan' has no attribute {name!r}")
    value = getattr(import_module(mod), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(__all__)
