"""The planner registry: name → frozen :class:`PlannerSpec` (data, not code).

Every geometric planner the ``ompl`` wheel binds is here, with defaults for arms, plus
manipplan's own methods. Parameter names are OMPL's (``range``, ``goal_bias``,
``max_nearest_neighbors``, ...); see ``manipplan planners``. Each spec names its
implementation (``impl``, "module:class" of a :class:`~manipplan.planning.protocol.Planner`),
imported on first use; :func:`get_planner` returns the planner object. Add a planner with
:func:`register_planner` (or a new entry below plus a Planner class in
:mod:`manipplan.planning.planners`).
"""

from __future__ import annotations

import difflib
import enum
import importlib
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from ..errors import PlanningError

if TYPE_CHECKING:
    from .protocol import Planner


class PlannerFamily(enum.StrEnum):
    """Where a planner comes from (shown by ``manipplan planners``)."""

    OMPL = "ompl"
    MANIPPLAN = "manipplan"


_IMPLS = {
    "ompl": "manipplan.planning.planners:OmplPlanner",
    "LIN": "manipplan.planning.planners:LinPlanner",
    "CHOMP": "manipplan.planning.planners:ChompPlanner",
    "RRTConnect+CHOMP": "manipplan.planning.planners:RrtConnectChompPlanner",
    "APF": "manipplan.planning.planners:ApfPlanner",
    "GridAstar": "manipplan.planning.planners:GridPlanner",
    "GridDijkstra": "manipplan.planning.planners:GridPlanner",
}


@dataclass(frozen=True)
class PlannerSpec:
    name: str
    family: PlannerFamily  # the strings "ompl" / "manipplan" are accepted
    ompl_class: str = ""
    optimizing: bool = False  # asymptotically optimal: gets a path-length objective
    stop_at_first: bool = True  # optimizing planners stop at the first solution unless optimize_full_time
    defaults: dict[str, Any] = field(default_factory=dict)
    description: str = ""
    suits: str = ""  # why one would pick it (goes into the report)
    simplify: bool = True  # False: the method's path shape matters (e.g. LIN's straight line)
    impl: str = ""  # "module:class" of its Planner ("" = the family's / the name's default)

    def __post_init__(self) -> None:
        object.__setattr__(self, "family", PlannerFamily(self.family))
        if not self.impl:
            default = _IMPLS.get(self.name) or (_IMPLS["ompl"] if self.family is PlannerFamily.OMPL else "")
            object.__setattr__(self, "impl", default)


