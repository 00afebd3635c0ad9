"""Planner parameters typed by their registry defaults (CHOMP, RRTConnect+CHOMP, APF): unknown
names and bad values are :class:`~manipplan.errors.PlanningError`s naming the valid ones."""

from __future__ import annotations

import math
from typing import Any

from ..errors import PlanningError

# params allowed to be 0 (every other numeric parameter must be > 0)
_ZERO_OK = frozenset({"restarts", "random_walks", "k_orientation", "k_joint", "goal_fade"})
_AT_MOST_ONE = frozenset({"learning_rate"})


def resolve_params(planner: str, defaults: dict[str, Any], given: dict[str, Any]) -> dict[str, Any]:
    """``defaults`` overridden by ``given`` (values coerced to the default's type).

    Raises :class:`PlanningError` naming the valid parameters for an unknown name, and for a
    value of the wrong type or out of range.
    """
    unknown = sorted(k for k in given if k not in defaults)
    if unknown:
        raise PlanningError(
            f"planner {planner}: unknown parameter {unknown[0]!r}; parameters: {', '.join(sorted(defaults))}"
        )
    out = dict(defaults)
    for k, v in given.items():
        out[k] = _coerce(planner, k, v, defaults[k])
    return out


def _coerce(planner: str, key: str, value: Any, default: Any) -> Any:
    def bad(why: str) -> PlanningError:
        return PlanningError(f"planner {planner}: bad value {value!r} for parameter {key!r}: {why}")

    if isinstance(default, bool):
        if isinstance(value, bool):
            return value
        if isinstance(value, int | float) and value in (0, 1):
            return bool(value)
        if isinstance(value, str) and value.strip().lower() in ("true", "false", "0", "1"):
            return value.strip().lower() in ("true", "1")
        raise bad("expected true or false")
    if isinstance(value, bool):
        raise bad("expected a number")
    try:
        num = float(value)
    except (TypeError, ValueError):
        raise bad("expected a number") from None
    if not math.isfinite(num):
        raise bad("expected a finite number")
    if isinstance(default, int):
        if num != int(num):
            raise bad("expected an integer")
        num = int(num)
    if num < 0 or (num == 0 and key not in _ZERO_OK):
        raise bad("must be > 0" if key not in _ZERO_OK else "must be >= 0")
    if key in _AT_MOST_ONE and num > 1:
        raise bad("must be in (0, 1]")
    return num


def spec_defaults(name: str) -> dict[str, Any]:
    """The registered defaults of planner ``name`` (the registry is the one source of them)."""
    from .registry import get_planner_spec

    return dict(get_planner_spec(name).defaults)


def parse_param_items(items: list[str]) -> dict[str, str]:
    """Command-line ``--param NAME=VALUE`` items as ``{name: value}`` (values stay strings: each
    planner's ``check_params`` types them). Empty names or values and repeated names are errors."""
    out: dict[str, str] = {}
    for it in items:
        if "=" not in it:
            raise PlanningError(f"--param expects NAME=VALUE (e.g. range=0.5), got {it!r}")
        k, v = (x.strip() for x in it.split("=", 1))
        if not k:
            raise PlanningError(f"--param expects NAME=VALUE (e.g. range=0.5); the name is empty in {it!r}")
        if not v:
            raise PlanningError(f"--param {it}: the value is empty; expected NAME=VALUE (e.g. range=0.5)")
        if k in out:
            raise PlanningError(f"--param {k} given twice ({k}={out[k]} and {k}={v}); give it once")
        out[k] = v
    return out
