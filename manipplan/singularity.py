"""Kinematic singularity analysis along a trajectory (robot-agnostic).

Everything takes a ``jacobian_fn(q) -> J`` returning the (6, n) world-aligned Jacobian of the
tool frame (rows: linear x y z [m/rad], angular x y z [rad/rad]); with Pinocchio that is
``pin.computeFrameJacobian(model, data, q, frame_id, pin.LOCAL_WORLD_ALIGNED)``. ``task_rows``
selects rows (e.g. ``(0, 1, 5)`` for a planar arm). With the k = min(rows, n) largest singular
values sigma_1 >= ... >= sigma_k of J:

* Yoshikawa manipulability ``w = sqrt(det(J J^T)) = sigma_1 ... sigma_k`` (for rows <= n),
* ``sigma_min = sigma_k`` and the condition number ``sigma_1 / sigma_k``,
* the *null direction*: the right singular vector v_k of sigma_k, the unit joint-velocity
  direction that moves the tool least. Its squared components (they sum to 1) are each joint's
  *share* of the lost mobility; joints with ``share >= SingularityOptions.joint_share`` are
  reported as implicated.

The singularity type is a heuristic on the null direction at the worst sample, given which
joints form the shoulder, the elbow and the wrist (:class:`ArmStructure`; the default for n >= 6
is: wrist = last 3 joints, elbow = the joint before them, shoulder = the rest):

1. ``"elbow"``: the elbow joint has the largest component (arm stretched or folded: the elbow
   is what cannot help; e.g. the planar null vector ~ (l2, -(l1 + l2), l1)),
2. ``"wrist"``: the wrist joints hold >= 60 % of the share and the first joint < 10 % (two wrist
   axes aligned: they counter-rotate, nothing else moves),
3. ``"shoulder"``: the first joint holds >= 10 % of the share (the wrist centre on the first
   axis: turning it only re-orients the tool, which the wrist can undo),
4. otherwise ``"unknown"``.

The label is given only when a threshold is crossed (else ``"none"``). Checked on the UR5 of
example-robot-data: q5 = 0 gives "wrist" (shares wrist_1 59 %, wrist_3 39 %), q3 = 0 gives
"elbow" (elbow 67 %), and a numerically found singular pose with q3, q5 away from 0 gives
"shoulder" (pan 40 %, wrist 58 %). The Panda's offsets keep it away from exact singularities.

Units mix metres and radians, so ``w`` thresholds are robot-specific; the *score* is scale-free:
the worst inverse condition number ``sigma_min / sigma_max`` along the trajectory, in [0, 1]
(0 = singular, 1 = isotropic).
"""

from __future__ import annotations

import enum
import math
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from manipplan.errors import ManipplanError

__all__ = [
    "ArmStructure",
    "SingularityError",
    "SingularityPolicy",
    "SingularityStatus",
    "SingularityOptions",
    "ManipulabilityProfile",
    "SingularityReport",
    "SingularityResult",
    "manipulability_profile",
    "singularity_report",
    "filter_trajectory",
    "classify_null_direction",
]

JacobianFn = Callable[[np.ndarray], np.ndarray]


class SingularityError(ManipplanError):
    """Bad input to the singularity analysis (shapes, non-finite Jacobians, bad options)."""


class SingularityPolicy(enum.Enum):
    """What :func:`filter_trajectory` does when a threshold is crossed."""

    WARN = "warn"  # status WARNED: use the trajectory, but say so
    REJECT = "reject"  # status REJECTED: do not execute it
    REPLAN = "replan"  # status REJECTED and the caller should plan again (``result.replan``)


class SingularityStatus(enum.Enum):
    """Outcome of :func:`filter_trajectory`."""

    OK = "ok"
    WARNED = "warned"
    REJECTED = "rejected"


