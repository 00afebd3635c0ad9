"""Key paths in error messages: ``obstacles[2].size``, the value shown, and a
:class:`~manipplan.errors.SceneError` naming the file, the key, what was expected and what was found
(shared by the scene.yaml schema, the MoveIt readers and the problem builders)."""

from __future__ import annotations

import difflib
import math
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from ..errors import SceneError
from .rotations import compose_poses, quat_multiply_xyzw, rpy_to_quat_xyzw  # noqa: F401 (public names)

# --------------------------------------------------------------------------------------------
# Error formatting (shared with moveit.py and the problem builder)
# --------------------------------------------------------------------------------------------


class _Missing:
    def __repr__(self) -> str:
        return "<missing>"


MISSING: Any = _Missing()


def format_key_path(loc: Iterable[str | int]) -> str:
    """``("obstacles", 2, "size")`` → ``"obstacles[2].size"`` (``~tags`` are internal, dropped)."""
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        elif isinstance(part, str) and part.startswith("~"):
            continue
        else:
            out += ("." if out else "") + str(part)
    return out or "(top level)"


def show_value(value: Any, limit: int = 80) -> str:
    """A short, readable rendering of a bad value for an error message."""
    if isinstance(value, int) and not isinstance(value, bool) and value.bit_length() > 200:
        return f"an integer of about {int(value.bit_length() * 0.30103)} digits"
    if isinstance(value, float):
        if math.isnan(value):
            text = ".nan"
        elif math.isinf(value):
            text = ".inf" if value > 0 else "-.inf"
        else:
            text = repr(value)
    elif isinstance(value, dict):
        text = (
            "a mapping {" + ", ".join(f"{k}: {show_value(v, 20)}" for k, v in value.items()) + "}"
        )
    elif isinstance(value, (list, tuple)):
        text = "[" + ", ".join(show_value(v, 20) for v in value) + "]"
    else:
        text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def key_path_error(
    source: str | Path | None,
    key: str | Iterable[str | int],
    message: str,
    got: Any = MISSING,
    *,
    expected: str | None = None,
) -> SceneError:
    """Build a :class:`SceneError` ``"<file>: <key.path>: <message> (got <value>); expected ..."``.

    ``key`` is a dotted path (``"obstacles[2].size"``) or a sequence of parts. Use it for errors
    found after parsing (unknown joint, out of limits) so they read like the parser's errors.
    """
    where = str(source) if source is not None else "<scene>"
    path = key if isinstance(key, str) else format_key_path(key)
    text = f"{where}: {path}: {message}"
    if got is not MISSING:
        text += f" (got {show_value(got)})"
    if expected:
        text += f"; expected {expected}"
    return SceneError(text)


def _suggest(word: str, choices: Iterable[str]) -> str:
    close = difflib.get_close_matches(str(word), list(choices), n=3, cutoff=0.6)
    if not close:
        return ""
    return "; did you mean " + " or ".join(repr(c) for c in close) + "?"
