"""Tasks: a scene plus an ordered list of stages (move, lin, attach, detach, gripper), planned as
a whole (``docs/tasks.md``).

    import manipplan
    res = manipplan.plan_task("scenes/tasks/panda_pick_place.yaml")
    print(res.status, [(s.name, s.status.value) for s in res.stages])

Names load on first use (the CLI imports :mod:`manipplan.task.cli` at start-up, which must not
pull in the planner).
"""

from __future__ import annotations

from importlib import import_module
from typing import Any

_LAZY = {
    "plan_task": "manipplan.task.plan",
    "StageResult": "manipplan.task.result",
    "TaskResult": "manipplan.task.result",
    **{n: "manipplan.task.spec" for n in ("AttachStage", "DetachStage", "GripperStage", "LinStage", "MoveStage",
                                          "PlaceTarget", "TaskSpec", "ToolTarget", "load_task", "parse_task")},
}

__all__ = sorted(_LAZY)


def __getattr__(name: str) -> Any:  # noqa: ANN401
    mod = _LAZY.get(name)
    if mod is None:
        raise AttributeError(f"module 'manipplan.task' has no attribute {name!r}")
    value = getattr(import_module(mod), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(__all__)