@dataclass(frozen=True, kw_only=True)
class ArmStructure:
    """Which joint indices form the shoulder, the elbow and the wrist."""

    shoulder: tuple[int, ...]
    elbow: int
    wrist: tuple[int, ...]

    @staticmethod
    def default(n: int) -> ArmStructure | None:
        """wrist = last 3, elbow = the joint before, shoulder = the rest (n >= 6); else None."""
        if n < 6:
            return None
        return ArmStructure(shoulder=tuple(range(n - 4)), elbow=n - 4, wrist=(n - 3, n - 2, n - 1))

    def check(self, n: int) -> None:
        """Raise :class:`SingularityError` if an index is out of range for n joints."""
        for j in (*self.shoulder, self.elbow, *self.wrist):
            if not 0 <= j < n:
                raise SingularityError(f"ArmStructure joint index {j} out of range for {n} joints")


@dataclass(frozen=True, kw_only=True)
class SingularityOptions:
    """Thresholds and policy of :func:`filter_trajectory` (validated on construction)."""

    policy: SingularityPolicy = SingularityPolicy.WARN
    min_manipulability: float = 1e-3  # w below this crosses the threshold (robot-specific units)
    min_sigma: float = 1e-2  # sigma_min below this crosses the threshold
    joint_share: float = 0.15  # a joint with v_k[j]**2 >= this is "implicated"
    structure: ArmStructure | None = None  # None: ArmStructure.default(n)
    task_rows: tuple[int, ...] | None = None  # rows of J to use; None: all

    def __post_init__(self) -> None:
        if not isinstance(self.policy, SingularityPolicy):
            raise SingularityError(
                f"policy must be a SingularityPolicy ({[p.value for p in SingularityPolicy]}), "
                f"got {self.policy!r}"
            )
        for name in ("min_manipulability", "min_sigma"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v >= 0):
                raise SingularityError(
                    f"SingularityOptions.{name} must be a finite number >= 0, got {v!r}"
                )
        if not (isinstance(self.joint_share, int | float) and 0 < self.joint_share <= 1):
            raise SingularityError(
                f"SingularityOptions.joint_share must be in (0, 1], got {self.joint_share!r}"
            )


@dataclass(frozen=True, eq=False, init=False)
class ManipulabilityProfile:
    """Per-sample manipulability measures, (M,) or (M, n) arrays.

    ``null_direction`` (M, n), the unit right singular vector of ``sigma_min`` at each sample, is
    given, or computed on first use from ``jacobians(Q (k, n)) -> (k, m, n)``, the Jacobians the
    values came from (evaluated again then, rather than kept: six times the samples' size): a
    report needs it at one sample (:meth:`null_direction_at`), and the eigenvectors cost twice the
    values."""

    joint_names: tuple[str, ...]
    t: np.ndarray | None  # [s] sample times (None for bare configuration samples)
    q: np.ndarray  # (M, n)
    manipulability: np.ndarray  # (M,) Yoshikawa w
    sigma_min: np.ndarray  # (M,)
    sigma_max: np.ndarray  # (M,)
    _null: np.ndarray | None = field(default=None, init=False, repr=False)  # null_direction, once computed
    _jacobians: Callable[[np.ndarray], np.ndarray] | None = field(default=None, init=False, repr=False)

    def __init__(self, joint_names: tuple[str, ...], t: np.ndarray | None, q: np.ndarray,
                 manipulability: np.ndarray, sigma_min: np.ndarray, sigma_max: np.ndarray,
                 null_direction: np.ndarray | None = None, *,
                 jacobians: Callable[[np.ndarray], np.ndarray] | None = None) -> None:
        if null_direction is None and jacobians is None:
            raise ValueError("ManipulabilityProfile needs null_direction or the samples' jacobians")
        for k, v in (("joint_names", joint_names), ("t", t), ("q", q), ("manipulability", manipulability),
                     ("sigma_min", sigma_min), ("sigma_max", sigma_max), ("_null", null_direction),
                     ("_jacobians", jacobians)):
            object.__setattr__(self, k, v)

    @property
    def null_direction(self) -> np.ndarray:
        """(M, n) unit right singular vector of sigma_min at each sample (sign: its largest entry
        positive)."""
        if self._null is None:
            object.__setattr__(self, "_null", _null_directions(self._jacobians(self.q)))  # type: ignore[misc]
        return self._null  # type: ignore[return-value]

    def null_direction_at(self, i: int) -> np.ndarray:
        """(n,) :attr:`null_direction` of sample ``i`` (only that sample's, if not computed yet)."""
        if self._null is not None:
            return self._null[i]  # type: ignore[no-any-return]
        i = range(len(self.manipulability))[i]  # a negative index, as numpy's; IndexError past the end
        return _null_directions(self._jacobians(self.q[i:i + 1]))[0]  # type: ignore[misc]

    @property
    def condition(self) -> np.ndarray:
        """(M,) condition number sigma_max / sigma_min (inf at a singularity)."""
        with np.errstate(divide="ignore"):
            return np.where(self.sigma_min > 0, self.sigma_max / self.sigma_min, np.inf)

    def __len__(self) -> int:
        return len(self.manipulability)


