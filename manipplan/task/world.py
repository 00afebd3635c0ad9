"""The world as it is at one point of a task: the robot (with its held joints, e.g. the fingers),
the objects in the world and the objects attached to links. Stages change it: ``attach`` moves
an obstacle onto a link where it is, ``detach`` leaves it in the world where it is, ``gripper``
sets held joints. Immutable: every change returns a new :class:`WorldState`."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from ..scene.model import AttachedObject, Obstacle, Pose, Scene
from .stages import Payload

if TYPE_CHECKING:
    from ..collision.base import CollisionChecker
    from ..robot import Robot


@dataclass(frozen=True, eq=False)
class WorldState:
    """Robot + world objects + attached objects; ``base`` gives the allowed pairs and padding."""

    robot: Robot
    obstacles: tuple[Obstacle, ...]
    attached: tuple[AttachedObject, ...]
    base: Scene
    _checkers: dict[Any, Any] = field(default_factory=dict, repr=False)
    #: attached object → its mass properties, in the dynamics of ``robot`` (``bare`` has none)
    payloads: dict[str, Payload] = field(default_factory=dict)
    bare: Robot | None = None  # the robot without payloads (None: ``robot`` has none)

    @staticmethod
    def initial(robot: Robot, scene: Scene) -> WorldState:
        return WorldState(robot, tuple(scene.obstacles), tuple(scene.attached), scene)

    def scene(self, allow: tuple[tuple[str, str], ...] = ()) -> Scene:
        """The planning scene of this state; ``allow``: pairs that may touch in addition."""
        pairs = self.base.allowed_pairs | frozenset(frozenset(p) for p in allow)
        return Scene(obstacles=self.obstacles, attached=self.attached, allowed_pairs=pairs,
                     padding=self.base.padding, name=self.base.name)

    def checker(self, allow: tuple[tuple[str, str], ...] = (), backend: str = "coal") -> CollisionChecker:
        """A collision checker of this state (cached per ``allow`` and backend)."""
        from ..collision import make_checker

        key = (frozenset(frozenset(p) for p in allow), backend)
        if key not in self._checkers:
            self._checkers[key] = make_checker(self.robot, self.scene(allow), backend)
        return self._checkers[key]

    def held_object(self, name: str) -> AttachedObject | None:
        return next((a for a in self.attached if a.name == name), None)

    def obstacle(self, name: str) -> Obstacle | None:
        return next((o for o in self.obstacles if o.name == name), None)

    def object_pose(self, name: str, q: np.ndarray) -> np.ndarray:
        """World pose (4x4) of object ``name`` with the robot at ``q``."""
        a = self.held_object(name)
        if a is not None:
            return self.robot.fk(q, a.link) @ a.pose.matrix()
        o = self.obstacle(name)
        if o is None:
            raise KeyError(name)
        return o.pose.matrix()

    def payload_text(self) -> str:
        """What the dynamics of this world carry: "" with nothing attached, else e.g.
        "payload modelled: box 2 kg" or "arm only (payload not modelled: box has no mass)"."""
        if not self.attached:
            return ""
        missing = [a.name for a in self.attached if a.name not in self.payloads]
        if missing:
            return (f"arm only (payload not modelled: {', '.join(missing)} {'has' if len(missing) == 1 else 'have'} "
                    "no mass)")
        return "payload modelled: " + ", ".join(f"{n} {p.mass:g} kg" for n, p in self.payloads.items())

    def object_names(self) -> list[str]:
        return [o.name for o in self.obstacles] + [a.name for a in self.attached]

    def attach(self, name: str, link: str, touch_links: tuple[str, ...], q: np.ndarray,
               payload: Payload | None = None) -> WorldState:
        """``name`` (an obstacle) rigidly on ``link`` where it is at ``q``; with ``payload`` its
        mass properties are added to the robot's dynamics while it is attached."""
        o = self.obstacle(name)
        if o is None:
            raise KeyError(name)
        T_link_obj = np.linalg.inv(self.robot.fk(q, link)) @ o.pose.matrix()
        att = AttachedObject(o.name, link, o.shape, Pose.from_matrix(T_link_obj),
                             tuple(dict.fromkeys([link, *touch_links])))
        attached = (*self.attached, att)
        payloads = dict(self.payloads)
        if payload is not None:
            payloads[name] = payload
        bare = self.bare or self.robot
        return WorldState(_with_payloads(bare, attached, payloads), tuple(x for x in self.obstacles if x.name != name),
                          attached, self.base, payloads=payloads, bare=bare if payloads else None)

    def detach(self, name: str, q: np.ndarray) -> WorldState:
        """``name`` (attached) left in the world where it is at ``q``."""
        a = self.held_object(name)
        if a is None:
            raise KeyError(name)
        T = self.robot.fk(q, a.link) @ a.pose.matrix()
        attached = tuple(x for x in self.attached if x.name != name)
        payloads = {k: v for k, v in self.payloads.items() if k != name}
        robot = self.robot
        if name in self.payloads:
            assert self.bare is not None
            robot = _with_payloads(self.bare, attached, payloads)
        return WorldState(robot, (*self.obstacles, Obstacle(a.name, a.shape, Pose.from_matrix(T))),
                          attached, self.base, payloads=payloads, bare=self.bare if payloads else None)

    def with_held(self, values: dict[str, float]) -> WorldState:
        """The same world with the robot's held joints set to ``values``."""
        bare = (self.bare or self.robot).with_fixed_joints(values)
        return replace(self, robot=_with_payloads(bare, self.attached, self.payloads), _checkers={},
                       bare=bare if self.payloads else None)


def _with_payloads(bare: Robot, attached: tuple[AttachedObject, ...], payloads: dict[str, Payload]) -> Robot:
    """``bare`` itself without payloads, else a private copy of it whose dynamics model carries
    each payload's inertia on the joint that moves its link (Pinocchio ``appendBodyToJoint``;
    kinematics and collision geometry unchanged)."""
    if not payloads:
        return bare
    import pinocchio as pin

    robot = bare.with_fixed_joints({})  # a fresh Robot with its own model copy
    model = robot.model
    for a in attached:
        p = payloads.get(a.name)
        if p is None:
            continue
        frame = model.frames[model.getFrameId(a.link)]
        T_joint_obj = frame.placement * pin.SE3(a.pose.matrix())
        Ixx, Iyy, Izz, Ixy, Ixz, Iyz = p.inertia
        Y = pin.Inertia(p.mass, np.asarray(p.center_of_mass, dtype=float),
                        np.array([[Ixx, Ixy, Ixz], [Ixy, Iyy, Iyz], [Ixz, Iyz, Izz]]))
        model.appendBodyToJoint(frame.parentJoint, Y, T_joint_obj)
    robot.data = model.createData()
    return robot
