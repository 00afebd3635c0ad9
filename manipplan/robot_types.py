"""Plain types of :mod:`manipplan.robot`: one group joint, a robot state sorted by MoveIt's
semantics, and the "did you mean" helper of its error messages."""

from __future__ import annotations

import difflib
from dataclasses import dataclass, field


def _choices(name: str, valid: list[str]) -> str:
    close = difflib.get_close_matches(str(name), valid, n=1)
    hint = f" Did you mean {close[0]!r}?" if close else ""
    shown = ", ".join(valid[:40]) + (" ..." if len(valid) > 40 else "")
    return f"{hint} Valid: {shown}"



@dataclass(frozen=True)
class JointValues:
    """Joint values of a robot state (a MoveIt ``joint_state``, a scene's ``start``), sorted by
    what each joint is for this robot and group (see :meth:`Robot.classify_joint_values`)."""

    group: dict[str, float] = field(default_factory=dict)  # planned
    held: dict[str, float] = field(default_factory=dict)  # movable, not in the group: held there
    fixed: dict[str, float] = field(default_factory=dict)  # URDF fixed joints: ignored
    mimic: dict[str, float] = field(default_factory=dict)  # follow their leader: ignored
    warnings: tuple[str, ...] = ()


@dataclass(frozen=True)
class JointInfo:
    """One group joint."""

    name: str
    kind: str  # "revolute" | "continuous" | "prismatic"
    lower: float  # [rad or m]; continuous joints: -pi
    upper: float  # [rad or m]; continuous joints: +pi
    velocity: float  # [rad/s or m/s]
    acceleration: float  # [rad/s^2 or m/s^2]
    effort: float  # [N m or N]
    idx_q: int  # index into Pinocchio's q
    idx_v: int  # index into Pinocchio's v

    @property
    def continuous(self) -> bool:
        return self.kind == "continuous"
