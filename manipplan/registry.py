"""The robot registry: ``robots/<name>.yaml`` → a frozen :class:`RobotSpec`.

A robot config is one small YAML file::

    name: panda
    description: Franka Emika Panda
    urdf: package://example-robot-data/robots/panda_description/urdf/panda.urdf
    srdf: package://example-robot-data/robots/panda_description/srdf/panda.srdf
    group: arm                 # an SRDF group, or give `chain: {base: L0, tip: L1}` or `joints: [...]`
    tip: panda_hand            # the frame for pose goals, FK and manipulability
    fixed_joints: {panda_finger_joint1: 0.04}
    acceleration_limits: {panda_joint1: 15.0, ...}   # [rad/s^2]; URDFs carry none
    named_states: {ready: {panda_joint1: 0.0, ...}}  # in addition to the SRDF's group states
    home: ready

Paths are ``package://`` URIs (example-robot-data is always resolvable), absolute paths, or
paths relative to the YAML file. Search order for ``<name>.yaml``: the folders listed in the
``MANIPPLAN_ROBOT_PATH`` environment variable (``:``-separated), then the bundled ``robots/``.
"""

from __future__ import annotations

import difflib
import os
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path
from typing import Any

from .errors import RobotError

BUNDLED_ROBOTS = Path(__file__).resolve().parent.parent / "robots"

_ALLOWED_KEYS = {
    "name",
    "description",
    "urdf",
    "srdf",
    "group",
    "chain",
    "joints",
    "tip",
    "fixed_joints",
    "acceleration_limits",
    "default_acceleration_limit",
    "velocity_limits",
    "named_states",
    "home",
    "disabled_collisions",
    "package_dirs",
    "notes",
}


@dataclass(frozen=True)
class RobotSpec:
    """Everything needed to build a :class:`~manipplan.robot.Robot`, as plain data."""

    name: str
    urdf: str
    srdf: str | None = None
    group: str | None = None
    chain: tuple[str, str] | None = None
    joints: tuple[str, ...] | None = None
    tip: str | None = None
    fixed_joints: dict[str, float] = field(default_factory=dict)
    acceleration_limits: dict[str, float] = field(default_factory=dict)
    default_acceleration_limit: float | None = None
    velocity_limits: dict[str, float] = field(default_factory=dict)
    named_states: dict[str, dict[str, float]] = field(default_factory=dict)
    home: str | None = None
    disabled_collisions: tuple[tuple[str, str], ...] = ()
    package_dirs: tuple[str, ...] = ()
    description: str = ""
    source: str | None = None  # the YAML file it came from


def robot_search_path() -> list[Path]:
    extra = [Path(p) for p in os.environ.get("MANIPPLAN_ROBOT_PATH", "").split(os.pathsep) if p]
    return [*extra, BUNDLED_ROBOTS]


def available_robots() -> list[str]:
    """Names of every robot config on the search path, sorted."""
    names: set[str] = set()
    for d in robot_search_path():
        if d.is_dir():
            names.update(p.stem for p in d.glob("*.yaml"))
    return sorted(names)


def find_robot_file(name: str) -> Path:
    for d in robot_search_path():
        p = d / f"{name}.yaml"
        if p.is_file():
            return p
    known = available_robots()
    close = difflib.get_close_matches(name, known, n=1)
    hint = f" Did you mean {close[0]!r}?" if close else ""
    raise RobotError(
        f"unknown robot {name!r}.{hint} Known robots: {', '.join(known) or '(none)'}. "
        "Give a registry name, a robot config YAML path, or a URDF path."
    )


def _err(src: Path, key: str, msg: str) -> RobotError:
    return RobotError(f"robot config {src}: {key}: {msg}")


def _floats(src: Path, key: str, value: Any) -> dict[str, float]:
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise _err(src, key, f"expected a mapping of joint name to number, got {type(value).__name__}")
    out = {}
    for k, v in value.items():
        if isinstance(v, bool) or not isinstance(v, int | float):
            raise _err(src, f"{key}.{k}", f"expected a number, got {v!r}")
        out[str(k)] = float(v)
    return out


