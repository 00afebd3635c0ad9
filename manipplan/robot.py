"""Robot: a Pinocchio model with its collision geometry, a planning group, limits and states.

Coordinates. A planning group has ``dof`` joints; a *group configuration* ``q`` is one number per
group joint, in :attr:`Robot.joint_names` order (an angle for a continuous joint, even though
Pinocchio stores cos/sin for it). Every other joint is held at a fixed value
(:attr:`Robot.fixed_values`). :meth:`Robot.to_pin` maps ``q`` to Pinocchio's full configuration.

All frames are expressed in the world frame (the URDF root). Jacobians are world-aligned
(``pin.LOCAL_WORLD_ALIGNED``): rows are [v_x, v_y, v_z, w_x, w_y, w_z] of the frame origin.

This module builds the robot (limits, held joints, named states, collision pairs) and reads
robot states; the rest lives beside it: :mod:`manipplan.robot_joints` (mimic couplings, one
joint's kind and limits), :mod:`manipplan.robot_kinematics` (configuration maps,
FK, Jacobians, dynamics), :mod:`manipplan.robot_groups` (SRDF group resolution, tips),
:mod:`manipplan.robot_types`, :mod:`manipplan.robot_files` (URDF/SRDF loading, ``package://``).
Every public name stays importable from here.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping
from dataclasses import replace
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
from .robot_groups import RobotGroups
from .robot_joints import check_limit_names, joint_info, mimic_joints
from .robot_kinematics import RobotKinematics, manipulability_of  # noqa: F401  (re-exported)
from .robot_types import JointInfo, JointValues, _choices  # noqa: F401  (re-exported)
from .srdf import Srdf

if TYPE_CHECKING:
    import pinocchio as pin

log = logging.getLogger(__name__)


class Robot(RobotKinematics, RobotGroups):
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
        self.model_source: pin.Model | None = None  # the loaded model `model` copies (from_spec)
        self.data = model.createData()
        self.collision_model = collision_model
        self.srdf = srdf
        self.urdf_path = urdf_path
        self._pin = pin
        self._frame_ids: dict[str, int] = {}
        # what a report should say about this model (defaults used, pairs disabled)
        self.notes: list[str] = []

        movable = self._read_model_joints()
        infos = self._read_group(movable)
        self._set_limits(infos, movable)
        self._hold_other_joints(infos, movable)
        self._set_tips()
        self._read_named_states()
        self._read_collision_pairs()

    # ------------------------------------------------------------------ the steps of __init__
    def _read_model_joints(self) -> list[str]:
        """URDF facts, mimic joints, frame names and MoveIt's planning frame; returns the movable
        (non-mimic) joints."""
        model, srdf = self.model, self.srdf
        self.urdf = urdf_facts(str(self.urdf_path))
        # follower -> (leader, multiplier, offset)
        self.mimic: dict[str, tuple[str, float, float]] = mimic_joints(model, self.urdf.mimic, self.urdf_path)
        movable = [model.names[j] for j in range(1, model.njoints) if model.names[j] not in self.mimic]
        self.all_joint_names: list[str] = movable
        self.frame_names = [f.name for f in model.frames]  # frame_id() needs it for its messages
        # MoveIt's planning frame: the SRDF virtual joint's parent frame, else the URDF root link
        # (Pinocchio's world frame is the root link's frame in both cases)
        self.root_link = self.urdf.root_link
        vj = srdf.virtual_joints[0] if srdf is not None and srdf.virtual_joints else None
        self.planning_frame = vj[2] if vj and vj[2] else self.root_link
        self.virtual_joint_type = vj[1] if vj else None
        return movable

    def _read_group(self, movable: list[str]) -> list[JointInfo]:
        """The planning group's joints (SRDF group, chain or joint list) with their kinds and
        limits; a group without movable joints is a RobotError."""
        spec = self.spec
        group_joints = self._resolve_group(spec, self.srdf, movable)
        if not group_joints:
            if not movable:
                raise RobotError(
                    f"robot {self.name!r}: the URDF {self.urdf_path} has no movable joints (only fixed ones); "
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
            info, defaulted = joint_info(self.model, spec, jn)
            infos.append(info)
            if defaulted:
                acc_defaulted.append(jn)
        check_limit_names(spec, "acceleration_limits", spec.acceleration_limits, movable)
        if acc_defaulted:
            self.notes.append(
                f"acceleration limits: URDFs carry none; {', '.join(acc_defaulted)} use the default "
                f"{DEFAULT_ACCELERATION_LIMIT:g} rad/s^2 (or m/s^2); set acceleration_limits in a robot config "
                "to change it"
            )
        return infos

    def _set_limits(self, infos: list[JointInfo], movable: list[str]) -> None:
        """The group's joint table, limit arrays and the index maps into Pinocchio's q and v."""
        model, spec = self.model, self.spec
        self.joints: tuple[JointInfo, ...] = tuple(infos)
        self.joint_names: list[str] = [j.name for j in infos]
        self.dof = len(infos)
        self.lower = np.array([j.lower for j in infos])
        self.upper = np.array([j.upper for j in infos])
        self.continuous = np.array([j.continuous for j in infos], dtype=bool)
        self._any_continuous = bool(self.continuous.any())
        self.velocity_limits = np.array([j.velocity for j in infos])  # [rad/s]
        self.acceleration_limits = np.array([j.acceleration for j in infos])  # [rad/s^2]
        self.effort_limits = np.array([j.effort for j in infos])  # [N m]
        check_limit_names(spec, "jerk_limits", spec.jerk_limits, movable)
        # [rad/s^3] for jerk-limited timing; joints the config does not name get the default
        self.jerk_limits = np.array([spec.jerk_limits.get(j.name, DEFAULT_JERK_LIMIT) for j in infos])
        self._idx_v = np.array([j.idx_v for j in infos], dtype=int)
        self._scalar = np.array([not j.continuous or model.joints[model.getJointId(j.name)].nq == 1 for j in infos])
        self._iq_scalar = np.array([j.idx_q for j, s in zip(infos, self._scalar, strict=True) if s], dtype=int)
        self._g_scalar = np.flatnonzero(self._scalar)
        self._iq_cont = np.array([j.idx_q for j, s in zip(infos, self._scalar, strict=True) if not s], dtype=int)
        self._g_cont = np.flatnonzero(~self._scalar)

    def _hold_other_joints(self, infos: list[JointInfo], movable: list[str]) -> None:
        """Non-group joints: held fixed. Default: zero clamped into the limits, then the SRDF's
        group states (the first that names the joint), then the config's home and fixed values."""
        model, spec, srdf = self.model, self.spec, self.srdf
        self.fixed_joint_names = [n for n in movable if n not in set(self.joint_names)]
        q_ref = self._pin.neutral(model)
        for jid in range(1, model.njoints):
            jm = model.joints[jid]
            if jm.nq == 1:
                lo, hi = model.lowerPositionLimit[jm.idx_q], model.upperPositionLimit[jm.idx_q]
                q_ref[jm.idx_q] = min(max(0.0, lo), hi) if lo <= hi else 0.0
        self._q_ref = q_ref
        self._setup_mimic(model, infos)
        self.fixed_values: dict[str, float] = {}
        # bumped by every change of a held (non-group) joint value: checkers that bake the held
        # values into their tables compare it and rebuild them
        self.held_version = 0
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

    def _set_tips(self) -> None:
        """The tip frame (pose goals, FK, manipulability) and, for a group of several chains (both
        arms), one tip per chain."""
        tips = self._group_tips(self.srdf, self.spec)
        tip = self.spec.tip or (tips[0] if tips else self._default_tip(self.srdf, self.spec))
        self.tip_frame = tip
        self.frame_id(tip)  # validates
        self.tip_frames: list[str] = [tip] + [t for t in tips if t != tip]
        for t in self.tip_frames:
            self.frame_id(t)

    def _read_named_states(self) -> None:
        """Named states: SRDF group states of this group (or any group whose joints are ours), then
        the config's; the config's home must be one of them."""
        spec, srdf = self.spec, self.srdf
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

    def _read_collision_pairs(self) -> None:
        """Collision-geometry link names and the disabled pairs (SRDF, then config), each naming
        links of the URDF."""
        model, spec, srdf = self.model, self.spec, self.srdf
        self.link_names = [f.name for f in model.frames if f.type == self._pin.FrameType.BODY]
        self.geometry_links = [model.frames[g.parentFrame].name for g in self.collision_model.geometryObjects]
        disabled = set()
        pairs = list(srdf.disabled_collisions if srdf else ()) + list(spec.disabled_collisions)
        links = set(self.link_names)
        for a, b in pairs:
            for ln in (a, b):
                if ln not in links:
                    src = spec.source if (a, b) in spec.disabled_collisions else (srdf.path if srdf else "?")
                    raise RobotError(
                        f"{src}: disabled collision pair ({a}, {b}) names link {ln!r}, which the URDF "
                        f"{self.urdf_path} lacks." + _choices(ln, sorted(links))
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
        # shared by the robots of one URDF: what depends on the kinematic tree alone (not on the
        # inertias, which payloads change) is kept per source model
        robot.model_source = model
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
        self.held_version += 1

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
