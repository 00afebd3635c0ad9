"""The stages that change the world with the arm at rest: ``attach`` / ``detach`` (the object
moves with its link from then on, or stays where it was left; the state after it is checked with
the next moving stage's allowed pairs) and ``gripper`` (the held joints swept to their new values
at ≤ 1 mm / 0.01 rad steps, each checked). Part of :mod:`manipplan.task.plan`."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from ..planning.problem import Status
from .result import StageResult
from .stages import AttachStage, DetachStage, GripperStage, LinStage, MoveStage
from .world import WorldState

if TYPE_CHECKING:
    from .plan import _Ctx

#: finger sweep of a gripper stage: largest step between checked values (prismatic [m], revolute [rad])
GRIPPER_STEP_M = 0.001
GRIPPER_STEP_RAD = 0.01


def _next_allow(ctx: _Ctx, k: int) -> tuple[tuple[str, str], ...]:
    """The allowed pairs of the next stage that moves something (a state left by attach/detach is
    checked as that stage will start)."""
    for st in ctx.spec.stages[k + 1:]:
        if isinstance(st, MoveStage | LinStage | GripperStage):
            return tuple(st.allow)
    return ()


def _run_attach_detach(ctx: _Ctx, k: int, st: AttachStage | DetachStage, world: WorldState, q: np.ndarray,
                       sr: StageResult) -> StageResult:
    if isinstance(st, AttachStage):
        link = st.link or ctx.tool
        if link not in world.robot.link_names:
            sr.status, sr.message = Status.INVALID_GOAL, (
                f"attach: the tool frame {link!r} is not a link of robot {world.robot.name!r}; give link:")
            return sr
        after = world.attach(st.object, link, st.touch_links, q, st.payload)
        what = f"after attaching {st.object!r} to {link}"
    else:
        after = world.detach(st.object, q)
        sr.placed[st.object] = after.obstacle(st.object).pose  # type: ignore[union-attr]
        what = f"after detaching {st.object!r}"
    allow = _next_allow(ctx, k)
    chk = after.checker(allow)
    sr.q_end, sr.world_after = q.copy(), after
    if not chk.is_valid(q):
        sr.status = Status.INVALID_START
        sr.message = (f"{what}, the robot state collides: {chk.explain(q)} (if that is a support surface or a "
                      "finger, allow the pair on the next stage: allow: [[object, other]], or add it to touch_links)")
        return sr
    sr.status = Status.SOLVED
    sr.checks.append(f"state after the stage: {chk.backend} (with the next stage's allowed pairs)")
    return sr


def _gripper_sweep(world: WorldState, values: dict[str, float]) -> list[dict[str, float]]:
    """Held-joint values from the current ones to ``values`` at ≤ 1 mm / 0.01 rad steps (the last is ``values``)."""
    r = world.robot
    now = {j: r.fixed_values.get(j, 0.0) for j in values}
    n = 1
    for j, v in values.items():
        kind = r.model.joints[r.model.getJointId(j)].shortname()  # JointModelPX / PY / PZ / PrismaticUnaligned
        prismatic = kind.startswith("JointModelP") and not kind.startswith("JointModelPlanar")
        step = GRIPPER_STEP_M if prismatic else GRIPPER_STEP_RAD
        n = max(n, int(math.ceil(abs(v - now[j]) / step)))
    return [{j: now[j] + (v - now[j]) * (i / n) for j, v in values.items()} for i in range(1, n + 1)]


def check_gripper(world: WorldState, q: np.ndarray, values: dict[str, float], allow: tuple[tuple[str, str], ...],
                  backend: str = "coal") -> tuple[bool, str, WorldState]:
    """Every held-joint value of the sweep to ``values`` collision-free with the arm at ``q``:
    (ok, why not, the world with the final values). One private robot whose held joints are
    set per sample (``Robot.set_fixed_joints``) and one full-model checker of it (``coal-plain``
    or ``fcl``: both evaluate the robot's current held values at every query)."""
    from ..collision import make_checker

    after = world.with_held(values)
    probe = world.robot.with_fixed_joints({})  # a private copy: its held values change below
    chk = make_checker(probe, world.scene(allow), "coal-plain" if backend == "coal" else backend)
    for vals in _gripper_sweep(world, values):
        probe.set_fixed_joints(vals)
        if not chk.is_valid(q):
            shown = ", ".join(f"{j} = {v:.4f}" for j, v in vals.items())
            return False, f"the gripper collides at {shown}: {chk.explain(q)}", after
    return True, "", after


def _run_gripper(ctx: _Ctx, st: GripperStage, world: WorldState, q: np.ndarray, sr: StageResult) -> StageResult:
    backends = ["coal"] + (["fcl"] if ctx.options.independent_check else [])
    for b in backends:
        ok, why, after = check_gripper(world, q, st.joints, sr.allow, b)
        if not ok:
            sr.status, sr.message = Status.INVALID_PATH, why
            return sr
    n = len(_gripper_sweep(world, st.joints))
    sr.checks.append(f"gripper sweep: {', '.join(backends)} at {n} held-joint values (≤ 1 mm / 0.01 rad apart)")
    sr.world_after, sr.q_end, sr.duration = after, q.copy(), st.duration
    sr.held_end = dict(after.robot.fixed_values)
    sr.status = Status.SOLVED
    return sr
