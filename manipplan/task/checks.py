"""The checks of a task beyond its schema: the order of its stages (objects attached, detached
and placed where they are at that point; unique stage names) when the file is read, and the
names that need the robot (links, frames, named states, held joints and their limits, allowed
pairs) when it is planned. Public through :mod:`manipplan.task.spec`."""

from __future__ import annotations

import math
from typing import Any

from ..errors import SceneError
from ..scene.keypath import _suggest
from ..scene.model import JointGoal, NamedGoal
from ..scene.spec import JointListGoal
from .stages import (
    AttachStage,
    DetachStage,
    GripperStage,
    LinStage,
    MoveStage,
    PlaceTarget,
    TaskSpec,
    ToolTarget,
)


def check_sequence(spec: TaskSpec) -> None:
    """Objects named by the stages exist and are in the right state at that point (attached or
    in the world); stage names are unique."""
    world = {o.name for o in spec.scene.scene.obstacles}
    held = {a.name for a in spec.scene.scene.attached}
    every = sorted(world | held)
    names: dict[str, int] = {}

    def unknown(key: str, name: str) -> SceneError:
        return spec.error(key, f"unknown object {name!r}{_suggest(name, every)}", name,
                          expected="an object of the task's obstacles or attached (" + (", ".join(every) or "none") + ")")

    for i, st in enumerate(spec.stages):
        key = f"stages[{i}]"
        if st.name in names:
            raise spec.error(f"{key}.name", f"duplicate stage name (also stages[{names[st.name]}])", st.name)
        names[st.name] = i
        if isinstance(st, AttachStage):
            if st.object not in world | held:
                raise unknown(f"{key}.object", st.object)
            if st.object in held:
                raise spec.error(f"{key}.object", f"{st.object!r} is already attached at this point; detach it "
                                 "first", st.object)
            world.discard(st.object)
            held.add(st.object)
        elif isinstance(st, DetachStage):
            if st.object not in world | held:
                raise unknown(f"{key}.object", st.object)
            if st.object not in held:
                raise spec.error(f"{key}.object", f"detach before attach: {st.object!r} is not attached at this "
                                 "point (attach it in an earlier stage, or list it under attached:)", st.object)
            held.discard(st.object)
            world.add(st.object)
        elif isinstance(st, MoveStage | LinStage):
            t = st.goal if isinstance(st, MoveStage) else st.target
            sub = "pose" if isinstance(t, ToolTarget) else "place"
            if isinstance(t, ToolTarget) and t.relative_to is not None and t.relative_to not in world | held:
                raise unknown(f"{key}.pose.relative_to", t.relative_to)
            if isinstance(t, PlaceTarget):
                if t.object is None and len(held) != 1:
                    raise spec.error(f"{key}.{sub}", f"place: name the object (held at this point: "
                                     f"{', '.join(sorted(held)) or 'none'})")
                obj = t.object or next(iter(held))
                if obj not in world | held:
                    raise unknown(f"{key}.place.object", obj)
                if obj not in held:
                    raise spec.error(f"{key}.place.object", f"place needs {obj!r} in hand, but it is not attached "
                                     "at this point (attach it in an earlier stage)", obj)
                if t.relative_to is not None and t.relative_to not in world | held:
                    raise unknown(f"{key}.place.relative_to", t.relative_to)
                if t.relative_to == obj:
                    raise spec.error(f"{key}.place.relative_to", "a place pose cannot be relative to the object "
                                     "being placed", t.relative_to)


