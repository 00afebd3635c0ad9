"""The planner registry: name → frozen :class:`PlannerSpec` (data, not code).

Every geometric planner the ``ompl`` wheel binds is here, with defaults for arms, plus
manipplan's own methods as they are added. Parameter names are OMPL's (``range``,
``goal_bias``, ``max_nearest_neighbors``, ...); see ``manipplan planners``.
"""

from __future__ import annotations

import difflib
from dataclasses import dataclass, field
from typing import Any

from ..errors import PlanningError


@dataclass(frozen=True)
class PlannerSpec:
    name: str
    family: str  # "ompl" or "manipplan"
    ompl_class: str = ""
    optimizing: bool = False  # asymptotically optimal: gets a path-length objective
    stop_at_first: bool = True  # optimizing planners stop at the first solution unless optimize_full_time
    defaults: dict[str, Any] = field(default_factory=dict)
    description: str = ""
    suits: str = ""  # why one would pick it (goes into the report)
    simplify: bool = True  # False: the method's path shape matters (e.g. LIN's straight line)


_ARM_RANGE = 1.0  # [rad] extension step for tree planners on 6-7 DOF arms (OMPL default: 0.2 x extent)

PLANNERS: dict[str, PlannerSpec] = {
    p.name: p
    for p in [
        PlannerSpec("RRTConnect", "ompl", "RRTConnect", defaults={"range": _ARM_RANGE},
                    description="bidirectional RRT", suits="fast single-query feasibility planner; MoveIt's default"),
        PlannerSpec("RRT", "ompl", "RRT", defaults={"range": _ARM_RANGE, "goal_bias": 0.05},
                    description="rapidly-exploring random tree", suits="simple single-tree baseline"),
        PlannerSpec("RRTstar", "ompl", "RRTstar", optimizing=True, defaults={"range": _ARM_RANGE},
                    description="asymptotically optimal RRT", suits="shorter paths when given more time"),
        PlannerSpec("InformedRRTstar", "ompl", "InformedRRTstar", optimizing=True, defaults={"range": _ARM_RANGE},
                    description="RRT* with informed sampling", suits="optimal paths, focuses samples after a first solution"),
        PlannerSpec("SORRTstar", "ompl", "SORRTstar", optimizing=True, defaults={"range": _ARM_RANGE},
                    description="sorted informed RRT*", suits="optimal paths with ordered informed sampling"),
        PlannerSpec("BITstar", "ompl", "BITstar", optimizing=True,
                    description="batch informed trees", suits="optimal planning; strong anytime behaviour"),
        PlannerSpec("AORRTC", "ompl", "AORRTC", optimizing=True, stop_at_first=False, defaults={"range": _ARM_RANGE},
                    description="asymptotically optimal RRT-Connect", suits="RRTConnect speed with optimality"),
        PlannerSpec("PRM", "ompl", "PRM", description="probabilistic roadmap",
                    suits="multi-query roadmap; runs until a path is found"),
        PlannerSpec("PRMstar", "ompl", "PRMstar", optimizing=True, stop_at_first=False,
                    description="asymptotically optimal PRM", suits="roadmap with optimal connection radius"),
        PlannerSpec("KPIECE1", "ompl", "KPIECE1", defaults={"range": _ARM_RANGE},
                    description="kinodynamic interior-exterior cell exploration", suits="exploration by projection cells"),
        PlannerSpec("BKPIECE1", "ompl", "BKPIECE1", defaults={"range": _ARM_RANGE},
                    description="bidirectional KPIECE", suits="MoveIt-style KPIECE variant for arms"),
        PlannerSpec("LBKPIECE1", "ompl", "LBKPIECE1", defaults={"range": _ARM_RANGE},
                    description="lazy bidirectional KPIECE", suits="lazy collision checking of KPIECE edges"),
        PlannerSpec("FMT", "ompl", "FMT", optimizing=True, stop_at_first=False,
                    description="fast marching tree", suits="batch optimal planner with a fixed sample count"),
        PlannerSpec("BFMT", "ompl", "BFMT", optimizing=True, stop_at_first=False,
                    description="bidirectional fast marching tree", suits="bidirectional batch optimal planner"),
        PlannerSpec("LIN", "manipplan", simplify=False,
                    defaults={"max_translation_step": 0.005, "max_rotation_step": 0.02, "max_joint_step": 0.1},
                    description="straight-line Cartesian motion of the tool (IK with continuity checks)",
                    suits="the tool must move on a straight line (approach, insertion)"),
    ]
}


def available_planners() -> list[str]:
    """Registered planner names that can run here (OMPL ones the wheel binds)."""
    try:
        from .ompl_bridge import bound_planners

        bound = set(bound_planners())
    except ImportError:  # pragma: no cover - no ompl
        bound = set()
    return [n for n, p in PLANNERS.items() if p.family != "ompl" or p.ompl_class in bound]


def get_planner_spec(name: str) -> PlannerSpec:
    if name in PLANNERS:
        return PLANNERS[name]
    lower = {k.lower(): k for k in PLANNERS}
    if name.lower() in lower:
        return PLANNERS[lower[name.lower()]]
    close = difflib.get_close_matches(name, list(PLANNERS), n=1)
    hint = f" Did you mean {close[0]!r}?" if close else ""
    raise PlanningError(f"unknown planner {name!r}.{hint} Available: {', '.join(PLANNERS)}")
