"""Old name of :mod:`manipplan.collision.broadphase` (the sphere broadphase in front of coal).

Kept so that ``from manipplan.collision.fast import FastCoalChecker`` keeps working; new code
imports :mod:`manipplan.collision.broadphase` (``SphereBroadphaseChecker``).
"""

from __future__ import annotations

from .broadphase import (  # noqa: F401 - re-exported
    _BALL_CACHE,
    _BALL_SPACING,
    _MAX_BALLS,
    FastCoalChecker,
    SphereBroadphaseChecker,
    SphereModel,
    _coal_mesh,
    _enclosing_ball,
    _segment_order,
    _warm_up,
    cover_triangles,
    kinematic_arrays,
)
