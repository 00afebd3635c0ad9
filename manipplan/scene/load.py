"""Reading scene files from disk: manipplan ``scene.yaml`` and MoveIt message YAML."""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path
from typing import Any

import yaml

from ..errors import SceneError
from .moveit import (
    MoveItProblem,
    MoveItRequest,
    MoveItScene,
    motion_plan_request_from_dict,
    moveit_problem,
    planning_scene_from_dict,
)
from .spec import SceneSpec, parse_scene

__all__ = [
    "load_moveit",
    "load_moveit_request",
    "load_moveit_scene",
    "load_scene",
    "parse_scene",
    "read_yaml",
]

_BaseLoader: Any = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


class _UniqueKeyLoader(_BaseLoader):  # type: ignore[misc, valid-type]
    """A safe loader that refuses repeated mapping keys (PyYAML silently keeps the last one)."""


def _construct_unique_mapping(loader: Any, node: yaml.MappingNode, deep: bool = False) -> dict:
    loader.flatten_mapping(node)
    seen: dict[Any, Any] = {}
    for key_node, _ in node.value:
        key = loader.construct_object(key_node, deep=deep)
        try:
            hash(key)
        except TypeError:
            raise yaml.constructor.ConstructorError(
                "while reading a mapping", node.start_mark,
                f"found a {type(key).__name__} as a mapping key (keys must be plain names)", key_node.start_mark
            ) from None
        if key in seen:
            mark = key_node.start_mark
            raise yaml.constructor.ConstructorError(
                "while reading a mapping", node.start_mark, f"found duplicate key {key!r}", mark
            )
        seen[key] = True
    return loader.construct_mapping(node, deep=deep)


_UniqueKeyLoader.add_constructor(
    yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_unique_mapping
)


def read_yaml(path: str | Path, *, what: str = "scene file", unique_keys: bool = True) -> Any:
    """Parse one YAML file (the first document of a multi-document stream, like ``ros2 topic echo``).

    Raises :class:`SceneError` for a missing/unreadable file and for YAML syntax errors (with the
    line and column).
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise SceneError(f"{what} not found: {p}") from None
    except IsADirectoryError:
        raise SceneError(f"{what} {p} is a directory, expected a YAML file") from None
    except UnicodeDecodeError as exc:
        raise SceneError(f"{p}: not a text (UTF-8) file, expected YAML: {exc}") from None
    except OSError as exc:
        raise SceneError(f"cannot read {what} {p}: {exc}") from exc
    loader = _UniqueKeyLoader if unique_keys else _BaseLoader
    try:
        docs = [d for d in yaml.load_all(text, Loader=loader) if d is not None]
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        at = f"line {mark.line + 1}, column {mark.column + 1}: " if mark is not None else ""
        context = exc.context or ""
        cm = exc.context_mark
        if context and cm is not None and mark is not None and cm.line != mark.line:
            context += f" (started at line {cm.line + 1})"
        problem = "; ".join(str(s) for s in (context, exc.problem) if s)
        raise SceneError(f"{p}: {at}not valid YAML: {problem}") from None
    except yaml.YAMLError as exc:
        raise SceneError(f"{p}: not valid YAML: {exc}") from None
    except (ValueError, TypeError, OverflowError, RecursionError) as exc:
        # PyYAML's own constructors: an integer of more than 4300 digits, an unhashable
        # (list or mapping) key, nesting deeper than the interpreter's recursion limit
        text = str(exc)
        if "integer string conversion" in text:
            text = "a number with more than 4300 digits"
        raise SceneError(f"{p}: not valid YAML: {text[:200]}") from None
    if len(docs) > 1 and unique_keys:
        raise SceneError(f"{p}: expected one YAML document, found {len(docs)} (separated by ---)")
    return docs[0] if docs else None


def load_scene(path: str | Path) -> SceneSpec:
    """Read and validate a manipplan ``scene.yaml`` (relative paths are relative to it)."""
    return parse_scene(read_yaml(path, what="scene file"), source=Path(path))


def load_moveit_scene(path: str | Path, *, world_frames: Iterable[str] = ()) -> MoveItScene:
    """Read a ``moveit_msgs/PlanningScene`` YAML file."""
    data = read_yaml(path, what="PlanningScene file", unique_keys=False)
    return planning_scene_from_dict(data, source=Path(path), world_frames=world_frames)


def load_moveit_request(path: str | Path) -> MoveItRequest:
    """Read a ``moveit_msgs/MotionPlanRequest`` YAML file."""
    data = read_yaml(path, what="MotionPlanRequest file", unique_keys=False)
    return motion_plan_request_from_dict(data, source=Path(path))


def load_moveit(
    scene_path: str | Path, request_path: str | Path, *, world_frames: Iterable[str] = ()
) -> MoveItProblem:
    """Read a MoveIt ``PlanningScene`` + ``MotionPlanRequest`` pair into a :class:`MoveItProblem`."""
    return moveit_problem(
        load_moveit_scene(scene_path, world_frames=world_frames), load_moveit_request(request_path)
    )
