"""Robot: a Pinocchio model with its collision geometry, a planning group, limits and states.

Coordinates. A planning group has ``dof`` joints; a *group configuration* ``q`` is one number per
group joint, in :attr:`Robot.joint_names` order (an angle for a continuous joint, even though
Pinocchio stores cos/sin for it). Every other joint is held at a fixed value
(:attr:`Robot.fixed_values`). :meth:`Robot.to_pin` maps ``q`` to Pinocchio's full configuration.

All frames are expressed in the world frame (the URDF root). Jacobians are world-aligned
(``pin.LOCAL_WORLD_ALIGNED``): rows are [v_x, v_y, v_z, w_x, w_y, w_z] of the frame origin.
"""

from __future__ import annotations

import difflib
import logging
import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .errors import RobotError
from .registry import RobotSpec, get_robot_spec
from .robot_files import (  # noqa: F401  (re-exported: manipplan.robot.<name> stays importable)
    DEFAULT_ACCELERATION_LIMIT,
    DEFAULT_JERK_LIMIT,
    PACKAGE_PREFIX,
    UrdfFacts,
    _load_model,
    example_robot_data_share,
    find_srdf_beside,
    package_dirs,
    resolve_uri,
    urdf_facts,
)
from .srdf import Srdf, group_joints_direct

if TYPE_CHECKING:
    import pinocchio as pin

log = logging.getLogger(__name__)


def _choices(name: str, valid: list[str]) -> str:
    close = difflib.get_close_matches(str(name), valid, n=1)
    hint = f" Did you mean {close[0]!r}?" if close else ""
    shown = ", ".join(valid[:40]) + (" ..." if len(valid) > 40 else "")
    return f"{hint} Valid: {shown}"


@dataclass(frozen=True)
class JointValues:
    """Joint values of a robot state (a MoveIt ``joint_state``, a scene's ``start``), sorted by
    what each joint is for this robot and group (see :meth:`Robot.classify_joint_values`)."""

    group: dict[str, float] = field(default_factory=dict)  # planned
    held: dict[str, float] = field(default_factory=dict)  # movable, not in the group: held there
    fixed: dict[str, float] = field(default_factory=dict)  # URDF fixed joints: ignored
    mimic: dict[str, float] = field(default_factory=dict)  # follow their leader: ignored
    warnings: tuple[str, ...] = ()


@dataclass(frozen=True)
class JointInfo:
    """One group joint."""

    name: str
    kind: str  # "revolute" | "continuous" | "prismatic"
    lower: float  # [rad or m]; continuous joints: -pi
    upper: float  # [rad or m]; continuous joints: +pi
    velocity: float  # [rad/s or m/s]
    acceleration: float  # [rad/s^2 or m/s^2]
    effort: float  # [N m or N]
    idx_q: int  # index into Pinocchio's q
    idx_v: int  # index into Pinocchio's v

    @property
    def continuous(self) -> bool:
        return self.kind == "continuous"


