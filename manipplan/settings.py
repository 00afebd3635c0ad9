"""How to plan: :class:`PlannerSettings` (one class, used by scene files, the API, the CLI and
bench) and its enums. Light (no numpy, no planning imports), so the scene schema can use it too.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field
from typing import Any

from .errors import PlanningError

SEED_MAX = 2**32 - 1  # seeds are 32-bit (OMPL adds 1; numpy takes any)
TIME_LIMIT_MAX = 1e6  # [s]; OMPL's timed termination condition overflows (stops at once) for huge values
ATTEMPTS_MAX = 1000  # planning attempts per call (MoveIt's num_planning_attempts)
# the planner's default motion-check step (``PlannerSettings.resolution`` None; see
# ``manipplan.planning.problem.default_resolution``): MoveIt's default longest_valid_segment_fraction
# (ompl_planning.yaml) of the group's maximum extent, at most DEFAULT_RESOLUTION_MAX [rad]
MOVEIT_SEGMENT_FRACTION = 0.005
DEFAULT_RESOLUTION_MAX = 0.08  # [rad] measured: 0.154 (a +-2 pi UR5's MoveIt step) needs more repairs than it saves
CONSTRAINED_RESOLUTION = 0.03  # [rad] the default step of constrained problems (the projection's delta is twice it)


class Backend(enum.StrEnum):
    """The built-in collision backends (names in ``manipplan.collision.BACKENDS``, the backend
    registry; a backend registered there at run time is accepted by name too)."""

    COAL = "coal"
    COAL_PLAIN = "coal-plain"
    FCL = "fcl"


class EdgeValidation(enum.StrEnum):
    """How the returned path's segments are checked with the planning backend."""

    DISCRETE = "discrete"  # states at validation_resolution
    CERTIFIED = "certified"  # whole segments proven free (collision.certified)


def _backend_name(value: Any, what: str) -> Backend | str:  # noqa: ANN401
    """``value`` checked against the collision backend registry (a Backend member when built in)."""
    from .collision import BACKENDS  # the registry is the one list of backends

    if not isinstance(value, str) or value not in BACKENDS:
        raise PlanningError(f"planner setting {what} must be a collision backend ({', '.join(BACKENDS)}), "
                            f"got {value!r}")
    return Backend(value) if value in Backend._value2member_map_ else value


def _enum_value(cls: type[enum.StrEnum], value: Any, what: str) -> Any:
    """``value`` (a member or its string) as a member of ``cls``, or a PlanningError naming ``what``."""
    if isinstance(value, cls):
        return value
    try:
        return cls(value) if isinstance(value, str) else None
    except ValueError:
        pass
    raise PlanningError(f"planner setting {what} must be one of {', '.join(m.value for m in cls)}, got {value!r}")


