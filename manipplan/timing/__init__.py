"""Time parameterization of joint-space paths: TOPP-RA retiming, validation, trapezoidal baseline.

Everything here takes plain arrays and callables, so it works for any robot:

* :func:`retime` fits a cubic spline through the waypoints (parameterized by cumulative
  joint-space arc length) and computes the time-optimal velocity profile along it with TOPP-RA
  under joint velocity and acceleration limits, and optionally joint torque limits given by an
  inverse-dynamics callable ``torque_fn(q, qd, qdd) -> tau`` (e.g. Pinocchio's RNEA). The result is
  checked at ``sample_rate_hz`` and repaired a bounded number of times if a limit is exceeded.
* :func:`retime_validated` additionally checks the *timed* trajectory against a collision callback
  (the spline leaves the straight-line polyline the planner checked) and densifies the path where
  it must hug the polyline.
* :func:`check_limits` measures a timed trajectory's peak velocity, acceleration and torque
  utilisation and its worst violation.
* :func:`trapezoidal` is the baseline: straight segments, synchronized trapezoidal velocity
  profiles, stop at every waypoint.

How the TOPP-RA problem is built (and why; figures measured here on seeded random 7-DOF paths
of 3-12 waypoints in [-2, 2]^n, vmax ~2 rad/s, amax 5-15 rad/s^2):

* The path parameter ``s`` is the cumulative Euclidean joint-space distance between knots [rad];
  consecutive duplicate waypoints are dropped.
* The polyline is resampled so consecutive knots are at most ``max_knot_spacing`` (1 rad) apart;
  the new knots lie on the straight segments. A not-a-knot cubic spline through the bare
  waypoints of such paths strays up to 3.9 rad from the polyline and is on average 3.5 % slower
  than stopping at every waypoint; through the resampled knots it stays within 0.10 rad and is
  1.6 % faster. Set ``max_knot_spacing=None`` for the bare spline.
* The path is cut into rest-to-rest pieces at corners sharper than ``stop_angle_deg`` (off by
  default). With ``trapezoidal_fallback``, a piece whose TOPP-RA time is longer than the
  trapezoidal baseline's on the same waypoints (a near-reversal is faster stopped than rounded)
  is also timed as straight rest-to-rest segments, with the same constraints (torque included),
  and the faster version is kept; without torque limits no result is then slower than
  stop-and-go beyond the grid error (< 0.4 % on 200 random paths; 8 % of them use it).
* The grid contains every knot (the spline's second derivative has kinks there), intervals
  distributed by length (``grid_step``), and its first and last intervals of each piece halved
  ``end_refinement`` times: the speed ramps up within them, and a coarse first interval caps the
  acceleration (3 % slower on a straight segment at grid_step 0.2).
* Besides toppra's ``JointVelocityConstraint`` and ``JointAccelerationConstraint`` (interpolation
  discretization), a supplementary linear constraint enforces the velocity limit at 7 and the
  acceleration limit at 2 interior points of every grid interval. TOPP-RA only constrains the grid
  points; between them, under the constant-path-acceleration parametrization
  (``parametrizer="ParametrizeConstAccel"``, which is what the output uses), ``sd**2`` is linear in
  ``s``, so the joint velocity and acceleration inside an interval are linear in the stage
  variables ``(u_i, x_i)`` and can be constrained exactly. Without this, 1 kHz samples exceed
  ``vmax`` by 1-3 % at practical grid sizes; with it, ~150 grid points keep them within 0.1 %.
* Validation at ``sample_rate_hz``; on a violation a piece is slowed down exactly by its excess
  (small excess: ``qd`` scales with 1/k, ``qdd`` with 1/k^2) or re-solved on a halved grid (and, for
  torque, with tightened effort limits); a piece where TOPP-RA all but stops (a coarse-grid
  artefact) is re-solved on a finer grid. At most ``max_limit_repairs`` repairs, then TimingError.
* The output trajectory is sampled with a vectorized implementation of toppra's
  ``ParametrizeConstAccel`` (toppra's own evaluates sample by sample in Python).

toppra and scipy are imported lazily (``import toppra`` takes ~0.8 s, it imports matplotlib).
"""

from manipplan.timing.limits import (
    LimitPeak,
    LimitReport,
    check_limits,
    peak_torque_utilisation,
)
from manipplan.timing.options import CollisionFreeFn, TimingOptions, TorqueFn
from manipplan.timing.topp import retime
from manipplan.timing.trajectory import TimedPath, Trajectory
from manipplan.timing.trapezoid import TrapezoidalProfile, compare_to_trapezoidal, trapezoidal
from manipplan.timing.validated import (
    collision_samples,
    max_deviation_from_polyline,
    polyline_deviation,
    retime_validated,
)

__all__ = [
    "TimingOptions",
    "Trajectory",
    "TrapezoidalProfile",
    "LimitPeak",
    "LimitReport",
    "retime",
    "retime_validated",
    "check_limits",
    "trapezoidal",
    "peak_torque_utilisation",
    "polyline_deviation",
    "max_deviation_from_polyline",
    "collision_samples",
    "compare_to_trapezoidal",
    "TimedPath",
    "TorqueFn",
    "CollisionFreeFn",
]