def check_against_robot(spec: TaskSpec, robot: Any) -> None:  # noqa: ANN401 (a Robot)
    """Names the stages give that need the robot: links, frames, held joints and their limits,
    named states, allowed pairs. Raises :class:`SceneError` with the stage's key path."""
    links = list(robot.link_names)
    frames = list(robot.frame_names)
    objects = {o.name for o in spec.scene.scene.obstacles} | {a.name for a in spec.scene.scene.attached}

    def frame_ok(key: str, name: str | None) -> None:
        if name is not None and not robot.model.existFrame(name):
            raise spec.error(key, f"robot {robot.name!r} has no frame {name!r}{_suggest(name, frames)}", name)

    frame_ok("tool", spec.tool)
    held_now = dict(robot.fixed_values)  # the held joints' values at this point of the task
    for i, st in enumerate(spec.stages):
        key = f"stages[{i}]"
        if isinstance(st, AttachStage):
            for k, n in ([("link", st.link)] if st.link else []) + [(f"touch_links[{j}]", t)
                                                                    for j, t in enumerate(st.touch_links)]:
                if n not in links:
                    raise spec.error(f"{key}.{k}", f"robot {robot.name!r} has no link {n!r}{_suggest(n, links)}", n)
        if isinstance(st, MoveStage):
            g = st.goal
            if isinstance(g, NamedGoal) and g.name not in robot.named_states:
                raise spec.error(f"{key}.goal", f"robot {robot.name!r} has no named state {g.name!r}"
                                 f"{_suggest(g.name, sorted(robot.named_states))}", g.name,
                                 expected="one of " + (", ".join(sorted(robot.named_states)) or "(none)"))
            if isinstance(g, JointGoal):
                for j in g.values:
                    if j not in robot.joint_names:
                        raise spec.error(f"{key}.goal.{j}", f"unknown joint {j!r}{_suggest(j, robot.joint_names)}",
                                         expected="a planning-group joint (" + ", ".join(robot.joint_names) + ")")
                missing = [j for j in robot.joint_names if j not in g.values]
                if missing:
                    raise spec.error(f"{key}.goal", f"missing joints {', '.join(missing)}",
                                     expected="a value for every planning-group joint")
            if isinstance(g, JointListGoal) and len(g.values) != robot.dof:
                raise spec.error(f"{key}.goal", f"expected {robot.dof} values in group order "
                                 f"({', '.join(robot.joint_names)})", list(g.values))
            if isinstance(g, ToolTarget):
                frame_ok(f"{key}.pose.frame", g.frame)
        if isinstance(st, LinStage) and isinstance(st.target, ToolTarget):
            frame_ok(f"{key}.pose.frame", st.target.frame)
        if isinstance(st, GripperStage):
            for j, v in st.joints.items():
                if j not in robot.fixed_joint_names:
                    what = " (a planning-group joint: plan it with a move stage)" if j in robot.joint_names else ""
                    raise spec.error(f"{key}.joints.{j}", f"not a held joint of robot {robot.name!r}{what}"
                                     f"{_suggest(j, robot.fixed_joint_names)}", j,
                                     expected=("one of " + ", ".join(robot.fixed_joint_names)) if robot.fixed_joint_names
                                     else "a held joint, but this robot holds none (robot.fixed_joints, or a start "
                                          "state naming joints outside the group, make joints held)")
                lo, hi = held_joint_limits(robot, j)
                if not lo - 1e-9 <= v <= hi + 1e-9:
                    raise spec.error(f"{key}.joints.{j}", "outside the joint limits", v, expected=f"[{lo:g}, {hi:g}]")
            _check_gripper_speed(spec, key, st, robot, held_now)
            held_now.update(st.joints)
        for m, pair in enumerate(getattr(st, "allow", ())):
            for n in pair:
                if n not in objects and n not in links:
                    raise spec.error(f"{key}.allow[{m}]", f"unknown object or link {n!r}"
                                     f"{_suggest(n, sorted(objects) + links)}", list(pair))


def _check_gripper_speed(spec: TaskSpec, key: str, st: GripperStage, robot: Any,  # noqa: ANN401
                         held_now: dict[str, float]) -> None:
    """A gripper stage moves its joints linearly over ``duration``: |Δ| / duration must not exceed
    any moved joint's URDF velocity limit (none given, i.e. 0 or infinite: not checked)."""
    need, worst = 0.0, ""
    for j, v in st.joints.items():
        jm = robot.model.joints[robot.model.getJointId(j)]
        vlim = float(robot.model.velocityLimit[jm.idx_v])
        if not (0.0 < vlim < math.inf):
            continue
        delta = abs(v - float(held_now.get(j, 0.0)))
        if delta / vlim > need:
            need, worst = delta / vlim, f"{j} moves {delta:g} in {st.duration:g} s ({delta / st.duration:g}/s), " \
                f"over its URDF velocity limit {vlim:g}/s"
    if need > st.duration * (1 + 1e-9):
        raise spec.error(f"{key}.duration", f"too short: {worst}", st.duration,
                         expected=f"a duration of at least {need:.3g} s")


def held_joint_limits(robot: Any, joint: str) -> tuple[float, float]:  # noqa: ANN401
    """Position limits [rad or m] of a held (non-group) joint from the URDF; a continuous joint
    (two coordinates in pinocchio, cos and sin, whose "limits" are not angles) has none:
    (-inf, inf)."""
    jid = robot.model.getJointId(joint)
    jm = robot.model.joints[jid]
    if jm.nq != 1:
        return -math.inf, math.inf
    iq = jm.idx_q
    return float(robot.model.lowerPositionLimit[iq]), float(robot.model.upperPositionLimit[iq])
