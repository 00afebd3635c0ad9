"""Field validators and annotated types of the scene.yaml schema (each raises a
``PydanticCustomError`` whose ctx ``key`` extends the key path, ``got`` overrides the reported value
and ``no_got`` suppresses it)."""

from __future__ import annotations

import math
import re
from typing import Annotated, Any, Union

from pydantic import (
    AfterValidator,
    BeforeValidator,
)
from pydantic_core import PydanticCustomError

from ..settings import SEED_MAX, TIME_LIMIT_MAX
from .keypath import (  # noqa: F401
    MISSING,
    _Missing,
    _suggest,
    format_key_path,
    key_path_error,
    show_value,
)
from .rotations import compose_poses, quat_multiply_xyzw, rpy_to_quat_xyzw  # noqa: F401 (public names)

# --------------------------------------------------------------------------------------------
# Field validators (raise PydanticCustomError; ctx "key" extends the key path, "got" overrides
# the reported value, "no_got" suppresses it)
# --------------------------------------------------------------------------------------------

_FLOAT_RE = re.compile(r"[-+]?(\d+(\.\d*)?|\.\d+)([eE][-+]?\d+)?")


def _err(kind: str, message: str, **ctx: Any) -> PydanticCustomError:
    return PydanticCustomError(kind, message, ctx or None)


def _number(v: Any, what: str = "a number") -> float:
    """A finite real number. Numeric strings are accepted because PyYAML reads ``1e-3`` as text."""
    if isinstance(v, bool) or not isinstance(v, (int, float, str)):
        raise _err("number", f"expected {what}")
    if isinstance(v, str):
        if not _FLOAT_RE.fullmatch(v.strip()):
            raise _err("number", f"expected {what}")
        v = float(v)
    try:
        x = float(v)
    except OverflowError:  # an integer beyond the float range (e.g. 10**400)
        raise _err("finite", "expected a finite number; this integer is too large") from None
    if not math.isfinite(x):
        raise _err("finite", "expected a finite number, not NaN or infinity")
    return x


def _positive(v: Any) -> float:
    x = _number(v, "a positive number")
    if x <= 0:
        raise _err("positive", "expected a number > 0")
    return x


def _non_negative(v: Any) -> float:
    x = _number(v, "a number >= 0")
    if x < 0:
        raise _err("non_negative", "expected a number >= 0")
    return x


def _scaling(v: Any) -> float:
    x = _number(v, "a scaling factor in (0, 1]")
    if not 0 < x <= 1:
        raise _err("scaling", "expected a scaling factor in (0, 1]")
    return x


def _jerk(v: Any) -> float | None:
    """``limits.jerk``: true (the robot's jerk limits), false/absent (none) or a scaling in (0, 1]."""
    if v is None or v is False:
        return None
    if v is True:
        return 1.0
    try:
        return _scaling(v)
    except PydanticCustomError:
        raise _err("jerk", "expected true, false or a jerk-limit scaling factor in (0, 1]") from None


def _integer(v: Any) -> int:
    if isinstance(v, bool) or not isinstance(v, int):
        raise _err("integer", "expected an integer")
    return v


def _seed(v: Any) -> int:
    x = _integer(v)
    if not 0 <= x <= SEED_MAX:
        raise _err("seed", f"expected a seed in 0 .. {SEED_MAX} (2^32 - 1)")
    return x


def _time_limit(v: Any) -> float:
    x = _positive(v)
    if x > TIME_LIMIT_MAX:
        raise _err("time_limit", f"expected a time limit in (0, {TIME_LIMIT_MAX:g}] seconds")
    return x


def _simplify_limit(v: Any) -> float:
    x = _non_negative(v)
    if x > TIME_LIMIT_MAX:
        raise _err("time_limit", f"expected a time limit in [0, {TIME_LIMIT_MAX:g}] seconds")
    return x


def _boolean(v: Any) -> bool:
    if not isinstance(v, bool):
        raise _err("boolean", "expected true or false")
    return v