def _samples(
    traj_or_q: Any, rate_hz: float, joint_names: Sequence[str] | None
) -> tuple[np.ndarray | None, np.ndarray, tuple[str, ...]]:
    if hasattr(traj_or_q, "sample_uniform"):
        t, q, _, _ = traj_or_q.sample_uniform(rate_hz)
        names = tuple(joint_names) if joint_names is not None else tuple(traj_or_q.joint_names)
    else:
        t = None
        q = np.asarray(traj_or_q, dtype=float)
        if q.ndim == 1:
            q = q[None, :]
        names = (
            tuple(joint_names)
            if joint_names is not None
            else tuple(f"j{i}" for i in range(q.shape[-1]))
        )
    if q.ndim != 2 or len(q) == 0:
        raise SingularityError(
            f"need (M, n) configuration samples with M >= 1, got shape {q.shape}"
        )
    if q.shape[1] != len(names):
        raise SingularityError(f"{len(names)} joint names for samples with {q.shape[1]} joints")
    if not np.all(np.isfinite(q)):
        raise SingularityError("configuration samples contain NaN or inf")
    return t, q, names


def manipulability_profile(
    traj_or_q: Any,
    jacobian_fn: JacobianFn,
    *,
    joint_names: Sequence[str] | None = None,
    rate_hz: float = 100.0,
    task_rows: Sequence[int] | None = None,
    jacobians_fn: Callable[[np.ndarray], np.ndarray] | None = None,
) -> ManipulabilityProfile:
    """Manipulability, sigma_min and null direction at each sample.

    ``traj_or_q`` is a timed trajectory (anything with ``sample_uniform(rate_hz)`` and
    ``joint_names``; sampled at ``rate_hz``) or an (M, n) array of configurations.
    ``jacobians_fn(q (M, n)) -> (M, m, n)``, when given, replaces the per-sample ``jacobian_fn``
    calls (the same Jacobians, e.g. :func:`robot_jacobians`).
    """
    t, q, names = _samples(traj_or_q, rate_hz, joint_names)
    n = q.shape[1]

    def jacobians_of(Q: np.ndarray) -> np.ndarray:
        """(M, m, n) Jacobians (the task rows) of the rows of Q, checked."""
        jac = []
        if jacobians_fn is not None:  # all samples in one call
            try:
                batch = np.asarray(jacobians_fn(Q), dtype=float)
            except Exception as exc:
                raise SingularityError(f"jacobians_fn(q (M, n)) failed: {exc}") from exc
            if batch.ndim != 3 or len(batch) != len(Q) or batch.shape[2] != n:
                raise SingularityError(f"jacobians_fn must return {len(Q)} (m, {n}) Jacobians")
        for k in range(len(Q) if jacobians_fn is None else 0):
            try:
                J = np.asarray(jacobian_fn(Q[k]), dtype=float)
            except Exception as exc:
                raise SingularityError(f"jacobian_fn(q) failed at sample {k}: {exc}") from exc
            if J.ndim != 2 or J.shape[1] != n:
                raise SingularityError(
                    f"jacobian_fn(q) must return an (m, {n}) array, got shape {J.shape}"
                )
            jac.append(J)
        Js = batch if jacobians_fn is not None else np.stack(jac)
        if task_rows is not None:
            rows = list(task_rows)
            if not rows or any(not 0 <= r < Js.shape[1] for r in rows):
                raise SingularityError(
                    f"task_rows {rows} out of range for a Jacobian with {Js.shape[1]} rows"
                )
            Js = Js[:, rows, :]
        if not np.all(np.isfinite(Js)):
            raise SingularityError("jacobian_fn returned non-finite values")
        return Js  # type: ignore[no-any-return]

    s = _singular_values(jacobians_of(q))
    return ManipulabilityProfile(
        joint_names=names,
        t=t,
        q=q,
        manipulability=np.prod(s, axis=1),
        sigma_min=s[:, -1].copy(),
        sigma_max=s[:, 0].copy(),
        jacobians=jacobians_of,
    )