def load_robot_spec(path: str | Path) -> RobotSpec:
    """Read and validate one robot config YAML file."""
    import math

    import yaml

    src = Path(path).resolve()
    try:
        data = yaml.safe_load(src.read_text())
    except FileNotFoundError as exc:
        raise RobotError(f"robot config not found: {src}") from exc
    except yaml.YAMLError as exc:
        raise RobotError(f"robot config {src} is not valid YAML: {exc}") from exc
    if not isinstance(data, dict):
        raise RobotError(f"robot config {src}: expected a mapping at the top level, got {type(data).__name__}")
    unknown = set(data) - _ALLOWED_KEYS
    if unknown:
        k = sorted(unknown)[0]
        close = difflib.get_close_matches(k, sorted(_ALLOWED_KEYS), n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise _err(src, k, f"unknown key{hint}; allowed keys: {', '.join(sorted(_ALLOWED_KEYS))}")
    if "urdf" not in data or not isinstance(data["urdf"], str):
        raise _err(src, "urdf", "required: a URDF path or package:// URI")

    def rel(p: str | None) -> str | None:
        if p is None:
            return None
        if p.startswith("package://") or Path(p).is_absolute():
            return p
        return str((src.parent / p).resolve())

    chain = data.get("chain")
    if chain is not None:
        if not isinstance(chain, dict) or set(chain) != {"base", "tip"}:
            raise _err(src, "chain", "expected a mapping {base: <link>, tip: <link>}")
        chain = (str(chain["base"]), str(chain["tip"]))
    joints = data.get("joints")
    if joints is not None:
        if not isinstance(joints, list) or not all(isinstance(j, str) for j in joints) or not joints:
            raise _err(src, "joints", "expected a non-empty list of joint names")
        joints = tuple(joints)
    accel = _floats(src, "acceleration_limits", data.get("acceleration_limits"))
    for k, v in accel.items():
        if not math.isfinite(v) or v <= 0:
            raise _err(src, f"acceleration_limits.{k}", f"must be a positive number [rad/s^2], got {v}")
    vel = _floats(src, "velocity_limits", data.get("velocity_limits"))
    named = data.get("named_states") or {}
    if not isinstance(named, dict):
        raise _err(src, "named_states", "expected a mapping of state name to {joint: value}")
    named_states = {str(k): _floats(src, f"named_states.{k}", v) for k, v in named.items()}
    dis = data.get("disabled_collisions") or []
    if not isinstance(dis, list) or not all(isinstance(p, list) and len(p) == 2 for p in dis):
        raise _err(src, "disabled_collisions", "expected a list of [link_a, link_b] pairs")
    dacc = data.get("default_acceleration_limit")
    if dacc is not None and (not isinstance(dacc, int | float) or dacc <= 0):
        raise _err(src, "default_acceleration_limit", f"must be a positive number, got {dacc!r}")
    return RobotSpec(
        name=str(data.get("name", src.stem)),
        urdf=rel(data["urdf"]) or "",
        srdf=rel(data.get("srdf")),
        group=data.get("group"),
        chain=chain,
        joints=joints,
        tip=data.get("tip"),
        fixed_joints=_floats(src, "fixed_joints", data.get("fixed_joints")),
        acceleration_limits=accel,
        default_acceleration_limit=None if dacc is None else float(dacc),
        velocity_limits=vel,
        named_states=named_states,
        home=data.get("home"),
        disabled_collisions=tuple((str(a), str(b)) for a, b in dis),
        package_dirs=tuple(rel(p) or "" for p in data.get("package_dirs", []) or []),
        description=str(data.get("description", "")),
        source=str(src),
    )


@cache
def get_robot_spec(name: str) -> RobotSpec:
    """The registry entry for ``name`` (a registry name or a path to a robot config YAML)."""
    p = Path(name)
    if p.suffix in (".yaml", ".yml") and p.is_file():
        return load_robot_spec(p)
    return load_robot_spec(find_robot_file(name))
