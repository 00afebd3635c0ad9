"""The collision-checker protocol and the backend-independent part: which pairs to check.

Bodies are the robot's collision geometries (one or more per link), attached objects, and the
world obstacles. A *pair* is checked unless it is allowed:

* two robot geometries on the same link, on links joined in the URDF (parent–child, MoveIt's
  "Adjacent"), on links that never move relative to each other under the planning group
  (both below the same group joint, or both fixed to the world), or disabled by the SRDF /
  robot config / the scene's allowed collisions;
* an attached object and its link, its ``touch_links``, or links rigid with its link;
* a robot link (or attached object) and a world obstacle the scene allows to touch it.

World obstacles are never checked against each other.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

import numpy as np

from ..errors import SceneError

if TYPE_CHECKING:
    from ..robot import Robot
    from ..scene.model import Scene

BodyKind = Literal["robot", "attached", "world"]


@dataclass(frozen=True)
class Body:
    """One collision body. ``link`` is the robot link it moves with (None for world bodies)."""

    name: str  # geometry / object name
    kind: BodyKind
    link: str | None
    owner: str  # the name used for allowed-collision lookups: link name or object name
    joint: int  # Pinocchio joint it moves with (0 = world)
    moving_joint: int  # the nearest group joint above it (0 = never moves)


@dataclass(frozen=True)
class Contact:
    """A colliding pair, with the evidence an error message needs."""

    a: str  # owner name (link or object)
    b: str
    depth: float  # [m] penetration depth (>= 0; padding counts as penetration)
    geometry_a: str = ""
    geometry_b: str = ""

    def __str__(self) -> str:
        return f"{self.a} vs {self.b} (depth {self.depth * 1000:.1f} mm)"


def moving_ancestor(robot: Robot, joint: int) -> int:
    group = {robot.model.getJointId(n) for n in robot.joint_names}
    j = joint
    while j > 0 and j not in group:
        j = robot.model.parents[j]
    return j


def _urdf_adjacent_links(robot: Robot) -> set[frozenset[str]]:
    """Pairs of links joined directly by a URDF joint (through any joint type)."""
    import pinocchio as pin

    frames = robot.model.frames
    out: set[frozenset[str]] = set()
    for f in frames:
        if f.type != pin.FrameType.BODY:
            continue
        p = f.parentFrame
        seen = 0
        while p < len(frames) and frames[p].type != pin.FrameType.BODY and seen < 64:
            if p == frames[p].parentFrame:
                break
            p = frames[p].parentFrame
            seen += 1
        if p < len(frames) and frames[p].type == pin.FrameType.BODY and frames[p].name != f.name:
            out.add(frozenset((f.name, frames[p].name)))
    return out


def robot_bodies(robot: Robot) -> list[Body]:
    out = []
    for go in robot.collision_model.geometryObjects:
        link = robot.model.frames[go.parentFrame].name
        out.append(Body(go.name, "robot", link, link, int(go.parentJoint), moving_ancestor(robot, int(go.parentJoint))))
    return out


def scene_bodies(robot: Robot, scene: Scene) -> list[Body]:
    """Attached objects then world obstacles, with link names checked against the robot."""
    out = []
    links = set(robot.link_names)
    for a in scene.attached:
        if a.link not in links:
            import difflib

            close = difflib.get_close_matches(a.link, sorted(links), n=1)
            hint = f" Did you mean {close[0]!r}?" if close else ""
            raise SceneError(
                f"attached object {a.name!r}: robot {robot.name!r} has no link {a.link!r}.{hint} "
                f"Links: {', '.join(sorted(links))}"
            )
        for t in a.touch_links:
            if t not in links:
                raise SceneError(f"attached object {a.name!r}: touch_links names unknown link {t!r}")
        fid = robot.frame_id(a.link)
        j = int(robot.model.frames[fid].parentJoint)
        out.append(Body(a.name, "attached", a.link, a.name, j, moving_ancestor(robot, j)))
    for o in scene.obstacles:
        out.append(Body(o.name, "world", None, o.name, 0, 0))
    return out


def select_pairs(robot: Robot, scene: Scene, bodies: list[Body]) -> tuple[list[tuple[int, int]], list[tuple[int, int]]]:
    """(self_pairs, world_pairs) as index pairs into ``bodies``.

    ``world_pairs`` are robot/attached vs world obstacle (the ones padding applies to and that
    clearance is measured on); ``self_pairs`` are robot/attached vs robot/attached.
    """
    adjacent = _urdf_adjacent_links(robot)
    disabled = robot.disabled_pairs | scene.allowed_pairs
    touch = {a.name: {a.link, *a.touch_links} for a in scene.attached}
    self_pairs, world_pairs = [], []
    n = len(bodies)
    for i in range(n):
        bi = bodies[i]
        for j in range(i + 1, n):
            bj = bodies[j]
            if bi.kind == "world" and bj.kind == "world":
                continue
            key = frozenset((bi.owner, bj.owner))
            if key in disabled:
                continue
            if bi.kind == "world" or bj.kind == "world":
                world_pairs.append((i, j))
                continue
            # robot/attached vs robot/attached
            if bi.moving_joint == bj.moving_joint:
                continue  # rigidly connected: the relative pose never changes
            if bi.kind == "robot" and bj.kind == "robot":
                if bi.link == bj.link or key in adjacent:
                    continue
            else:
                att, other = (bi, bj) if bi.kind == "attached" else (bj, bi)
                if other.kind == "robot" and other.link in touch.get(att.name, set()):
                    continue
            self_pairs.append((i, j))
    return self_pairs, world_pairs


@dataclass(frozen=True)
class Capabilities:
    """What a checker does natively (beyond the base class's generic defaults).

    ``segment``: ``segment_valid`` walks a whole straight segment in one call (compiled or
    certified) instead of the base class's state-by-state walk; ``batch``: ``is_valid_batch`` checks
    many states in one call; ``distance``: ``min_distance`` / ``closest`` give clearances;
    ``contacts``: ``contacts`` / ``explain`` name the colliding pairs; ``exact``: answers are the
    exact geometry's (not a model of it)."""

    segment: bool = False
    batch: bool = False
    distance: bool = False
    contacts: bool = False
    exact: bool = True


class CheckerProtocol(ABC):
    """The queries every checker answers. ``q`` is always a group configuration (dof,).

    Subclasses implement :meth:`is_valid` and declare :attr:`capabilities`; the base class gives
    generic defaults for the batch and segment checks (one :meth:`is_valid` per state, the segment
    walked coarse to fine) and refuses distance and contact queries a backend does not declare."""

    backend: str = "?"
    capabilities: Capabilities = Capabilities()
    n_checks: int = 0

    @abstractmethod
    def is_valid(self, q: np.ndarray) -> bool:
        """True iff ``q`` is collision-free (self and world, with padding). Joint limits not checked."""

    def is_valid_batch(self, Q: np.ndarray) -> np.ndarray:
        """Validity of each row of ``Q`` (M, dof)."""
        Q = np.atleast_2d(np.asarray(Q, dtype=float))
        return np.fromiter((self.is_valid(q) for q in Q), dtype=bool, count=len(Q))

    def segment_valid(self, a: np.ndarray, b: np.ndarray, resolution: float) -> bool:
        """Every state on the straight segment a→b at ``resolution`` [rad] (Euclidean joint-space
        step; both ends included) is valid. Default: states walked coarse to fine (bisection
        order), the end b, then a; the first invalid one stops the walk."""
        import math

        from ..paths import segment_order

        a = np.asarray(a, dtype=float)
        d = self._segment_delta(a, np.asarray(b, dtype=float))
        n = max(1, math.ceil(float(np.linalg.norm(d)) / resolution))
        for i in segment_order(n):
            if not self.is_valid(self._segment_point(a, d, i / n)):
                return False
        return True

    def _segment_delta(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        return b - a

    def _segment_point(self, a: np.ndarray, d: np.ndarray, s: float) -> np.ndarray:
        return a + s * d

    def contacts(self, q: np.ndarray) -> list[Contact]:
        """Every colliding pair at ``q``, deepest first."""
        raise NotImplementedError(f"the {self.backend} checker does not name contacts (capabilities.contacts)")

    def min_distance(self, q: np.ndarray, *, include_self: bool = False) -> float:
        """Clearance [m]: smallest distance between the robot (and attached objects) and the
        world (and between robot bodies if ``include_self``); <= 0 when in collision."""
        raise NotImplementedError(f"the {self.backend} checker gives no distances (capabilities.distance)")

    def explain(self, q: np.ndarray, limit: int = 3) -> str:
        """``"panda_link5 vs obstacle 'Shelf2' (depth 3.1 mm)"``-style evidence, or ``""``."""
        if not self.capabilities.contacts:
            return "" if self.is_valid(q) else f"in collision ({self.backend} checker)"
        cs = self.contacts(q)
        if not cs:
            return ""
        world = self._world_owners()

        def name(s: str) -> str:
            return f"obstacle {s!r}" if s in world else s

        parts = [f"{name(c.a)} vs {name(c.b)} (depth {c.depth * 1000:.1f} mm)" for c in cs[:limit]]
        more = f" and {len(cs) - limit} more" if len(cs) > limit else ""
        return "; ".join(parts) + more

    def _world_owners(self) -> set[str]:
        return set()


class CollisionChecker(CheckerProtocol):
    """A robot in a scene: bodies, checked pairs, and the queries of :class:`CheckerProtocol`."""

    backend: str = "?"
    capabilities = Capabilities(distance=True, contacts=True)

    def __init__(self, robot: Robot, scene: Scene) -> None:
        self.robot = robot
        self.scene = scene
        self.bodies: list[Body] = robot_bodies(robot) + scene_bodies(robot, scene)
        self.self_pairs, self.world_pairs = select_pairs(robot, scene, self.bodies)
        self.n_checks = 0  # number of configurations checked (is_valid / batch entries)

    # --- the queries (see CheckerProtocol) ----------------------------------------------
    @abstractmethod
    def contacts(self, q: np.ndarray) -> list[Contact]:
        """Every colliding pair at ``q``, deepest first."""

    @abstractmethod
    def min_distance(self, q: np.ndarray, *, include_self: bool = False) -> float:
        """Clearance [m]: smallest distance between the robot (and attached objects) and the
        world (and between robot bodies if ``include_self``); <= 0 when in collision."""

    def _segment_delta(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        return self.robot.distance(a, b)  # the short way round continuous joints

    def _segment_point(self, a: np.ndarray, d: np.ndarray, s: float) -> np.ndarray:
        q = a + s * d
        return self.robot.wrap(q) if self.robot.continuous.any() else q

    def _world_owners(self) -> set[str]:
        return {b.owner for b in self.bodies if b.kind == "world"}

    @property
    def n_pairs(self) -> int:
        return len(self.self_pairs) + len(self.world_pairs)