def _weak(s: np.ndarray) -> np.ndarray:
    """Samples whose smallest singular value is below 1e-6 of the largest (see
    :func:`_singular_values_and_null`)."""
    return s[:, -1] < 1e-6 * np.maximum(s[:, 0], 1e-300)  # type: ignore[no-any-return]


def _singular_values(Js: np.ndarray) -> np.ndarray:
    """The singular values of :func:`_singular_values_and_null`, (M, k) descending, without the
    null directions: the eigenvalues of ``J J^T`` alone (``eigvalsh``, about half of ``eigh``'s
    time), the SVD where m > n or for the weak samples."""
    M, m, n = Js.shape
    if m > n or M == 0:
        return _singular_values_and_null(Js)[0]
    lam = _jjt_eigenvalues(Js)  # ascending
    s = np.sqrt(np.maximum(lam[:, ::-1], 0.0))
    weak = _weak(s)
    if weak.any():
        s[weak] = np.linalg.svd(Js[weak], compute_uv=False)[:, : min(m, n)]
    return s  # type: ignore[no-any-return]


_EIG_PER_THREAD = 200  # matrices: ~2.5 us each on one thread; another thread costs ~50 us
_EIG_MAX_THREADS = 4


def _jjt_eigenvalues(Js: np.ndarray) -> np.ndarray:
    """(M, m) eigenvalues of ``J J^T`` of each Jacobian, ascending: the compiled library's when it
    is loaded (Eigen's symmetric solver; a long trajectory's rows split between threads), else
    (or with ``MANIPPLAN_NATIVE_EIG=0``) ``numpy.linalg.eigvalsh``; the same to round-off."""
    from ._arrays import batch_threads
    from .collision import native

    lam = None  # jjt_eigenvalues answers None without the library
    if os.environ.get("MANIPPLAN_NATIVE_EIG", "").strip() != "0":
        lam = native.jjt_eigenvalues(Js, batch_threads(len(Js), _EIG_PER_THREAD, _EIG_MAX_THREADS))
    return lam if lam is not None else np.linalg.eigvalsh(Js @ Js.transpose(0, 2, 1))


def _null_directions(Js: np.ndarray) -> np.ndarray:
    """(M, n) unit right singular vector of the k-th singular value of each Jacobian (see
    :func:`_singular_values_and_null`), its largest entry made positive."""
    _s, v = _singular_values_and_null(Js)
    big = np.argmax(np.abs(v), axis=1)
    sign = np.sign(v[np.arange(len(v)), big])
    return v * np.where(sign == 0, 1.0, sign)[:, None]  # type: ignore[no-any-return]


