"""Certified edge validation: prove a whole joint-space segment collision-free, no sampling gaps.

Fixed-resolution checking (``paths.validate_path``) only looks at configurations spaced
``resolution`` apart, so a thin obstacle can fall between two samples ("tunnelling"). This
package certifies the *continuous* straight segment q(s) = a + s·(b − a), s ∈ [0, 1]:

* **Clearance.** At a configuration, every checked pair (robot/attached body vs world obstacle,
  with the scene padding, and the checked self pairs) gets a lower bound on its distance: first
  from the covering spheres of the fast checker (a sphere's signed distance to the obstacle solid
  minus its radius, or sphere–sphere gaps; the spheres contain the meshes, so this never
  overestimates), and, where that is too small, coal's exact distance for that one pair. Each
  sphere also holds a point of its body, so distance plus radius bounds the true distance from
  above: it tells when an exact query can pay, and proves contact without one.
* **Motion bound.** Moving along the segment by Δs, no point p of a body moves (relative to the
  world, or relative to the other body of a self pair) farther than Σ_i |Δq_i| · r_i where r_i
  bounds p's distance from joint i's axis (prismatic joints: r_i = 1). Two bounds are used and
  the better one taken: a configuration-independent one (``r_max``, from the kinematic tree: the
  perpendicular offset of the next joint from the axis plus the link lengths down to the body,
  plus the body's extent) and a tighter one from the axis distances at the evaluated
  configuration, which grow at most linearly along the segment (a quadratic bound).
* **Search.** Breadth-first bisection: an interval [u, v] is evaluated at its midpoint m; each
  pair whose clearance e exceeds the motion bound over the half-width is certified on [u, v];
  the others keep only what they certified, ``[m − σ, m + σ]``, and the rest is split. A pair
  with clearance ≤ ``touch_tolerance`` (1e-4 m) at some configuration means collision or
  contact: the segment is refused with that configuration.

The result is conservative: ``True`` only if every configuration on the segment is at least
``touch_tolerance`` away from collision under the bounds above (which hold for continuous
motion). ``False`` means "in collision / touching" or "could not certify within the budget".

Modules: ``tables`` (checked pairs, motion-bound coefficients, ``r_max``), ``kernel`` (the
compiled sphere bounds, on the broadphase's sphere model and FK), ``distances`` (coal's exact and
convex-hull pair distances), ``search`` (the breadth-first bisection, one search for a batch of
curves: a segment, every segment of a path, every piece of a spline; the same search compiled,
one call per batch, in :mod:`manipplan.collision.native.certifier`, used when the library is
there), ``validator`` (the API).
"""

from .distances import _EXACT_TOL, _HULL_NEAR, CLEARANCE_EXACT_WITHIN
from .search import _max_abs_quadratic
from .validator import (
    MAX_CONFIGS,
    TOUCH_TOLERANCE,
    CertifiedChecker,
    CertifiedPathCheck,
    CertifiedValidator,
    certified_validator,
    make_certified_checker,
)

__all__ = ["CLEARANCE_EXACT_WITHIN", "MAX_CONFIGS", "TOUCH_TOLERANCE", "CertifiedChecker", "CertifiedPathCheck",
           "CertifiedValidator", "_EXACT_TOL", "_HULL_NEAR", "_max_abs_quadratic", "certified_validator",
           "make_certified_checker"]