_ARM_RANGE = 0.6  # [rad] extension step for tree planners on 6-7 DOF arms (OMPL default: 0.2 x extent);
# 0.5-0.7 measured best on the MBM Panda sets (RRTConnect; 0.3 and 1.0-2.5 slower or less successful)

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
        PlannerSpec("CHOMP", "manipplan", simplify=False,
                    defaults={"iterations": 300, "learning_rate": 0.3, "obstacle_weight": 30.0, "epsilon": 0.06,
                              "waypoints": 40, "max_step": 0.1, "velocity_weighting": True, "restarts": 3},
                    description="CHOMP trajectory optimisation from the straight joint-space line (covariant "
                                "gradient descent on smoothness + sphere obstacle cost); not shortcut afterwards, "
                                "which would replace the optimised smooth curve by straight segments",
                    suits="smooth paths with clearance in mildly cluttered scenes; local: can end in collision"),
        PlannerSpec("RRTConnect+CHOMP", "manipplan", simplify=False,
                    defaults={"range": _ARM_RANGE, "shortcut": True, "iterations": 300, "learning_rate": 0.3,
                              "obstacle_weight": 30.0, "epsilon": 0.06, "waypoints": 40, "max_step": 0.1,
                              "velocity_weighting": True},
                    description="RRTConnect, shortcutting, then CHOMP smoothing of the path (kept only if it "
                                "stays valid); not shortcut afterwards, which would undo the smoothing",
                    suits="RRTConnect's robustness with a smooth, clearance-keeping result"),
        PlannerSpec("APF", "manipplan",
                    defaults={"step": 0.05, "rho0": 0.1, "eta": 1e-4, "k_position": 1.0, "k_orientation": 0.3,
                              "k_joint": 0.2, "goal_fade": 0.3, "max_iterations": 3000, "goal_tolerance": 0.02,
                              "stall_iterations": 60, "stall_tolerance": 0.02, "random_walks": 0,
                              "walk_steps": 30},
                    description="artificial potential field: attractive on the tool pose (and joints), Khatib "
                                "repulsion on sphere control points along the links, via Jacobian transposes; "
                                "reports local minima",
                    suits="reactive, simple scenes; fails (and says where) in local minima"),
        PlannerSpec("GridAstar", "manipplan",
                    defaults={"cells_per_joint": "auto", "joints": "all", "max_dof": 3},
                    description="A* on a C-space grid of 2-3 joints (8/26-connected, wraps continuous joints)",
                    suits="optimal at the grid resolution and complete for 2-3 joints (planar arms, joint slices); "
                          "cells_per_joint auto = 128 (2 joints) / 48 (3)"),
        PlannerSpec("GridDijkstra", "manipplan",
                    defaults={"cells_per_joint": "auto", "joints": "all", "max_dof": 3},
                    description="Dijkstra on a C-space grid of 2-3 joints (A* without the heuristic)",
                    suits="baseline for GridAstar: same path cost, expands every cell cheaper than the goal"),
    ]
}


_PLANNER_OBJECTS: dict[str, Planner] = {}


def register_planner(spec: PlannerSpec, planner: Planner | None = None) -> None:
    """Add (or replace) a planner: its spec, and its implementation (default: ``spec.impl``).
    It is then reached like any other (``solve``, the CLI, bench). ``spec.name`` must be new or
    replace an entry registered the same way."""
    if not isinstance(spec, PlannerSpec):
        raise PlanningError(f"register_planner: expected a PlannerSpec, got {spec!r}")
    if planner is None and not spec.impl:
        raise PlanningError(f"register_planner: planner {spec.name!r} needs an implementation (impl or planner)")
    PLANNERS[spec.name] = spec
    _PLANNER_OBJECTS.pop(spec.name, None)
    if planner is not None:
        _PLANNER_OBJECTS[spec.name] = planner


def unregister_planner(name: str) -> None:
    """Remove a planner added with :func:`register_planner`."""
    PLANNERS.pop(name, None)
    _PLANNER_OBJECTS.pop(name, None)


def get_planner(name: str) -> Planner:
    """The :class:`~manipplan.planning.protocol.Planner` registered as ``name`` (case-insensitive,
    with a did-you-mean hint on a typo)."""
    spec = get_planner_spec(name)
    obj = _PLANNER_OBJECTS.get(spec.name)
    if obj is None:
        if not spec.impl:
            raise PlanningError(f"planner {spec.name!r} is registered but has no implementation")
        module, _, cls = spec.impl.partition(":")
        obj = getattr(importlib.import_module(module), cls)(spec)
        _PLANNER_OBJECTS[spec.name] = obj
    return obj


def available_planners() -> list[str]:
    """Registered planner names that can run here (OMPL ones the wheel binds)."""
    out = []
    for n in list(PLANNERS):
        try:
            if get_planner(n).available():
                out.append(n)
        except ImportError:  # pragma: no cover - an optional dependency missing
            continue
    return out


def get_planner_spec(name: str) -> PlannerSpec:
    if name in PLANNERS:
        return PLANNERS[name]
    lower = {k.lower(): k for k in PLANNERS}
    if name.lower() in lower:
        return PLANNERS[lower[name.lower()]]
    close = difflib.get_close_matches(name, list(PLANNERS), n=1)
    hint = f" Did you mean {close[0]!r}?" if close else ""
    raise PlanningError(f"unknown planner {name!r}.{hint} Available: {', '.join(PLANNERS)}")