@dataclass(frozen=True, kw_only=True)
class PlannerSettings:
    """How to plan. ``resolution`` [rad] is the motion validator's largest joint-space step
    (Euclidean norm over the group) between checked states while planning (OMPL's motion
    validator); None (the default): MoveIt's default for the robot
    (:func:`manipplan.planning.problem.default_resolution`), set when the problem is built. The
    other dense checks of planning (the shortcutter's new segments, which are the returned
    path's; the grid, CHOMP and potential-field planners' checks) step ``dense_resolution`` (or
    ``resolution`` when finer). Returned paths are always re-checked (certified, or at
    ``validation_resolution``), and with ``validation_backend`` too when it differs from
    ``backend``."""

    name: str = "RRTConnect"
    time_limit: float = 1.0  # [s] planning only
    seed: int = 0
    params: dict[str, Any] = field(default_factory=dict)
    simplify: bool = True
    simplify_time_limit: float = 0.5  # [s] separate budget
    resolution: float | None = None  # [rad] planning (None: MoveIt's default step for the robot)
    dense_resolution: float = 0.03  # [rad] the shortcutter's new segments, the non-OMPL planners' checks
    validation_resolution: float = 0.01  # [rad]
    # the backend of a second, independent dense check of the returned path; the same name as
    # `backend` (the default) means none: the certified check is the guarantee, python-fcl ("fcl")
    # a second opinion on request (`--independent-check`), ~0.3 ms per state
    validation_backend: Backend | str = Backend.COAL  # a name in manipplan.collision.BACKENDS
    goal_ik_solutions: int = 8  # size of the goal set for pose goals
    backend: Backend | str = Backend.COAL  # a name in manipplan.collision.BACKENDS
    # [m] extra robot-world clearance the planner and simplifier keep (not required of the
    # returned path): paths that graze obstacles between checked states are avoided, so the
    # timed spline and finer re-checks stay valid. Dropped for a problem whose start or goal is
    # closer than this to an obstacle.
    planning_padding: float = 0.005
    # how the returned path's segments are checked with the planning backend: "discrete" (states
    # at validation_resolution) or "certified" (whole segments proven free, collision.certified);
    # the independent backend's dense check runs either way
    edge_validation: EdgeValidation = EdgeValidation.CERTIFIED  # measured: +~20 ms per path, refuses tunnelling the sampled check misses
    # planning attempts within time_limit, the shortest solution kept (MoveIt's
    # num_planning_attempts; OMPL planners, see manipplan.planning.attempts)
    attempts: int = 1

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name.strip():
            raise PlanningError(f"planner setting name must be a planner name (a string), got {self.name!r}")
        for k in ("time_limit", "simplify_time_limit", "resolution", "dense_resolution", "validation_resolution"):
            v = getattr(self, k)
            if v is None and k == "resolution":
                continue  # MoveIt's default step, set with the problem
            zero_ok = k == "simplify_time_limit"  # 0: no shortcutting time (as scene files allow)
            if not isinstance(v, int | float) or isinstance(v, bool) or not math.isfinite(v) or v < 0 \
                    or (v == 0 and not zero_ok):
                raise PlanningError(f"planner setting {k} must be a {'non-negative' if zero_ok else 'positive'} "
                                    f"number, got {v!r}")
        for k in ("time_limit", "simplify_time_limit"):
            if getattr(self, k) > TIME_LIMIT_MAX:
                raise PlanningError(
                    f"planner setting {k} must be at most {TIME_LIMIT_MAX:g} s, got {getattr(self, k)!r}"
                )
        if not isinstance(self.seed, int) or isinstance(self.seed, bool) or not 0 <= self.seed <= SEED_MAX:
            raise PlanningError(
                f"planner setting seed must be an integer in 0 .. {SEED_MAX} (2^32 - 1), got {self.seed!r}"
            )
        if not isinstance(self.params, dict) or not all(isinstance(k, str) for k in self.params):
            raise PlanningError(
                f"planner setting params must be a mapping {{name: value}} with string names, got {self.params!r}"
            )
        for k, v in self.params.items():
            if not isinstance(v, bool | int | float | str) or (isinstance(v, float) and not math.isfinite(v)):
                raise PlanningError(
                    f"planner parameter {k!r}: expected a finite number, a string or true/false, got {v!r}"
                )
        for k in ("validation_backend", "backend"):
            object.__setattr__(self, k, _backend_name(getattr(self, k), k))
        if not isinstance(self.planning_padding, int | float) or not math.isfinite(self.planning_padding) \
                or self.planning_padding < 0:
            raise PlanningError(f"planner setting planning_padding must be >= 0 [m], got {self.planning_padding!r}")
        if not isinstance(self.goal_ik_solutions, int) or self.goal_ik_solutions < 1:
            raise PlanningError("planner setting goal_ik_solutions must be a positive integer")
        if not isinstance(self.attempts, int) or isinstance(self.attempts, bool) or not 1 <= self.attempts <= ATTEMPTS_MAX:
            raise PlanningError(f"planner setting attempts must be an integer in 1 .. {ATTEMPTS_MAX}, got {self.attempts!r}")
        if not isinstance(self.simplify, bool):
            raise PlanningError(f"planner setting simplify must be true or false, got {self.simplify!r}")
        object.__setattr__(self, "edge_validation", _enum_value(EdgeValidation, self.edge_validation,
                                                                 "edge_validation"))
