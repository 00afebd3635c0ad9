"""The task file: a scene plus an ordered list of stages (``docs/tasks.md``).

A task file has the keys of a ``scene.yaml`` (robot, start, obstacles, attached, allowed
collisions, padding, planner, limits) except ``goal``, plus ``tool`` (the frame pose goals and
LIN stages move, default: the robot's tip) and ``stages``. It is validated with the scene
schema's machinery (pydantic, ``extra="forbid"``, key paths, did-you-mean) and turned into a frozen
:class:`TaskSpec`; the scene part is parsed by :func:`manipplan.scene.spec.parse_scene`, so
obstacles, shapes, meshes and the robot mean exactly what they mean in a scene file.

The order of the stages is checked when the file is read (an unknown object, ``detach`` of an
object that is not attached at that point, ``attach`` of one that already is, ``place`` without
the object in hand); what needs the robot (links, joints, frames, named states) is checked by
:func:`check_against_robot` when the task is planned, with the same messages.

This module reads the file; beside it: :mod:`~manipplan.task.stages` (the stage values and
:class:`TaskSpec`), :mod:`~manipplan.task.schema` (the file's schema), :mod:`~manipplan.task.checks`
(stage order, names against the robot). Every name stays importable from here.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from pydantic import ValidationError

from ..errors import SceneError
from ..scene.keypath import key_path_error
from ..scene.model import JointGoal, NamedGoal, Pose  # noqa: F401  (importable from here, as before)
from ..scene.spec import (  # noqa: F401  (likewise)
    JointListGoal,
    SceneSpec,
    _format_validation_error,
    check_file_mapping,
    joint_values_goal,
    parse_scene,
)
from .checks import check_against_robot, check_sequence, held_joint_limits  # noqa: F401  (re-exported)
from .schema import _SCENE_KEYS, StageIn, _TaskFileIn, stage_from_model  # noqa: F401  (StageIn: re-exported)
from .stages import (  # noqa: F401  (re-exported: manipplan.task.spec.<name> stays importable)
    LINE_TOLERANCE,
    ORIENTATION_TOLERANCE,
    POSITION_TOLERANCE,
    STAGE_TYPES,
    AttachStage,
    DetachStage,
    GripperStage,
    LinStage,
    MoveStage,
    Payload,
    PlaceTarget,
    Stage,
    TaskSpec,
    ToolTarget,
)

__all__ = ["AttachStage", "DetachStage", "GripperStage", "LinStage", "MoveStage", "Payload", "PlaceTarget", "Stage",
           "TaskSpec", "ToolTarget", "check_against_robot", "load_task", "parse_task"]


def load_task(path: str | Path) -> TaskSpec:
    """Read and validate a task file (relative paths are relative to it)."""
    from ..scene.load import read_yaml

    return parse_task(read_yaml(path, what="task file"), source=Path(path))


def parse_task(data: Any, source: str | Path | None = None) -> TaskSpec:
    """Validate the parsed YAML of a task file and build a :class:`TaskSpec` (raises
    :class:`~manipplan.errors.SceneError` naming the file and key path)."""
    src = Path(source) if source is not None else None
    check_file_mapping(data, src, "task", "robot, start, stages", "robot, start, obstacles, stages")
    if "goal" in data:
        raise key_path_error(src, "goal", "a task has no goal; give its motions as stages (type: move, lin, ...)")
    try:
        m = _TaskFileIn.model_validate(data)
    except ValidationError as exc:
        raise SceneError(_format_validation_error(exc, src).replace("<scene>", "<task>")) from None
    scene_data = {k: v for k, v in data.items() if k in _SCENE_KEYS}
    scene_data["goal"] = data["start"]  # unused: the stages are the motions
    scene = parse_scene(scene_data, source=src)
    stages = tuple(stage_from_model(s, i) for i, s in enumerate(m.stages))
    spec = TaskSpec(source=src, name=scene.name, description=scene.description, scene=scene, stages=stages,
                    tool=m.tool)
    check_sequence(spec)
    return spec
