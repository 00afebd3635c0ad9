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
    jerk_limits: {panda_joint1: 7500.0, ...}         # [rad/s^3] for --jerk; default 5000 (timing.jerk)
    named_states: {ready: {panda_joint1: 0.0, ...}}  # in addition to the SRDF's group states
    home: ready

Paths are ``package://`` URIs (example-robot-data is always resolvable), absolute paths, or
paths relative to the YAML file. Search order for ``<name>.yaml``: the folders listed in the
``MANIPPLAN_ROBOT_PATH`` environment variable (``:``-separated), then the bundled robots (the
repository's ``robots/``; installed wheels carry a copy as ``manipplan/_robots/``).
"""

from __future__ import annotations

import difflib
import os
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path
from typing import Any

from .errors import RobotError


def _bundled_robots() -> Path:
    """The registry's own robot folder: ``manipplan/_robots`` in an installed wheel (a build step
    copies the repository's ``robots/`` there, see setup.py), else the repository's ``robots/``
    (a source checkout or an editable install; the place to edit robot configs)."""
    here = Path(__file__).resolve().parent
    packaged = here / "_robots"
    return packaged if packaged.is_dir() else here.parent / "robots"


BUNDLED_ROBOTS = _bundled_robots()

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
    "jerk_limits",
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
    jerk_limits: dict[str, float] = field(default_factory=dict)  # [rad/s^3]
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
    if not isinstance(name, str) or not name.strip() or "\x00" in name:
        raise RobotError(
            f"expected a robot name (a registry name, a robot config YAML path or a URDF path), got {name!r}. "
            f"Known robots: {', '.join(available_robots()) or '(none)'}."
        )
    for d in robot_search_path():
        p = d / f"{name}.yaml"
        try:
            if p.is_file():
                return p
        except OSError:  # name too long for the file system: not a registry name
            break
    known = available_robots()
    close = difflib.get_close_matches(name, known, n=1)
    hint = f" Did you mean {close[0]!r}?" if close else ""
    raise RobotError(
        f"unknown robot {name!r}.{hint} Known robots: {', '.join(known) or '(none)'}. "
        "Give a registry name, a robot config YAML path, or a URDF path."
    )


def _err(src: Path, key: str, msg: str) -> RobotError:
    return RobotError(f"robot config {src}: {key}: {msg}")


def _show(v: Any) -> str:
    """``repr`` for messages: short, and safe for integers too long for ``str()``."""
    try:
        text = repr(v)
    except ValueError:
        return f"a {type(v).__name__} holding a huge integer"
    return text if len(text) <= 120 else text[:117] + "..."


def _number(src: Path, key: str, v: Any, *, positive: bool = False) -> float:
    """A finite number (``positive``: > 0), or a RobotError naming the key and the value."""
    import math

    want = "a positive number" if positive else "a finite number"
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise _err(src, key, f"expected {want}, got {type(v).__name__} {_show(v)}")
    try:
        x = float(v)
    except OverflowError:
        raise _err(src, key, f"expected {want}, got a number too large") from None
    if not math.isfinite(x) or (positive and x <= 0):
        raise _err(src, key, f"expected {want}, got {_show(v)}")
    return x


def _floats(src: Path, key: str, value: Any, *, positive: bool = False) -> dict[str, float]:
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise _err(src, key, f"expected a mapping of joint name to number, got {type(value).__name__}")
    out = {}
    for k, v in value.items():
        if not isinstance(k, str) or not k.strip():
            raise _err(src, f"{key}.{k}", f"expected a joint name (a string), got {_show(k)}")
        out[k] = _number(src, f"{key}.{k}", v, positive=positive)
    return out


def _string(src: Path, key: str, v: Any, *, required: bool = False) -> str | None:
    if v is None and not required:
        return None
    if not isinstance(v, str) or not v.strip():
        want = "a non-empty string"
        raise _err(src, key, f"expected {want}, got {type(v).__name__} {_show(v)}" if v is not None else
                   f"required: {want}")
    try:
        v.encode("utf-8")
    except UnicodeEncodeError:  # "\udc80" escapes: PyYAML's pure-Python loader lets them through
        raise _err(src, key, "expected text of valid Unicode characters (found a lone surrogate)") from None
    return v


def _read_config(src: Path) -> dict:
    """The YAML mapping of a robot config file, with only known keys and a ``urdf``."""
    import yaml

    try:
        data = yaml.safe_load(src.read_text(encoding="utf-8"))
    except FileNotFoundError as exc:
        raise RobotError(f"robot config not found: {src}") from exc
    except IsADirectoryError as exc:
        raise RobotError(f"robot config {src} is a directory, expected a YAML file") from exc
    except UnicodeDecodeError as exc:
        raise RobotError(f"robot config {src} is not a text (UTF-8) file: {exc}") from exc
    except OSError as exc:
        raise RobotError(f"cannot read robot config {src}: {exc}") from exc
    except yaml.YAMLError as exc:
        raise RobotError(f"robot config {src} is not valid YAML: {exc}") from exc
    except (ValueError, TypeError, RecursionError) as exc:  # PyYAML: a >4300-digit integer, a list as key
        raise RobotError(f"robot config {src} is not valid YAML: {str(exc)[:160]}") from exc
    if data is None:
        raise RobotError(f"robot config {src} is empty; expected a mapping with at least 'urdf'")
    if not isinstance(data, dict):
        raise RobotError(f"robot config {src}: expected a mapping at the top level, got {type(data).__name__}")
    unknown = {str(k) for k in data if k not in _ALLOWED_KEYS}
    if unknown:
        k = sorted(unknown)[0]
        close = difflib.get_close_matches(k, sorted(_ALLOWED_KEYS), n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise _err(src, k, f"unknown key{hint}; allowed keys: {', '.join(sorted(_ALLOWED_KEYS))}")
    if not isinstance(data.get("urdf"), str) or not data["urdf"].strip():
        raise _err(src, "urdf", "required: a URDF path or package:// URI"
                   + (f" (got {_show(data['urdf'])})" if data.get("urdf") is not None else ""))
    return data


def _group_choice(src: Path, data: dict) -> tuple[Any, tuple[str, ...] | None]:
    """The config's ``chain: {base, tip}`` and ``joints: [...]`` (the group may also be an SRDF
    ``group``)."""
    chain = data.get("chain")
    if chain is not None:
        if not isinstance(chain, dict) or set(chain) != {"base", "tip"}:
            raise _err(src, "chain", f"expected a mapping {{base: <link>, tip: <link>}}, got {_show(chain)}")
        chain = (_string(src, "chain.base", chain["base"], required=True),
                 _string(src, "chain.tip", chain["tip"], required=True))
    joints = data.get("joints")
    if joints is not None:
        if not isinstance(joints, list) or not joints or not all(isinstance(j, str) and j.strip() for j in joints):
            raise _err(src, "joints", f"expected a non-empty list of joint names, got {_show(joints)}")
        joints = tuple(joints)
    return chain, joints


def _named_states(src: Path, data: dict) -> dict[str, dict[str, float]]:
    """``named_states``: state name -> {joint: value}, none empty."""
    named = data.get("named_states") or {}
    if not isinstance(named, dict):
        raise _err(src, "named_states", "expected a mapping of state name to {joint: value}")
    for k in named:
        if not isinstance(k, str) or not k.strip():
            raise _err(src, f"named_states.{k}", f"expected a state name (a string), got {_show(k)}")
    named_states = {k: _floats(src, f"named_states.{k}", v) for k, v in named.items()}
    for k, v in named_states.items():
        if not v:
            raise _err(src, f"named_states.{k}", "expected a mapping {joint: value} with every group joint")
    return named_states


def _string_list(src: Path, data: dict, key: str, want: str, ok: Any) -> list:
    """A list-valued key (absent: empty) whose items all pass ``ok``."""
    value = data.get(key) or []
    if not isinstance(value, list) or not all(ok(p) for p in value):
        raise _err(src, key, f"expected {want}, got {_show(value)}")
    return value


def load_robot_spec(path: str | Path) -> RobotSpec:
    """Read and validate one robot config YAML file (every problem is a :class:`RobotError`
    naming the file, the key and the bad value)."""
    src = Path(path).resolve()
    data = _read_config(src)

    def rel(p: str | None) -> str | None:
        if p is None:
            return None
        if p.startswith("package://") or Path(p).is_absolute():
            return p
        return str((src.parent / p).resolve())

    name = data.get("name", src.stem)
    if isinstance(name, int | float) and not isinstance(name, bool):
        name = str(name)
    name = _string(src, "name", name, required=True)
    chain, joints = _group_choice(src, data)
    accel = _floats(src, "acceleration_limits", data.get("acceleration_limits"), positive=True)
    vel = _floats(src, "velocity_limits", data.get("velocity_limits"), positive=True)
    jerk = _floats(src, "jerk_limits", data.get("jerk_limits"), positive=True)
    named_states = _named_states(src, data)
    dis = _string_list(src, data, "disabled_collisions", "a list of [link_a, link_b] pairs",
                       lambda p: isinstance(p, list) and len(p) == 2
                       and all(isinstance(x, str) and x.strip() for x in p))
    dacc = data.get("default_acceleration_limit")
    if dacc is not None:
        dacc = _number(src, "default_acceleration_limit", dacc, positive=True)
    pkg = _string_list(src, data, "package_dirs", "a list of folder paths", lambda p: isinstance(p, str) and p.strip())
    desc = data.get("description", "")
    if desc is not None and not isinstance(desc, str):
        raise _err(src, "description", f"expected a string, got {type(desc).__name__} {_show(desc)}")
    return RobotSpec(
        name=name or src.stem,
        urdf=rel(data["urdf"]) or "",
        srdf=rel(_string(src, "srdf", data.get("srdf"))),
        group=_string(src, "group", data.get("group")),
        chain=chain,
        joints=joints,
        tip=_string(src, "tip", data.get("tip")),
        fixed_joints=_floats(src, "fixed_joints", data.get("fixed_joints")),
        acceleration_limits=accel,
        default_acceleration_limit=dacc,
        jerk_limits=jerk,
        velocity_limits=vel,
        named_states=named_states,
        home=_string(src, "home", data.get("home")),
        disabled_collisions=tuple((a, b) for a, b in dis),
        package_dirs=tuple(rel(p) or "" for p in pkg),
        description=desc or "",
        source=str(src),
    )


@cache
def get_robot_spec(name: str) -> RobotSpec:
    """The registry entry for ``name`` (a registry name or a path to a robot config YAML)."""
    p = Path(name)
    try:
        is_config = p.suffix in (".yaml", ".yml") and p.is_file()
    except (OSError, ValueError):  # NUL byte, name too long
        is_config = False
    if is_config:
        return load_robot_spec(p)
    return load_robot_spec(find_robot_file(name))