def _name(v: Any) -> str:
    if not isinstance(v, str) or not v.strip():
        raise _err("name", "expected a non-empty string (quote it if it looks like a number)")
    try:
        v.encode("utf-8")
    except UnicodeEncodeError:  # lone surrogates: could not be printed or written to JSON
        raise _err("name", "expected a string of valid Unicode characters") from None
    return v


def _vector(n: int, what: str, *, positive: bool = False):
    def check(v: Any) -> tuple[float, ...]:
        if not isinstance(v, (list, tuple)) or len(v) != n:
            raise _err("vector", f"expected {what}")
        out = []
        for i, x in enumerate(v):
            if isinstance(x, bool) or not isinstance(x, (int, float, str)):
                raise _err("vector", f"expected {what}; element {i} is not a number")
            try:
                y = _number(x)
            except PydanticCustomError:
                raise _err(
                    "vector", f"expected {what}; element {i} is not a finite number"
                ) from None
            if positive and y <= 0:
                raise _err("vector", f"expected {what}; element {i} must be > 0")
            out.append(y)
        return tuple(out)

    return check


def _quaternion(v: Any) -> tuple[float, ...]:
    q = _vector(4, "a quaternion [x, y, z, w] of 4 finite numbers")(v)
    if math.hypot(*q) < 1e-9:
        raise _err("quaternion", "quaternion [x, y, z, w] has zero norm; identity is [0, 0, 0, 1]")
    return q


def _scale(v: Any) -> tuple[float, ...]:
    if isinstance(v, (int, float, str)) and not isinstance(v, bool):
        s = _positive(v)
        return (s, s, s)
    return _vector(3, "a mesh scale: one number > 0 or [sx, sy, sz] > 0", positive=True)(v)


def _nonempty(v: Any) -> Any:
    if len(v) == 0:
        raise _err("empty", "expected at least one joint value")
    return v


def _pair(v: Any) -> tuple[str, str]:
    if (
        not isinstance(v, (list, tuple))
        or len(v) != 2
        or not all(isinstance(x, str) and x.strip() for x in v)
    ):
        raise _err("pair", "expected a pair [name, name] of two object or link names")
    if v[0] == v[1]:
        raise _err("pair", "expected two different names")
    return (v[0], v[1])


def _param(v: Any) -> bool | int | float | str:
    if isinstance(v, (bool, int, str)):
        return v
    if isinstance(v, float):
        return _number(v)
    raise _err("param", "expected a planner parameter value: a number, string or true/false")


Num = Annotated[float, BeforeValidator(_number)]
PosNum = Annotated[float, BeforeValidator(_positive)]
NonNegNum = Annotated[float, BeforeValidator(_non_negative)]
Scaling = Annotated[float, BeforeValidator(_scaling)]
Int = Annotated[int, BeforeValidator(_integer)]
Seed = Annotated[int, BeforeValidator(_seed)]
TimeLimit = Annotated[float, BeforeValidator(_time_limit)]
SimplifyLimit = Annotated[float, BeforeValidator(_simplify_limit)]
Bool = Annotated[bool, BeforeValidator(_boolean)]
Name = Annotated[str, BeforeValidator(_name)]
Position = Annotated[
    tuple[float, float, float], BeforeValidator(_vector(3, "a position [x, y, z] in metres"))
]
RPY = Annotated[
    tuple[float, float, float],
    BeforeValidator(_vector(3, "angles [roll, pitch, yaw] in radians")),
]
Quat = Annotated[tuple[float, float, float, float], BeforeValidator(_quaternion)]
Size = Annotated[
    tuple[float, float, float],
    BeforeValidator(_vector(3, "3 full extents [x, y, z] in metres, each > 0", positive=True)),
]
Scale = Annotated[tuple[float, float, float], BeforeValidator(_scale)]
Pair = Annotated[tuple[str, str], BeforeValidator(_pair)]
Param = Annotated[Union[bool, int, float, str], BeforeValidator(_param)]  # noqa: UP007
JointMap = Annotated[dict[Name, Num], AfterValidator(_nonempty)]
JointList = Annotated[list[Num], AfterValidator(_nonempty)]