def _singular_values_and_null(Js: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(s, v)``: the k = min(m, n) singular values of each (m, n) Jacobian, descending (M, k),
    and the right singular vector of the k-th (M, n; sign arbitrary).

    For m <= n from the symmetric eigenproblem of ``J J^T`` (m x m; about half the time of
    ``np.linalg.svd`` of the batch): ``s = sqrt(eigenvalues)``, ``v = J^T u / s_k``. Its
    absolute error in ``s`` is ~1e-16 ``s_max^2 / s``; the samples with ``s_k < 1e-6 s_max``
    (where that error would show, and ``v`` would lose digits) and the case m > n go through the
    SVD."""
    M, m, n = Js.shape
    k = min(m, n)

    def by_svd(J: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        _, s_, vt = np.linalg.svd(J)  # s: (M, k) descending; vt: (M, n, n)
        return s_[:, :k], vt[:, k - 1, :]

    if m > n or M == 0:
        return by_svd(Js)
    lam, U = np.linalg.eigh(Js @ Js.transpose(0, 2, 1))  # ascending
    s = np.sqrt(np.maximum(lam[:, ::-1], 0.0))
    weak = _weak(s)
    with np.errstate(divide="ignore", invalid="ignore"):
        v = np.einsum("mij,mi->mj", Js, U[:, :, 0]) / s[:, -1:]
    if weak.any():
        s[weak], v[weak] = by_svd(Js[weak])
    return s, v


def classify_null_direction(v: np.ndarray, structure: ArmStructure | None) -> str:
    """Singularity type from a unit null direction (see the module docstring for the rules)."""
    if structure is None:
        return "unknown"
    share = np.asarray(v, dtype=float) ** 2
    share = share / max(float(share.sum()), 1e-300)
    structure.check(len(share))
    if int(np.argmax(share)) == structure.elbow:
        return "elbow"
    first = structure.shoulder[0] if structure.shoulder else 0
    wrist_share = float(share[list(structure.wrist)].sum())
    if wrist_share >= 0.6 and share[first] < 0.1:
        return "wrist"
    if share[first] >= 0.1:
        return "shoulder"
    return "unknown"


@dataclass(frozen=True, eq=False)
class SingularityReport:
    """The worst point of a manipulability profile and what it means."""

    joint_names: tuple[str, ...]
    n_samples: int
    min_manipulability: float
    min_index: int  # sample index of the minimum of w
    min_time: float | None  # [s] time of that sample (None for bare samples)
    q_at_min: np.ndarray  # (n,)
    sigma_min: float  # smallest sigma_min over the profile
    sigma_min_index: int
    max_condition: float
    joint_shares: dict[str, float]  # share of each joint in the null direction at min w
    implicated_joints: tuple[str, ...]  # share >= options.joint_share, largest first
    kind: str  # "wrist" | "elbow" | "shoulder" | "unknown"; "none" when no threshold is crossed
    score: float  # worst sigma_min / sigma_max in [0, 1] (0 = singular)
    below_threshold: bool  # w < min_manipulability or sigma_min < min_sigma somewhere
    samples_below: int  # how many samples crossed a threshold
    first_below_index: int | None

    def describe(self) -> str:
        """One line with the evidence."""
        where = (
            f"t={self.min_time:.3f} s" if self.min_time is not None else f"sample {self.min_index}"
        )
        joints = ", ".join(
            f"{j} ({100 * self.joint_shares[j]:.0f} %)" for j in self.implicated_joints
        )
        return (
            f"min manipulability {self.min_manipulability:.3g} at {where} "
            f"(sigma_min {self.sigma_min:.3g}, score {self.score:.3f}); "
            f"{self.kind} singularity, implicated joints: {joints or 'none'}"
        )


def singularity_report(
    profile: ManipulabilityProfile, options: SingularityOptions | None = None
) -> SingularityReport:
    """Summarize a :class:`ManipulabilityProfile` against the thresholds in ``options``."""
    opts = SingularityOptions() if options is None else options
    names = profile.joint_names
    n = len(names)
    structure = opts.structure if opts.structure is not None else ArmStructure.default(n)
    if structure is not None:
        structure.check(n)
    w = profile.manipulability
    i = int(np.argmin(w))
    j = int(np.argmin(profile.sigma_min))
    v = profile.null_direction_at(i)
    share = v**2 / max(float(np.sum(v**2)), 1e-300)
    shares = {names[k]: float(share[k]) for k in range(n)}
    order = np.argsort(-share)
    implicated = tuple(names[k] for k in order if share[k] >= opts.joint_share)
    below = (w < opts.min_manipulability) | (profile.sigma_min < opts.min_sigma)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv_cond = np.where(profile.sigma_max > 0, profile.sigma_min / profile.sigma_max, 0.0)
    return SingularityReport(
        joint_names=names,
        n_samples=len(w),
        min_manipulability=float(w[i]),
        min_index=i,
        min_time=None if profile.t is None else float(profile.t[i]),
        q_at_min=profile.q[i].copy(),
        sigma_min=float(profile.sigma_min[j]),
        sigma_min_index=j,
        max_condition=float(np.max(profile.condition)),
        joint_shares=shares,
        implicated_joints=implicated,
        kind=classify_null_direction(v, structure) if below.any() else "none",
        score=float(np.clip(np.min(inv_cond), 0.0, 1.0)),
        below_threshold=bool(below.any()),
        samples_below=int(below.sum()),
        first_below_index=int(np.flatnonzero(below)[0]) if below.any() else None,
    )


@dataclass(frozen=True, eq=False)
class SingularityResult:
    """What :func:`filter_trajectory` decided, and why."""

    status: SingularityStatus
    policy: SingularityPolicy
    report: SingularityReport
    profile: ManipulabilityProfile
    message: str

    @property
    def replan(self) -> bool:
        """True when the policy is REPLAN and the trajectory was rejected."""
        return self.policy is SingularityPolicy.REPLAN and self.status is SingularityStatus.REJECTED

    @property
    def ok(self) -> bool:
        """True when the trajectory may be executed (status OK or WARNED)."""
        return self.status is not SingularityStatus.REJECTED


def filter_trajectory(
    traj_or_q: Any,
    jacobian_fn: JacobianFn,
    *,
    joint_names: Sequence[str] | None = None,
    options: SingularityOptions | None = None,
    rate_hz: float = 100.0,
    jacobians_fn: Callable[[np.ndarray], np.ndarray] | None = None,
) -> SingularityResult:
    """Profile ``traj_or_q`` and apply the policy: OK, or WARNED / REJECTED below a threshold.
    ``jacobians_fn``: see :func:`manipulability_profile`."""
    opts = SingularityOptions() if options is None else options
    profile = manipulability_profile(
        traj_or_q, jacobian_fn, joint_names=joint_names, rate_hz=rate_hz, task_rows=opts.task_rows,
        jacobians_fn=jacobians_fn,
    )
    report = singularity_report(profile, opts)
    if not report.below_threshold:
        status = SingularityStatus.OK
        message = "no singularity: " + report.describe()
    else:
        status = (
            SingularityStatus.WARNED
            if opts.policy is SingularityPolicy.WARN
            else SingularityStatus.REJECTED
        )
        k = report.first_below_index
        first = (
            f"t={profile.t[k]:.3f} s" if profile.t is not None and k is not None else f"sample {k}"
        )
        message = (
            f"near-singular from {first} ({report.samples_below} of {report.n_samples} samples below "
            f"w < {opts.min_manipulability:g} or sigma_min < {opts.min_sigma:g}): {report.describe()}"
        )
        if opts.policy is SingularityPolicy.REPLAN:
            message += "; replan (e.g. with a manipulability cost) or move the goal away from it"
    return SingularityResult(
        status=status, policy=opts.policy, report=report, profile=profile, message=message
    )


def robot_jacobians(robot: Any, frame: str | None = None) -> Callable[[np.ndarray], np.ndarray]:  # noqa: ANN401
    """``q (M, dof) -> (M, 6, dof)``: ``robot.jacobian(q, frame)`` of every row (world-aligned, at
    ``frame``, default the tip), with the per-call set-up (frame lookup, configuration maps) done
    once for the batch: by the compiled library's FK in one call when it is available and takes
    the robot (:func:`manipplan.collision.native.kinematics_for`), else pin per sample."""
    import pinocchio as pin

    fid = robot.frame_id(frame or robot.tip_frame)
    model, data = robot.model, robot.data
    from .collision import native

    km = native.kinematics_for(robot)
    if km is not None:  # the compiled FK's Jacobians, all samples in one call (the same, to round-off)
        fr = model.frames[fid]
        joint, local = int(fr.parentJoint), np.array(fr.placement.translation, dtype=float)
        return lambda Q: km.jacobians(np.atleast_2d(np.asarray(Q, dtype=float)), joint, local)

    def jacobians(Q: np.ndarray) -> np.ndarray:
        P = robot.to_pin_batch(np.asarray(Q, dtype=float))
        full = np.empty((len(P), 6, model.nv))
        for k, qp in enumerate(P):
            full[k] = np.asarray(pin.computeFrameJacobian(model, data, qp, fid, pin.LOCAL_WORLD_ALIGNED)).reshape(6, -1)
        if robot._mimic_group:  # the group's columns of every sample at once (robot.group_columns)
            return full @ robot._v_map
        return full[:, :, robot._idx_v]

    return jacobians
