"""Options of the retimers and the callable types they take."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from manipplan.errors import TimingError

TorqueFn = Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]
CollisionFreeFn = Callable[[np.ndarray], np.ndarray]


@dataclass(frozen=True, kw_only=True)
class TimingOptions:
    """Options of :func:`retime` / :func:`retime_validated` (validated on construction)."""

    velocity_scaling: float = 1.0  # fraction of vmax used, in (0, 1]
    acceleration_scaling: float = 1.0  # fraction of amax used, in (0, 1]
    use_torque: bool = False  # add a joint-torque constraint (needs torque_fn and effort_max)
    # [rad] resample the polyline so knots are at most this far apart; None = bare waypoints
    max_knot_spacing: float | None = 1.0
    stop_angle_deg: float | None = None  # [deg] come to rest at corners turning more than this
    # a rest-to-rest piece slower than stop-and-go on its waypoints stops at all of them
    trapezoidal_fallback: bool = True
    grid_points: int | None = None  # TOPP-RA grid size; None = auto from path length
    grid_step: float = 0.2  # [rad of path arc length] target grid spacing when grid_points is None
    min_intervals_per_segment: int = 2  # grid intervals between two consecutive waypoints, at least
    end_refinement: int = 4  # times the end intervals of each rest-to-rest piece are halved
    sample_rate_hz: float = 1000.0  # [Hz] rate of the validation samples
    velocity_tolerance: float = 1e-3  # accept |qd| <= vmax * (1 + tol)
    acceleration_tolerance: float = 1e-2  # accept |qdd| <= amax * (1 + tol)
    torque_tolerance: float = 1e-2  # accept |tau| <= effort_max * (1 + tol)
    position_tolerance: float = 1e-9  # [rad] accepted excursion beyond position limits
    max_limit_repairs: int = 4  # re-solves / rescalings after a limit violation
    max_path_repairs: int = 8  # densification passes in retime_validated
    collision_step: float = 0.005  # [rad] max joint-space motion between collision samples
    duplicate_tolerance: float = 1e-9  # [rad] consecutive waypoints closer than this are merged

    def __post_init__(self) -> None:
        for name in ("velocity_scaling", "acceleration_scaling"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and 0.0 < value <= 1.0):
                raise TimingError(f"TimingOptions.{name} must be in (0, 1], got {value!r}")
        if self.grid_points is not None and (
            not isinstance(self.grid_points, int | np.integer) or self.grid_points < 2
        ):
            raise TimingError(
                f"TimingOptions.grid_points must be an int >= 2 or None (auto), got {self.grid_points!r}"
            )
        for name, top in (("max_knot_spacing", math.inf), ("stop_angle_deg", 180.0)):
            value = getattr(self, name)
            if value is not None and not (
                isinstance(value, int | float) and math.isfinite(value) and 0 < value <= top
            ):
                raise TimingError(
                    f"TimingOptions.{name} must be None or in (0, {top}], got {value!r}"
                )
        positive = ("grid_step", "sample_rate_hz", "collision_step")
        for name in positive:
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise TimingError(
                    f"TimingOptions.{name} must be a finite number > 0, got {value!r}"
                )
        non_negative = (
            "velocity_tolerance",
            "acceleration_tolerance",
            "torque_tolerance",
            "position_tolerance",
            "duplicate_tolerance",
        )
        for name in non_negative:
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0):
                raise TimingError(
                    f"TimingOptions.{name} must be a finite number >= 0, got {value!r}"
                )
        for name in (
            "max_limit_repairs",
            "max_path_repairs",
            "min_intervals_per_segment",
            "end_refinement",
        ):
            value = getattr(self, name)
            if not isinstance(value, int | np.integer) or value < 0:
                raise TimingError(f"TimingOptions.{name} must be an int >= 0, got {value!r}")
        if self.min_intervals_per_segment < 1:
            raise TimingError("TimingOptions.min_intervals_per_segment must be >= 1")
        for name in ("use_torque", "trapezoidal_fallback"):
            if not isinstance(getattr(self, name), bool):
                raise TimingError(
                    f"TimingOptions.{name} must be a bool, got {getattr(self, name)!r}"
                )
