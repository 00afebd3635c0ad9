"""Planning-group resolution of a :class:`~manipplan.robot.Robot` (a mixin), as MoveIt reads an
SRDF: groups made of joint lists, chains, links and subgroups (mimic joints follow their
leader and are never planned on their own), the tips of a group (one per chain), the default
tip frame."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from .errors import RobotError
from .registry import RobotSpec
from .robot_types import _choices
from .srdf import Srdf, group_joints_direct


class RobotGroups:
    """The group half of :class:`~manipplan.robot.Robot` (used by its ``__init__``)."""

    # set by Robot.__init__ (before the group is resolved)
    name: str
    model: Any
    urdf_path: Any
    mimic: dict[str, tuple[str, float, float]]
    joint_names: list[str]
    _pin: Any

    if TYPE_CHECKING:
        def frame_id(self, frame: str) -> int: ...  # RobotKinematics.frame_id

    def _resolve_group(self, spec: RobotSpec, srdf: Srdf | None, movable: list[str]) -> list[str]:
        if spec.joints:
            for j in spec.joints:
                if j in self.mimic:
                    raise RobotError(f"robot {self.name!r}: joint {j!r} mimics {self.mimic[j][0]!r} and cannot be "
                                     "planned on its own; plan its leader")
                if j not in movable:
                    raise RobotError(
                        f"robot {self.name!r}: joint {j!r} is not a movable joint of {self.urdf_path}."
                        + _choices(j, movable)
                    )
            return list(spec.joints)
        if spec.chain:
            return self._chain_joints(*spec.chain)
        if spec.group:
            if srdf is None:
                raise RobotError(f"robot {self.name!r}: group {spec.group!r} given but no SRDF")
            joints: list[str] = []
            for g in group_joints_direct(srdf, spec.group):
                for j in g.joints:
                    if j in self.mimic:
                        continue  # follows its leader
                    if j in movable and j not in joints:
                        joints.append(j)
                    elif j not in movable and j not in self.model.names and j not in {f.name for f in self.model.frames}:
                        raise RobotError(
                            f"SRDF {srdf.path}: group {g.name!r} names joint {j!r}, which the URDF lacks."
                            + _choices(j, movable)
                        )
                for base, tip in g.chains:
                    for lk in (base, tip):
                        self._srdf_link(srdf, g.name, lk, "chain")
                    for j in self._chain_joints(base, tip):
                        if j not in joints:
                            joints.append(j)
                for lk in g.links:
                    fid = self._srdf_link(srdf, g.name, lk, "link")
                    jn = self.model.names[self.model.frames[fid].parentJoint]
                    if jn in movable and jn not in joints and jn not in self.mimic:
                        joints.append(jn)
            # keep the model's (tree) order
            order = {n: i for i, n in enumerate(movable)}
            return sorted(joints, key=order.__getitem__)
        return list(movable)

    def _srdf_link(self, srdf: Srdf, group: str, link: str, what: str) -> int:
        """The frame id of a link an SRDF group names, or a RobotError naming the SRDF and group."""
        if not link or not self.model.existFrame(link):
            links = [f.name for f in self.model.frames if f.type == self._pin.FrameType.BODY]
            raise RobotError(
                f"SRDF {srdf.path}: group {group!r} {what} names link {link!r}, which the URDF "
                f"{self.urdf_path} lacks." + _choices(link, links)
            )
        return self.frame_id(link)

    def _chain_joints(self, base: str, tip: str) -> list[str]:
        m = self.model
        fb, ft = self.frame_id(base), self.frame_id(tip)
        jb = m.frames[fb].parentJoint
        j = m.frames[ft].parentJoint
        out = []
        while j > jb:
            out.append(m.names[j])
            j = m.parents[j]
        if j != jb:
            raise RobotError(f"robot {self.name!r}: link {tip!r} is not below link {base!r}; no chain")
        return [n for n in out[::-1] if n not in self.mimic]

    def _group_tips(self, srdf: Srdf | None, spec: RobotSpec) -> list[str]:
        """MoveIt-style tips of an SRDF group: per (sub)group, the end effector's parent link that
        names the group as parent_group, else the tip of its last chain."""
        if srdf is None or not spec.group or spec.joints or spec.chain or spec.group not in srdf.groups:
            return [spec.chain[1]] if spec.chain else []
        tips: list[str] = []
        flat = group_joints_direct(srdf, spec.group)
        for g in flat:
            if g.subgroups and not g.chains and g is flat[0]:
                continue  # a group of subgroups: its subgroups' tips
            ee = [lk for lk, pg in srdf.end_effector_links if pg == g.name]
            t = ee[0] if ee else (g.chains[-1][1] if g.chains else None)
            if t and self.model.existFrame(t) and t not in tips:
                tips.append(t)
        return tips

    def _default_tip(self, srdf: Srdf | None, spec: RobotSpec) -> str:
        if srdf is not None and spec.group and srdf.end_effectors.get(spec.group):
            return srdf.end_effectors[spec.group]
        if spec.chain:
            return spec.chain[1]
        # the last body frame attached to the last group joint
        last = self.model.getJointId(self.joint_names[-1])
        names = [f.name for f in self.model.frames if f.parentJoint == last and f.type == self._pin.FrameType.BODY]
        return names[-1] if names else self.model.names[last]
