"""The result of a task: one :class:`StageResult` per stage (status, path, timed trajectory, the
world it was planned in) and the combined timeline (joint values, held joints and every object's
pose over time)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from .._arrays import unique_sorted
from ..planning.problem import Status

if TYPE_CHECKING:
    from .spec import TaskSpec
    from .world import WorldState


@dataclass
class StageResult:
    """One stage. ``world`` is the world the stage was planned and validated in (objects attached
    or placed as the task says at that point), ``world_after`` the one it leaves; ``allow`` the
    pairs the stage allowed to touch. Motion stages (move, lin) have ``outcome`` (the pipeline's
    :class:`~manipplan.pipeline.Outcome`), ``path`` and ``trajectory``; a gripper stage keeps
    the arm at rest for ``duration`` while the held joints go from ``held_start`` to
    ``held_end``; attach / detach take no time."""

    index: int
    name: str
    kind: str
    status: Status = Status.TIMEOUT
    message: str = ""
    world: WorldState | None = None
    world_after: WorldState | None = None
    allow: tuple[tuple[str, str], ...] = ()
    q_start: np.ndarray | None = None
    q_end: np.ndarray | None = None
    held_start: dict[str, float] = field(default_factory=dict)
    held_end: dict[str, float] = field(default_factory=dict)
    outcome: Any = None  # pipeline.Outcome (move, lin)
    t_start: float = 0.0  # [s] on the task's timeline
    duration: float = 0.0  # [s]
    ik: dict[str, Any] | None = None  # pose goals: which IK solution was used and why others were not
    line: tuple[np.ndarray, np.ndarray] | None = None  # lin: start and end of the tool's line [m]
    line_frame: str | None = None
    line_deviation: float = math.nan  # [m] largest distance of the timed tool position from the line
    placed: dict[str, Any] = field(default_factory=dict)  # detach: object → world Pose where it was left
    checks: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    timings: dict[str, float] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return self.status is Status.SOLVED

    @property
    def path(self) -> np.ndarray | None:
        o = self.outcome
        return None if o is None or o.plan is None else o.plan.path

    @property
    def trajectory(self) -> Any:  # noqa: ANN401 (timing.Trajectory)
        return None if self.outcome is None else self.outcome.trajectory

    @property
    def t_end(self) -> float:
        return self.t_start + self.duration


@dataclass
class TaskResult:
    """A planned task. ``status`` is SOLVED when every stage is; otherwise the status of the
    stage that failed (``failed_stage``), with ``message`` naming it and why. Stages after a
    failed one are not planned."""

    spec: TaskSpec
    status: Status
    message: str
    stages: list[StageResult]
    joint_names: tuple[str, ...]
    held_names: tuple[str, ...]
    failed_stage: int | None = None
    timings: dict[str, float] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return self.status is Status.SOLVED and all(s.ok for s in self.stages)

    @property
    def duration(self) -> float:
        return self.stages[-1].t_end if self.stages else 0.0

    def stage_at(self, t: float) -> StageResult:
        """The stage running at time ``t`` (the later one at a boundary; attach/detach take no time)."""
        timed = [s for s in self.stages if s.q_start is not None]
        for s in timed:
            if s.t_start <= t < s.t_end:
                return s
        return timed[-1]

    def sample(self, ts: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Joint values (N, dof), held joint values (N, len(held_names)) and the stage index (N,)
        at the times ``ts`` of the combined timeline."""
        ts = np.atleast_1d(np.asarray(ts, dtype=float))
        offsets = self.turn_offsets()
        Q = np.zeros((len(ts), len(self.joint_names)))
        H = np.zeros((len(ts), len(self.held_names)))
        idx = np.zeros(len(ts), dtype=int)
        for i, t in enumerate(ts):
            s = self.stage_at(float(t))
            idx[i] = s.index
            tau = min(max(float(t) - s.t_start, 0.0), s.duration)
            if s.trajectory is not None:
                Q[i] = s.trajectory.sample(tau)[0]
            else:
                Q[i] = s.q_start if s.q_start is not None else np.nan
            Q[i] += offsets.get(s.index, 0.0)
            u = tau / s.duration if s.duration > 0 else 1.0
            for j, n in enumerate(self.held_names):
                a, b = s.held_start.get(n, math.nan), s.held_end.get(n, math.nan)
                H[i, j] = (1 - u) * a + u * b
        return Q, H, idx

    def turn_offsets(self) -> dict[int, np.ndarray]:
        """Per stage index, the whole turns (2πk, continuous joints only) added to its joint
        values on the combined timeline. A stage ends where its trajectory ends (a continuous
        joint may have gone past ±π) and the next one starts from the wrapped value; the
        timeline adds these offsets so that it is continuous across stage boundaries."""
        timed = [s for s in self.stages if s.q_start is not None]
        robot = next((s.world.robot for s in timed if s.world is not None), None)
        if robot is None or not bool(np.any(robot.continuous)):
            return {}
        cont = np.asarray(robot.continuous, dtype=bool)
        out: dict[int, np.ndarray] = {}
        prev_end: np.ndarray | None = None  # on the timeline
        for s in timed:
            traj = s.trajectory
            q0 = np.asarray(traj.sample(0.0)[0] if traj is not None else s.q_start, dtype=float)
            q1 = np.asarray(traj.sample(traj.duration)[0] if traj is not None else s.q_start, dtype=float)
            off = np.zeros(len(q0))
            if prev_end is not None:
                off[cont] = 2 * math.pi * np.round((prev_end[cont] - q0[cont]) / (2 * math.pi))
            out[s.index] = off
            prev_end = q1 + off
        return out

    def object_poses(self, ts: np.ndarray) -> dict[str, np.ndarray]:
        """World pose (N, 4, 4) of every object of the task at the times ``ts``: carried ones
        move with their link, placed ones stay where they were left."""
        ts = np.atleast_1d(np.asarray(ts, dtype=float))
        Q, _, idx = self.sample(ts)
        names: list[str] = []
        for s in self.stages:
            if s.world is not None:
                names += [n for n in s.world.object_names() if n not in names]
        out = {n: np.zeros((len(ts), 4, 4)) for n in names}
        by_index = {s.index: s for s in self.stages}
        for i in range(len(ts)):
            w = by_index[int(idx[i])].world
            assert w is not None
            for n in names:
                out[n][i] = w.object_pose(n, Q[i])
        return out

    def timeline(self, rate_hz: float = 100.0) -> np.ndarray:
        """Sample times of the combined timeline at ``rate_hz`` (with every stage boundary)."""
        n = max(2, int(math.ceil(self.duration * rate_hz)) + 1)
        ts = np.linspace(0.0, self.duration, n)
        bounds = [s.t_start for s in self.stages] + [self.duration]
        return unique_sorted(np.concatenate([ts, bounds]))
