"""A small reader for the parts of MoveIt's SRDF that manipplan uses.

Groups (joints, chains, links and subgroups), group states, end effectors and disabled
collision pairs. Resolution of chains and links into joints needs the kinematic model and is
done by :mod:`manipplan.robot`.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

from .errors import RobotError


@dataclass(frozen=True)
class SrdfGroup:
    name: str
    joints: tuple[str, ...] = ()
    links: tuple[str, ...] = ()
    chains: tuple[tuple[str, str], ...] = ()  # (base_link, tip_link)
    subgroups: tuple[str, ...] = ()


@dataclass(frozen=True)
class Srdf:
    path: str
    groups: dict[str, SrdfGroup] = field(default_factory=dict)
    group_states: dict[str, dict[str, dict[str, float]]] = field(default_factory=dict)  # group -> name -> values
    end_effectors: dict[str, str] = field(default_factory=dict)  # group -> parent link
    disabled_collisions: tuple[tuple[str, str], ...] = ()
    # (name, type, parent_frame, child_link) of each <virtual_joint>
    virtual_joints: tuple[tuple[str, str, str, str], ...] = ()
    # the <end_effector>s as (parent_link, parent_group or "")
    end_effector_links: tuple[tuple[str, str], ...] = ()


def parse_srdf(path: str | Path) -> Srdf:
    """Parse an SRDF file. Raises :class:`RobotError` with the file name on malformed XML."""
    p = Path(path)
    try:
        root = ET.parse(p).getroot()
    except FileNotFoundError as exc:
        raise RobotError(f"SRDF file not found: {p}") from exc
    except OSError as exc:  # a directory, no permission, ...
        raise RobotError(f"cannot read SRDF {p}: {exc}") from exc
    except ET.ParseError as exc:
        raise RobotError(f"SRDF {p} is not valid XML: {exc}") from exc
    if root.tag != "robot":
        raise RobotError(f"SRDF {p}: root element must be <robot>, found <{root.tag}>")

    groups: dict[str, SrdfGroup] = {}
    for g in root.findall("group"):
        name = g.get("name")
        if not name:
            raise RobotError(f"SRDF {p}: a <group> has no name attribute")
        chains = []
        for c in g.findall("chain"):
            base, tip = c.get("base_link"), c.get("tip_link")
            if not base or not tip:
                raise RobotError(f"SRDF {p}: group {name!r} has a <chain> without base_link/tip_link")
            chains.append((base, tip))
        groups[name] = SrdfGroup(
            name=name,
            joints=tuple(j.get("name", "") for j in g.findall("joint")),
            links=tuple(lk.get("name", "") for lk in g.findall("link")),
            chains=tuple(chains),
            subgroups=tuple(s.get("name", "") for s in g.findall("group")),
        )

    states: dict[str, dict[str, dict[str, float]]] = {}
    for s in root.findall("group_state"):
        gname, sname = s.get("group", ""), s.get("name", "")
        values: dict[str, float] = {}
        for j in s.findall("joint"):
            text = j.get("value")
            try:
                x = float(text.split()[0]) if text and text.split() else math.nan
            except ValueError:
                x = math.nan
            if not math.isfinite(x):
                raise RobotError(
                    f"SRDF {p}: group_state {sname!r} joint {j.get('name')!r} has a non-numeric value "
                    f"{text!r}; expected value=\"<number>\" [rad or m]"
                )
            values[j.get("name", "")] = x
        states.setdefault(gname, {})[sname] = values

    ees = {e.get("group", ""): e.get("parent_link", "") for e in root.findall("end_effector")}
    disabled = tuple(
        (d.get("link1", ""), d.get("link2", "")) for d in root.findall("disable_collisions")
    )
    vjs = tuple(
        (v.get("name", ""), v.get("type", "fixed"), v.get("parent_frame", ""), v.get("child_link", ""))
        for v in root.findall("virtual_joint")
    )
    ee_links = tuple(
        (e.get("parent_link", ""), e.get("parent_group", "")) for e in root.findall("end_effector")
    )
    return Srdf(str(p), groups, states, ees, disabled, vjs, ee_links)


def group_joints_direct(srdf: Srdf, group: str, _seen: frozenset[str] = frozenset()) -> list[SrdfGroup]:
    """The group and its subgroups, flattened (chains/links still unresolved)."""
    if group not in srdf.groups:
        raise RobotError(
            f"SRDF {srdf.path} has no group {group!r}; groups: {', '.join(sorted(srdf.groups)) or '(none)'}"
        )
    if group in _seen:
        raise RobotError(f"SRDF {srdf.path}: group {group!r} includes itself")
    g = srdf.groups[group]
    out = [g]
    for sub in g.subgroups:
        out.extend(group_joints_direct(srdf, sub, _seen | {group}))
    return out