class Robot:
    """A robot arm: kinematic/dynamic model, collision geometry, planning group, limits.

    Build with :meth:`Robot.load` (registry name, robot config YAML, or URDF path) or
    :meth:`Robot.from_spec`.
    """

    def __init__(
        self,
        spec: RobotSpec,
        model: pin.Model,
        collision_model: pin.GeometryModel,
        srdf: Srdf | None,
        urdf_path: Path,
    ) -> None:
        import pinocchio as pin

        self.spec = spec
        self.name = spec.name
        self.model = model
        self.data = model.createData()
        self.collision_model = collision_model
        self.srdf = srdf
        self.urdf_path = urdf_path
        self._pin = pin
        self._frame_ids: dict[str, int] = {}

        self.urdf = urdf_facts(str(urdf_path))
        self.mimic: dict[str, tuple[str, float, float]] = {}  # follower -> (leader, multiplier, offset)
        for f_, (leader, mult, off) in self.urdf.mimic.items():
            if not model.existJointName(f_):
                continue
            if not model.existJointName(leader):
                raise RobotError(f"URDF {urdf_path}: joint {f_!r} mimics {leader!r}, which is not a movable joint")
            if leader in self.urdf.mimic:
                raise RobotError(f"URDF {urdf_path}: joint {f_!r} mimics {leader!r}, itself a mimic joint; "
                                 "mimic the leading joint directly")
            for n_ in (f_, leader):
                if model.joints[model.getJointId(n_)].nq != 1:
                    raise RobotError(f"URDF {urdf_path}: mimic joint {f_!r}: only revolute/prismatic joints "
                                     f"with bounds can mimic or be mimicked ({n_!r} is not)")
            self.mimic[f_] = (leader, mult, off)
        movable = [model.names[j] for j in range(1, model.njoints) if model.names[j] not in self.mimic]
        self.all_joint_names: list[str] = movable
        self.frame_names = [f.name for f in model.frames]  # frame_id() needs it for its messages
        # MoveIt's planning frame: the SRDF virtual joint's parent frame, else the URDF root link
        # (Pinocchio's world frame is the root link's frame in both cases)
        self.root_link = self.urdf.root_link
        vj = srdf.virtual_joints[0] if srdf is not None and srdf.virtual_joints else None
        self.planning_frame = vj[2] if vj and vj[2] else self.root_link
        self.virtual_joint_type = vj[1] if vj else None
        group_joints = self._resolve_group(spec, srdf, movable)
        if not group_joints:
            if not movable:
                raise RobotError(
                    f"robot {self.name!r}: the URDF {urdf_path} has no movable joints (only fixed ones); "
                    "there is nothing to plan"
                )
            how = (f"SRDF group {spec.group!r}" if spec.group else
                   f"chain {spec.chain[0]} -> {spec.chain[1]}" if spec.chain else "the group")
            raise RobotError(
                f"robot {self.name!r}: the planning group ({how}) has no movable joints; movable joints of "
                f"the URDF: {', '.join(movable)}"
            )

        infos: list[JointInfo] = []
        acc_defaulted: list[str] = []
        for jn in group_joints:
            jid = model.getJointId(jn)
            jm = model.joints[jid]
            iq, iv = jm.idx_q, jm.idx_v
            short = jm.shortname()
            if jm.nq == 2 and jm.nv == 1:
                kind, lo, hi = "continuous", -math.pi, math.pi
            elif jm.nq == 1 and jm.nv == 1:
                kind = "prismatic" if "Prismatic" in short or short.startswith("JointModelP") else "revolute"
                lo, hi = float(model.lowerPositionLimit[iq]), float(model.upperPositionLimit[iq])
                if not (math.isfinite(lo) and math.isfinite(hi)) or hi - lo > 1e6:
                    kind, lo, hi = "continuous", -math.pi, math.pi
            else:
                raise RobotError(
                    f"robot {self.name!r}: joint {jn!r} ({short}) has {jm.nq} position / {jm.nv} velocity "
                    "coordinates; only 1-DOF revolute, continuous and prismatic joints can be planned"
                )
            vel = spec.velocity_limits.get(jn, float(model.velocityLimit[iv]))
            if not math.isfinite(vel) or vel <= 0:
                raise RobotError(
                    f"robot {self.name!r}: joint {jn!r} has no usable velocity limit in the URDF ({vel}); "
                    "set velocity_limits in the robot config"
                )
            acc = spec.acceleration_limits.get(
                jn, spec.default_acceleration_limit or DEFAULT_ACCELERATION_LIMIT
            )
            if jn not in spec.acceleration_limits and spec.default_acceleration_limit is None:
                acc_defaulted.append(jn)
            eff = float(model.effortLimit[iv])
            infos.append(JointInfo(jn, kind, lo, hi, float(vel), float(acc), eff, iq, iv))
        unknown_acc = set(spec.acceleration_limits) - set(movable)
        if unknown_acc:
            j = sorted(unknown_acc)[0]
            raise RobotError(
                f"robot {self.name!r}: acceleration_limits names {j!r}, not a movable joint."
                + _choices(j, movable)
            )
        self.joints: tuple[JointInfo, ...] = tuple(infos)
        # what a report should say about this model (defaults used, pairs disabled)
        self.notes: list[str] = []
        if acc_defaulted:
            self.notes.append(
                f"acceleration limits: URDFs carry none; {', '.join(acc_defaulted)} use the default "
                f"{DEFAULT_ACCELERATION_LIMIT:g} rad/s^2 (or m/s^2); set acceleration_limits in a robot config "
                "to change it"
            )
        self.joint_names: list[str] = [j.name for j in infos]
        self.dof = len(infos)
        self.lower = np.array([j.lower for j in infos])
        self.upper = np.array([j.upper for j in infos])
        self.continuous = np.array([j.continuous for j in infos], dtype=bool)
        self._any_continuous = bool(self.continuous.any())
        self.velocity_limits = np.array([j.velocity for j in infos])  # [rad/s]
        self.acceleration_limits = np.array([j.acceleration for j in infos])  # [rad/s^2]
        self.effort_limits = np.array([j.effort for j in infos])  # [N m]
        unknown_jerk = set(spec.jerk_limits) - set(movable)
        if unknown_jerk:
            j = sorted(unknown_jerk)[0]
            raise RobotError(
                f"robot {self.name!r}: jerk_limits names {j!r}, not a movable joint." + _choices(j, movable)
            )
        # [rad/s^3] for jerk-limited timing; joints the config does not name get the default
        self.jerk_limits = np.array([spec.jerk_limits.get(j.name, DEFAULT_JERK_LIMIT) for j in infos])
        self._idx_v = np.array([j.idx_v for j in infos], dtype=int)
        self._scalar = np.array([not j.continuous or model.joints[model.getJointId(j.name)].nq == 1 for j in infos])
        self._iq_scalar = np.array([j.idx_q for j, s in zip(infos, self._scalar, strict=True) if s], dtype=int)
        self._g_scalar = np.flatnonzero(self._scalar)
        self._iq_cont = np.array([j.idx_q for j, s in zip(infos, self._scalar, strict=True) if not s], dtype=int)
        self._g_cont = np.flatnonzero(~self._scalar)

        # Non-group joints: held fixed. Default: zero clamped into the limits, then the SRDF's
        # group states (the first that names the joint), then the config's home and fixed values.
        self.fixed_joint_names = [n for n in movable if n not in set(self.joint_names)]
        q_ref = pin.neutral(model)
        for jid in range(1, model.njoints):
            jm = model.joints[jid]
            if jm.nq == 1:
                lo, hi = model.lowerPositionLimit[jm.idx_q], model.upperPositionLimit[jm.idx_q]
                q_ref[jm.idx_q] = min(max(0.0, lo), hi) if lo <= hi else 0.0
        self._q_ref = q_ref
        self._setup_mimic(model, infos)
        self.fixed_values: dict[str, float] = {}
        srdf_held: dict[str, float] = {}
        if srdf is not None:
            for states in srdf.group_states.values():
                for values in states.values():
                    for k, v in values.items():
                        if k in self.fixed_joint_names and k not in srdf_held:
                            srdf_held[k] = v
        self.set_fixed_joints(srdf_held)
        # Joints the config's home state names but this group does not move (a sub-group chosen
        # with joints=[...]) are held at their home values; the config's fixed values come on top.
        # A config's fixed values for joints that a chosen group moves do not apply.
        home_values = spec.named_states.get(spec.home, {}) if spec.home else {}
        held = {k: v for k, v in home_values.items() if k in self.fixed_joint_names}
        held.update({k: v for k, v in spec.fixed_joints.items() if k not in self.joint_names})
        self.set_fixed_joints(held)

        # frames: the tip (pose goals, FK, manipulability) and, for a group of several chains
        # (both arms), one tip per chain
        tips = self._group_tips(srdf, spec)
        tip = spec.tip or (tips[0] if tips else self._default_tip(srdf, spec))
        self.tip_frame = tip
        self.frame_id(tip)  # validates
        self.tip_frames: list[str] = [tip] + [t for t in tips if t != tip]
        for t in self.tip_frames:
            self.frame_id(t)

        # named states: SRDF group states of this group (or any group whose joints are ours), then config
        self.named_states: dict[str, np.ndarray] = {}
        if srdf is not None:
            for _g, states in srdf.group_states.items():
                for sname, values in states.items():
                    if set(self.joint_names) <= set(values):
                        self.named_states[sname] = np.array([values[j] for j in self.joint_names])
        for sname, values in spec.named_states.items():
            values = {**spec.fixed_joints, **values}  # a group that also moves fixed joints
            missing = [j for j in self.joint_names if j not in values]
            if missing:
                raise RobotError(
                    f"robot config {spec.source}: named_states.{sname} lacks joints {', '.join(missing)}"
                )
            self.named_states[sname] = np.array([values[j] for j in self.joint_names])
        if spec.home is not None and spec.home not in self.named_states:
            raise RobotError(
                f"robot {self.name!r}: home state {spec.home!r} is not a named state."
                + _choices(spec.home, sorted(self.named_states))
            )

        # collision-geometry link names and disabled pairs
        self.link_names = [f.name for f in model.frames if f.type == pin.FrameType.BODY]
        self.geometry_links = [model.frames[g.parentFrame].name for g in collision_model.geometryObjects]
        disabled = set()
        pairs = list(srdf.disabled_collisions if srdf else ()) + list(spec.disabled_collisions)
        links = set(self.link_names)
        for a, b in pairs:
            for ln in (a, b):
                if ln not in links:
                    src = spec.source if (a, b) in spec.disabled_collisions else (srdf.path if srdf else "?")
                    raise RobotError(
                        f"{src}: disabled collision pair ({a}, {b}) names link {ln!r}, which the URDF "
                        f"{urdf_path} lacks." + _choices(ln, sorted(links))
                    )
            disabled.add(frozenset((a, b)))
        self.disabled_pairs: frozenset[frozenset[str]] = frozenset(disabled)

    @property
    def groups(self) -> list[str]:
        """Planning groups the SRDF defines (any of them can be chosen with ``group=``)."""
        return sorted(self.srdf.groups) if self.srdf is not None else []

    # ------------------------------------------------------------------ construction
    @staticmethod
    def load(name_or_path: str | Path, **overrides: Any) -> Robot:
        """Load a robot by registry name, robot config YAML path, or URDF path.

        ``overrides`` replace fields of the :class:`~manipplan.registry.RobotSpec`
        (e.g. ``fixed_joints={...}``, ``srdf=...``, ``joints=[...]``, ``tip=...``).
        """
        if not isinstance(name_or_path, str | Path):
            raise RobotError(
                f"Robot.load: expected a registry name, a robot config YAML path or a URDF path, got "
                f"{type(name_or_path).__name__} {name_or_path!r:.80}"
            )
        s = str(name_or_path)
        if s.endswith(".urdf") or s.endswith(".xml"):
            try:
                urdf = str(Path(s).resolve()) if not s.startswith(PACKAGE_PREFIX) else s
                beside = None if s.startswith(PACKAGE_PREFIX) or "srdf" in overrides else find_srdf_beside(Path(urdf))
            except (OSError, ValueError, RuntimeError) as exc:
                raise RobotError(f"not a usable URDF path {s!r}: {exc}") from None
            spec = RobotSpec(name=_urdf_robot_name(urdf) or Path(s).stem, urdf=urdf,
                             srdf=str(beside) if beside else None)
        else:
            spec = get_robot_spec(s)
        if overrides:
            _check_overrides(overrides)
            fixed = overrides.pop("fixed_joints", None)
            if fixed:
                overrides["fixed_joints"] = {**spec.fixed_joints, **fixed}
            if "joints" in overrides and overrides["joints"] is not None:
                overrides["joints"] = tuple(overrides["joints"])
            try:
                spec = replace(spec, **overrides)
            except TypeError as exc:
                raise RobotError(f"bad robot override: {exc}") from exc
        return Robot.from_spec(spec)

    @staticmethod
    def from_spec(spec: RobotSpec) -> Robot:
        model, geom, srdf, urdf = _load_model(spec)
        robot = Robot(spec, model.copy(), geom.copy(), srdf, urdf)
        if spec.source is None:  # a URDF given by path: no config has checked its self-collisions
            always = _always_colliding_pairs(robot)
            if always:
                robot.disabled_pairs = robot.disabled_pairs | frozenset(frozenset(p) for p in always)
                shown = ", ".join(f"{a}–{b}" for a, b in always)
                msg = (f"robot {robot.name!r}: link pairs in collision at every one of {ALWAYS_SAMPLES} random "
                       f"configurations, disabled as MoveIt's setup assistant would: {shown} (list them in the "
                       "SRDF's disable_collisions to silence this)")
                log.warning("%s", msg)
                robot.notes.append(msg)
        return robot

    def with_fixed_joints(self, values: dict[str, float]) -> Robot:
        """A new Robot with other values for the non-group joints (the model is shared-cached)."""
        return Robot.from_spec(replace(self.spec, fixed_joints={**self.spec.fixed_joints, **values}))

    # ------------------------------------------------------------------ group resolution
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

    def _setup_mimic(self, model: Any, infos: list[JointInfo]) -> None:
        """Mimic joints (URDF ``<mimic>``): q_follower = multiplier * q_leader + offset. Followers of
        group joints move with them (:meth:`to_pin`, group Jacobian columns); followers of held
        joints are set with them."""
        g_index = {j.name: k for k, j in enumerate(infos)}
        gm = [(f, *m) for f, m in self.mimic.items() if m[0] in g_index]
        self._mimic_group = bool(gm)
        self._mf_iq = np.array([model.joints[model.getJointId(f)].idx_q for f, *_ in gm], dtype=int)
        self._mf_g = np.array([g_index[lead] for _, lead, _, _ in gm], dtype=int)
        self._mf_mult = np.array([m for *_, m, _ in gm], dtype=float)
        self._mf_off = np.array([o for *_, o in gm], dtype=float)
        # group velocities -> full velocity vector (nv, dof)
        V = np.zeros((model.nv, len(infos)))
        for k, j in enumerate(infos):
            V[j.idx_v, k] = 1.0
        for f, lead, mult, _ in gm:
            V[model.joints[model.getJointId(f)].idx_v, g_index[lead]] += mult
        self._v_map = V
        self.mimic_of_group: list[str] = [f for f, *_ in gm]
        if gm and any(j.continuous for j in infos if j.name in {lead for _, lead, _, _ in gm}):
            raise RobotError(f"robot {self.name!r}: a continuous joint cannot be mimicked")

    def _update_held_mimic(self) -> None:
        m = self.model
        for f, (lead, mult, off) in self.mimic.items():
            if lead in self.joint_names:
                continue
            iq_l = m.joints[m.getJointId(lead)].idx_q
            self._q_ref[m.joints[m.getJointId(f)].idx_q] = mult * self._q_ref[iq_l] + off

    def group_columns(self, J_full: np.ndarray) -> np.ndarray:
        """(rows, model.nv) → (rows, dof): the columns of the group joints (mimic followers of a
        group joint add to their leader's column)."""
        J_full = np.asarray(J_full)
        if self._mimic_group:
            return J_full @ self._v_map
        return J_full[:, self._idx_v]

    def classify_joint_values(self, values: Mapping[str, Any], *, what: str = "joint state") -> JointValues:
        """Sort ``{joint: value}`` as MoveIt reads a robot state: group joints (planned), other
        movable joints (held at the value), URDF fixed joints (ignored; a warning if the value is
        not 0), mimic joints (follow their leader; a warning if the value disagrees). A name that
        is no joint of the URDF is a RobotError."""
        out = JointValues()
        warns: list[str] = []
        fixed = set(self.urdf.fixed_joints)
        unknown = []
        for n, v in values.items():
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(float(v)):
                raise RobotError(f"{what}: joint {n!r}: expected a finite number [rad or m], got {v!r}")
            v = float(v)
            if n in self.joint_names:
                out.group[n] = v
            elif n in self.fixed_joint_names:
                out.held[n] = v
            elif n in self.mimic:
                out.mimic[n] = v
            elif n in fixed:
                out.fixed[n] = v
                if abs(v) > 1e-9:
                    warns.append(f"{what}: joint {n!r} is fixed in the URDF; its value {v:g} is ignored")
            else:
                unknown.append(n)
        if unknown:
            raise RobotError(
                f"{what}: unknown joint{'s' if len(unknown) > 1 else ''} {', '.join(map(repr, unknown))}: in no "
                f"part of robot {self.name!r} (URDF {self.urdf_path})."
                + _choices(unknown[0], [*self.joint_names, *self.fixed_joint_names, *self.mimic, *sorted(fixed)])
            )
        for n, v in out.mimic.items():
            lead, mult, off = self.mimic[n]
            lv = out.group.get(lead, out.held.get(lead, self.fixed_values.get(lead)))
            if lv is not None and abs(mult * lv + off - v) > 1e-6:
                warns.append(f"{what}: mimic joint {n!r} = {v:g} ignored; it follows {lead!r} "
                             f"({mult:g} * {lv:g} + {off:g} = {mult * lv + off:g})")
        return replace(out, warnings=tuple(warns))

    def _default_tip(self, srdf: Srdf | None, spec: RobotSpec) -> str:
        if srdf is not None and spec.group and srdf.end_effectors.get(spec.group):
            return srdf.end_effectors[spec.group]
        if spec.chain:
            return spec.chain[1]
        # the last body frame attached to the last group joint
        last = self.model.getJointId(self.joint_names[-1])
        names = [f.name for f in self.model.frames if f.parentJoint == last and f.type == self._pin.FrameType.BODY]
        return names[-1] if names else self.model.names[last]

    # ------------------------------------------------------------------ configuration
    def set_fixed_joints(self, values: dict[str, float]) -> None:
        """Set values of non-group joints (e.g. the MoveIt request's finger positions)."""
        for n, v in values.items():
            if n in self.mimic and n not in self.joint_names:
                continue  # follows its leader (set below)
            if n in self.joint_names:
                raise RobotError(
                    f"robot {self.name!r}: joint {n!r} is in the planning group and cannot be fixed"
                )
            if n not in self.fixed_joint_names:
                raise RobotError(
                    f"robot {self.name!r}: unknown joint {n!r} in fixed_joints." + _choices(n, self.fixed_joint_names)
                )
            if not math.isfinite(v):
                raise RobotError(f"robot {self.name!r}: fixed joint {n!r} value must be finite, got {v}")
            jm = self.model.joints[self.model.getJointId(n)]
            if jm.nq == 1:
                self._q_ref[jm.idx_q] = v
            else:
                self._q_ref[jm.idx_q : jm.idx_q + 2] = (math.cos(v), math.sin(v))
            self.fixed_values[n] = float(v)
        self._update_held_mimic()

    def to_pin(self, q: np.ndarray) -> np.ndarray:
        """Group configuration (dof,) → Pinocchio configuration (model.nq,)."""
        qp = self._q_ref.copy()
        qp[self._iq_scalar] = q[self._g_scalar]
        if len(self._g_cont):
            a = q[self._g_cont]
            qp[self._iq_cont] = np.cos(a)
            qp[self._iq_cont + 1] = np.sin(a)
        if self._mimic_group:
            qp[self._mf_iq] = self._mf_mult * q[self._mf_g] + self._mf_off
        return qp

    def to_pin_batch(self, Q: np.ndarray) -> np.ndarray:
        """(M, dof) group configurations → (M, nq) Pinocchio configurations."""
        Q = np.atleast_2d(np.asarray(Q, dtype=float))
        out = np.repeat(self._q_ref[None, :], len(Q), axis=0)
        out[:, self._iq_scalar] = Q[:, self._g_scalar]
        if len(self._g_cont):
            a = Q[:, self._g_cont]
            out[:, self._iq_cont] = np.cos(a)
            out[:, self._iq_cont + 1] = np.sin(a)
        if self._mimic_group:
            out[:, self._mf_iq] = self._mf_mult * Q[:, self._mf_g] + self._mf_off
        return out

    def q_from_dict(self, values: dict[str, float], *, what: str = "configuration") -> np.ndarray:
        """Group configuration from {joint: value}; every group joint must be present."""
        unknown = [k for k in values if k not in self.joint_names and k not in self.fixed_joint_names]
        if unknown:
            raise RobotError(f"{what}: unknown joint {unknown[0]!r}." + _choices(unknown[0], self.joint_names))
        missing = [j for j in self.joint_names if j not in values]
        if missing:
            raise RobotError(f"{what}: missing group joints {', '.join(missing)}")
        out = []
        for j in self.joint_names:
            v = values[j]
            try:
                if isinstance(v, bool | str | bytes):
                    raise TypeError
                out.append(float(v))
            except (TypeError, ValueError, OverflowError):
                raise RobotError(f"{what}: joint {j!r}: expected a number [rad or m], got {v!r}") from None
        return np.array(out)

    def named_state(self, name: str) -> np.ndarray:
        if name not in self.named_states:
            raise RobotError(
                f"robot {self.name!r} has no named state {name!r}." + _choices(name, sorted(self.named_states))
            )
        return self.named_states[name].copy()

    @property
    def home(self) -> np.ndarray:
        """The home state: the config's ``home``, else the first named state, else mid-limits."""
        if self.spec.home:
            return self.named_state(self.spec.home)
        if self.named_states:
            return next(iter(self.named_states.values())).copy()
        return np.where(self.continuous, 0.0, 0.5 * (self.lower + self.upper))

    def wrap(self, q: np.ndarray) -> np.ndarray:
        """Wrap continuous joints into [-pi, pi)."""
        q = np.array(q, dtype=float)
        if self._any_continuous:
            q[..., self.continuous] = (q[..., self.continuous] + math.pi) % (2 * math.pi) - math.pi
        return q

    def within_limits(self, q: np.ndarray, tol: float = 1e-9) -> bool:
        q = np.asarray(q)
        b = self.continuous | ((q >= self.lower - tol) & (q <= self.upper + tol))
        return bool(np.all(b))

    def limit_violations(self, q: np.ndarray, tol: float = 1e-9) -> list[str]:
        """Human-readable list of joints outside their position limits."""
        out = []
        for i, j in enumerate(self.joints):
            if not j.continuous and not (j.lower - tol <= q[i] <= j.upper + tol):
                out.append(f"{j.name}={q[i]:.4f} outside [{j.lower:.4f}, {j.upper:.4f}]")
        return out

    def random_q(self, rng: np.random.Generator, n: int | None = None) -> np.ndarray:
        """Uniform random configuration(s) within the position limits."""
        shape = (self.dof,) if n is None else (n, self.dof)
        return rng.uniform(self.lower, self.upper, size=shape)

    def distance(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Joint-space difference b - a, taking the short way round continuous joints."""
        d = np.asarray(b, dtype=float) - np.asarray(a, dtype=float)
        if self._any_continuous:
            d[..., self.continuous] = (d[..., self.continuous] + math.pi) % (2 * math.pi) - math.pi
        return d

    # ------------------------------------------------------------------ kinematics
    def frame_id(self, frame: str) -> int:
        if not self.model.existFrame(frame):
            raise RobotError(f"robot {self.name!r} has no frame {frame!r}." + _choices(frame, self.frame_names))
        fid = self._frame_ids.get(frame)
        if fid is None:
            # URDF fixed joints and links may share a name: prefer the link (BODY) frame
            pin = self._pin
            if self.model.existFrame(frame, pin.FrameType.BODY):
                fid = int(self.model.getFrameId(frame, pin.FrameType.BODY))
            else:
                fid = int(self.model.getFrameId(frame))
            self._frame_ids[frame] = fid
        return fid

    def _check_q(self, q: np.ndarray) -> np.ndarray:
        q = np.asarray(q, dtype=float)
        if q.shape != (self.dof,):
            raise RobotError(
                f"robot {self.name!r}: expected {self.dof} joint values ({', '.join(self.joint_names)}), "
                f"got shape {q.shape}"
            )
        return q

    def fk_se3(self, q: np.ndarray, frame: str | None = None) -> pin.SE3:
        """Pose of ``frame`` (default: the tip) in the world frame, as a ``pin.SE3``."""
        pin = self._pin
        fid = self.frame_id(frame or self.tip_frame)
        pin.forwardKinematics(self.model, self.data, self.to_pin(self._check_q(q)))
        return pin.updateFramePlacement(self.model, self.data, fid).copy()

    def fk(self, q: np.ndarray, frame: str | None = None) -> np.ndarray:
        """``T_world_frame``: 4x4 pose of ``frame`` (default: the tip) in the world frame."""
        return self.fk_se3(q, frame).homogeneous

    def jacobian(self, q: np.ndarray, frame: str | None = None) -> np.ndarray:
        """World-aligned frame Jacobian (6, dof) of the group joints: [linear; angular]."""
        pin = self._pin
        fid = self.frame_id(frame or self.tip_frame)
        J = pin.computeFrameJacobian(
            self.model, self.data, self.to_pin(self._check_q(q)), fid, pin.LOCAL_WORLD_ALIGNED
        )
        # a model with one velocity coordinate comes back from eigenpy as a (6,) vector
        return self.group_columns(np.asarray(J).reshape(6, -1))

    def manipulability(self, q: np.ndarray, frame: str | None = None) -> float:
        """Yoshikawa manipulability sqrt(det(J J^T)) of the group at ``q``."""
        return manipulability_of(self.jacobian(q, frame))

    def manipulability_per_tip(self, q: np.ndarray) -> dict[str, float]:
        """Manipulability of each tip (:attr:`tip_frames`: one per chain of a multi-chain group),
        each from the Jacobian columns of the joints that move that tip."""
        out = {}
        for t in self.tip_frames:
            J = self.jacobian(q, t)
            cols = np.flatnonzero(np.abs(J).sum(axis=0) > 1e-12)
            out[t] = manipulability_of(J[:, cols]) if len(cols) else 0.0
        return out

    def singular_values(self, q: np.ndarray, frame: str | None = None) -> np.ndarray:
        return np.linalg.svd(self.jacobian(q, frame), compute_uv=False)

    def min_singular_value(self, q: np.ndarray, frame: str | None = None) -> float:
        return float(self.singular_values(q, frame)[-1])

    def condition_number(self, q: np.ndarray, frame: str | None = None) -> float:
        s = self.singular_values(q, frame)
        return float(s[0] / s[-1]) if s[-1] > 0 else math.inf

    # ------------------------------------------------------------------ dynamics
    def inverse_dynamics(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        """Joint torques (dof,) [N m] of the group joints from RNEA (fixed joints at rest)."""
        pin = self._pin
        v = self._v_map @ np.asarray(qd, dtype=float)
        a = self._v_map @ np.asarray(qdd, dtype=float)
        tau = pin.rnea(self.model, self.data, self.to_pin(np.asarray(q, dtype=float)), v, a)
        return self._v_map.T @ np.asarray(tau)  # generalized forces of the group coordinates

    def inverse_dynamics_batch(self, Q: np.ndarray, QD: np.ndarray, QDD: np.ndarray) -> np.ndarray:
        """(M, dof) torques [N m] of the group joints for (M, dof) q, qd, qdd: one call of
        Pinocchio's ``rneaInParallel`` (~2 us per sample on a Panda against ~12 us per Python call)."""
        pin = self._pin
        Q = np.atleast_2d(np.asarray(Q, dtype=float))
        M, nv = len(Q), self.model.nv
        if M == 0:
            return np.zeros((0, self.dof))
        if M < 2 or nv < 2 or self.model.nq < 2:
            # eigenpy reads a (1, M) or (n, 1) array as a vector: rneaInParallel would then write
            # out of bounds (it segfaulted on a 1-DOF arm, pin 4.1.0). Per sample instead.
            return np.array([self.inverse_dynamics(a, b, c) for a, b, c in zip(
                Q, np.atleast_2d(np.asarray(QD, dtype=float)), np.atleast_2d(np.asarray(QDD, dtype=float)),
                strict=True)]).reshape(M, -1)
        QD = np.asarray(QD, dtype=float).reshape(M, self.dof)
        QDD = np.asarray(QDD, dtype=float).reshape(M, self.dof)
        V = np.ascontiguousarray((self._v_map @ QD.T).reshape(nv, M))  # mimic followers move too
        A = np.ascontiguousarray((self._v_map @ QDD.T).reshape(nv, M))
        pool = pin.ModelPool(self.model, 1)  # per call (~80 us): it copies the model, which must not go stale
        tau = np.zeros((nv, M))
        pin.rneaInParallel(1, pool, np.ascontiguousarray(self.to_pin_batch(Q).T), V, A, tau)
        return (self._v_map.T @ tau).T  # generalized forces of the group coordinates

    def __repr__(self) -> str:
        return f"Robot({self.name!r}, dof={self.dof}, tip={self.tip_frame!r})"


def _urdf_robot_name(urdf: str) -> str | None:
    """The ``<robot name=...>`` of a URDF file (MoveIt's robot model name), or None."""
    if urdf.startswith(PACKAGE_PREFIX):
        return None
    try:
        import xml.etree.ElementTree as ET

        for _event, el in ET.iterparse(urdf, events=("start",)):
            return (el.get("name") or "").strip() or None if el.tag == "robot" else None
    except (ET.ParseError, OSError, ValueError):
        return None
    return None


ALWAYS_SAMPLES = 60  # random configurations for the always-colliding self-pair search
_ALWAYS: dict[tuple, list[tuple[str, str]]] = {}


def _always_colliding_pairs(robot: Robot) -> list[tuple[str, str]]:
    """Robot link pairs that collide at every one of ``ALWAYS_SAMPLES`` seeded random group
    configurations (held joints where they are): pairs a MoveIt setup assistant disables. Cached
    per URDF, SRDF, group and held values."""
    key = (str(robot.urdf_path), robot.srdf.path if robot.srdf else None, tuple(robot.joint_names),
           tuple(sorted(robot.fixed_values.items())), robot.disabled_pairs)
    if key not in _ALWAYS:
        from collections import Counter

        from .collision import make_checker
        from .scene.model import Scene

        checker = make_checker(robot, Scene(), "coal", broadphase=False)
        counts: Counter = Counter()
        Q = robot.random_q(np.random.default_rng(0), ALWAYS_SAMPLES)
        for q in Q:
            counts.update({tuple(sorted((c.a, c.b))) for c in checker.contacts(q)})
        _ALWAYS[key] = sorted(k for k, v in counts.items() if v == len(Q))
    return _ALWAYS[key]


def _check_overrides(o: dict[str, Any]) -> None:
    """Types of :meth:`Robot.load` overrides (the RobotSpec fields), as RobotErrors."""
    for k in ("urdf", "srdf", "group", "tip", "home", "name"):
        v = o.get(k)
        if v is not None and not (isinstance(v, str) and v.strip()):
            raise RobotError(f"robot override {k}: expected a non-empty string, got {v!r}")
    fixed = o.get("fixed_joints")
    if fixed is not None and (
        not isinstance(fixed, dict)
        or not all(isinstance(k, str) and isinstance(v, int | float) and not isinstance(v, bool)
                   for k, v in fixed.items())
    ):
        raise RobotError(f"robot override fixed_joints: expected a mapping {{joint: number}}, got {fixed!r}")
    joints = o.get("joints")
    if joints is not None and (
        isinstance(joints, str) or not isinstance(joints, list | tuple) or not joints
        or not all(isinstance(j, str) for j in joints)
    ):
        raise RobotError(f"robot override joints: expected a non-empty list of joint names, got {joints!r}")
    chain = o.get("chain")
    if chain is not None and (
        not isinstance(chain, list | tuple) or len(chain) != 2 or not all(isinstance(x, str) for x in chain)
    ):
        raise RobotError(f"robot override chain: expected (base_link, tip_link), got {chain!r}")


def manipulability_of(J: np.ndarray) -> float:
    """sqrt(det(J J^T)) computed from singular values (robust near singularities)."""
    s = np.linalg.svd(J, compute_uv=False)
    r = min(J.shape)
    return float(np.prod(s[:r]))
