"""Tasks: a scene plus an ordered list of stages (move, lin, attach, detach, gripper), planned as
a whole (``docs/tasks.md``).

    import manipplan
    res = manipplan.plan_task("scenes/tasks/panda_pick_place.yaml")
    print(res.status, [(s.name, s.status.value) for s in res.stages])
"""

from __future__ import annotations

from .plan import plan_task
from .result import StageResult, TaskResult
from .spec import (
    AttachStage,
    DetachStage,
    GripperStage,
    LinStage,
    MoveStage,
    PlaceTarget,
    TaskSpec,
    ToolTarget,
    load_task,
    parse_task,
)

__all__ = ["AttachStage", "DetachStage", "GripperStage", "LinStage", "MoveStage", "PlaceTarget", "StageResult",
           "TaskResult", "TaskSpec", "ToolTarget", "load_task", "parse_task", "plan_task"]
