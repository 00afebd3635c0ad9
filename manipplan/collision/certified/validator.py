"""The certified validator's API: segments (the OMPL motion validator's hook), paths, timed
trajectories, clearance profiles; :class:`CertifiedChecker` wraps a checker with certified
segments. The bounds and the search are in the sibling modules (see the package docstring)."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from ..._pending import Pending
from ...paths import PathCheck
from .distances import CLEARANCE_EXACT_WITHIN, PairDistances
from .kernel import kernel
from .search import _max_abs_quadratic, certify_segments, certify_spline, certify_spline_begin
from .tables import PairTables, build_tables

_PRUNE_SLACK = 1e-5  # [m] clearance profile: a mesh distance not asked when its hull bound exceeds the best by more (GJK's error at its default tolerance: ~1e-6)

if TYPE_CHECKING:
    from collections.abc import Callable

    from ...robot import Robot
    from ..base import CollisionChecker

TOUCH_TOLERANCE = 1e-4  # [m] clearance at or below which a configuration counts as touching
MAX_CONFIGS = 50_000  # per segment: past this budget the segment is refused as "not certified"
# "auto": the compiled search when the library is available, else Python; "native": compiled or
# an error (benchmarks, tests); "python": the Python search (with the compiled pair distances)
SEARCHES = ("auto", "native", "python")


@dataclass(frozen=True)
class CertifiedPathCheck(PathCheck):
    """:class:`~manipplan.paths.PathCheck` of a certified check (``resolution`` is 0: continuous).

    ``n_checked`` counts configurations whose clearance was evaluated; ``n_exact`` the exact
    (coal) pair distances among them; ``min_clearance`` [m] the smallest clearance bound met."""

    n_exact: int = 0
    method: str = "certified"
    min_clearance: float = math.inf


class CertifiedValidator:
    """Proves straight joint-space segments, paths and timed trajectories collision-free (see
    :mod:`manipplan.collision.certified`).

    ``checker`` gives the robot, the scene (padding included) and the checked pairs; a fast coal
    checker is reused, any other backend gets one built for the same robot and scene.

    ``search``: which search certifies (see ``SEARCHES``); both give the same verdicts on the
    same bounds. ``native_search`` is the compiled one in use (None: Python).
    """

    def __init__(self, checker: CollisionChecker, *, touch_tolerance: float = TOUCH_TOLERANCE,
                 max_configs: int = MAX_CONFIGS, search: str = "auto") -> None:
        from ..broadphase import SphereBroadphaseChecker

        if not (touch_tolerance > 0 and math.isfinite(touch_tolerance)):
            raise ValueError(f"touch_tolerance must be a positive number [m], got {touch_tolerance!r}")
        if search not in SEARCHES:
            raise ValueError(f"search must be one of {', '.join(SEARCHES)}, got {search!r}")
        self.search = search
        src = checker if isinstance(checker, SphereBroadphaseChecker) else SphereBroadphaseChecker(checker.robot, checker.scene)
        self.checker = checker
        self.source = src
        self.robot: Robot = checker.robot
        self.touch_tolerance = float(touch_tolerance)
        self.max_configs = int(max_configs)
        self.n_queries = 0  # configurations evaluated
        self.n_segments = 0
        # the last splines certified: (spline, result, every refused piece); looked up by content
        self._certified_splines: list[tuple[Any, CertifiedPathCheck, list[int]]] = []
        self._held_version = getattr(self.robot, "held_version", 0)
        self._tables, self._distances = self._build(src)

    def _sync(self) -> None:
        """Rebuild the pair tables and distances if a held joint value changed since they were
        built (``Robot.set_fixed_joints``; see :meth:`SphereBroadphaseChecker._sync`)."""
        v = getattr(self.robot, "held_version", 0)
        if v != self._held_version:
            self._held_version = v
            with self.source._lock:
                self.source._sync()
            n_exact, n_hull = self._distances.n_exact, self._distances.n_hull
            self._tables, self._distances = self._build(self.source)
            self._distances.n_exact, self._distances.n_hull = n_exact, n_hull
            self._certified_splines = []  # certified with the other held values

    def _build(self, src: Any) -> tuple[PairTables, PairDistances]:  # noqa: ANN401 - SphereBroadphaseChecker
        """The pair tables and pair distances of ``src`` (compiled when the library is available);
        unless ``search="python"``, the compiled search gets the tables (``native_search``)."""
        t = build_tables(src)
        info = src._pair_info  # pin pair index -> (first, second, is_world)
        g1 = np.array([info[int(k)][0] for k in t.pin_idx], dtype=np.int64)
        g2 = np.array([info[int(k)][1] for k in t.pin_idx], dtype=np.int64)
        m = src.model
        d = PairDistances(self.robot, src.geom_model, t.pin_idx, pair_geoms=(g1, g2),
                          requests=src.geom_data.distanceRequests,  # the distance datas' settings
                          kinematics=(m.parents, m.jplace, m.jtype, m.jaxis, m.jq))
        self.native_search = None
        if d.native is not None and self.search != "python":
            from .. import native

            try:
                d.native.set_tables(t, m, d.hull_exact)
                self.native_search = d.native
            except native.NativeUnavailable as exc:
                d.native_reason = str(exc)
        if self.search == "native" and self.native_search is None:
            from .. import native

            why = d.native_reason or native.status().reason
            raise native.NativeUnavailable(f"the compiled certified search is unavailable: {why}")
        return t, d

    @property
    def tables(self) -> PairTables:
        self._sync()
        return self._tables

    @property
    def distances(self) -> PairDistances:
        self._sync()
        return self._distances

    @property
    def r_max(self) -> np.ndarray:
        """(n_side_bodies, dof) [m], or 1 for prismatic joints."""
        return self.tables.r_max

    # ------------------------------------------------------------------ counters, pair tables
    @property
    def n_exact(self) -> int:
        """Exact (mesh) coal pair distances computed so far."""
        return self.distances.n_exact

    @property
    def n_hull(self) -> int:
        """Convex-hull coal pair distances computed so far."""
        return self.distances.n_hull

    @property
    def _pa(self) -> np.ndarray:
        return self.tables.pa

    def _hull_raw(self, q: np.ndarray, pairs: np.ndarray) -> np.ndarray:
        return self.distances.hull_raw(q, pairs)

    # ------------------------------------------------------------------ bounds
    def _coefs(self, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, ...]:
        """Segment direction d = b - a and, per pair, the motion-bound coefficients that depend
        on the segment only: L (constant bound) and B (quadratic term), plus the kernel weights."""
        d = self.robot.distance(a, b)
        absd = np.abs(d)
        t = self.tables
        L = t.Wmax @ absd
        Bq = np.einsum("pij,i,j->p", t.Qm, absd, absd)
        return d, L, Bq, np.ascontiguousarray(t.mask_a * absd), np.ascontiguousarray(t.mask_b * absd)

    def _evaluate(self, Q: np.ndarray, w_a: np.ndarray, w_b: np.ndarray,
                  row_w: np.ndarray | None = None) -> tuple[np.ndarray, ...]:
        """Sphere lower and upper bounds on the pair distances and the linear motion-bound
        coefficients A, each (M, P). Upper bounds are +inf for mesh obstacles (their spheres are
        tested against bounding boxes). ``w_a, w_b``: (P, dof) for one curve, or (G, P, dof) with
        ``row_w`` (M,) the curve of each row. The numba kernel loads on first use (with the compiled
        search, a process never imports numba for it)."""
        Q = np.ascontiguousarray(np.atleast_2d(Q), dtype=float)
        P = len(self.tables.pa)
        lb = np.empty((len(Q), P))
        ub = np.empty_like(lb)
        A = np.empty_like(lb)
        if w_a.ndim == 2:  # one curve
            w_a, w_b, row_w = w_a[None], w_b[None], np.zeros(len(Q), dtype=np.int64)
        kernel()(Q, *self.tables.args, np.ascontiguousarray(w_a), np.ascontiguousarray(w_b),
                   np.ascontiguousarray(row_w, dtype=np.int64), lb, ub, A)
        ub[:, self.tables.no_ub] = np.inf
        return lb, ub, A

    def motion_bound(self, a: np.ndarray, b: np.ndarray, s: float, ds: float) -> np.ndarray:
        """Per pair [m]: how much the pair's distance can shrink from q(s) to q(s + ds) on the
        segment a→b (the bound the certification uses; ``pair_names`` names the pairs)."""
        a = np.asarray(a, dtype=float)
        d, L, Bq, w_a, w_b = self._coefs(a, np.asarray(b, dtype=float))
        _lb, _ub, A = self._evaluate(a + s * d, w_a, w_b)
        x = abs(float(ds))
        return np.minimum(L * x, A[0] * x + 0.5 * Bq * x * x)

    # ------------------------------------------------------------------ segments
    def check_segment(self, a: np.ndarray, b: np.ndarray) -> tuple[bool, np.ndarray | None, int]:
        """(ok, q_bad, n): ``ok`` iff the whole segment a→b is certified free; otherwise ``q_bad``
        is a configuration in collision or touching (clearance ≤ ``touch_tolerance``), or the
        least-clear one met when the budget ran out. ``n``: configurations evaluated."""
        ok, q_bad, n, _info = self._check(a, b)
        return ok, q_bad, n

    def segment_valid(self, a: np.ndarray, b: np.ndarray, resolution: float | None = None) -> bool:
        """True iff the segment a→b (ends included) is certified free; ``resolution`` is ignored
        (the signature of the motion validator's hook)."""
        return self._check(a, b)[0]

    def _check(self, a: np.ndarray, b: np.ndarray) -> tuple[bool, np.ndarray | None, int, dict]:
        """The segment a→b as a one-piece curve through the search (:func:`.search.certify_segments`)."""
        a = np.asarray(a, dtype=float)
        d = self.robot.distance(a, np.asarray(b, dtype=float))
        failed, worst, n = certify_segments(self, a[None], d[None])
        if failed:
            q_bad, info = failed[0]
            return False, q_bad, n, info
        return True, None, n, {"min_clearance": worst}

    # ------------------------------------------------------------------ paths, trajectories, profiles
    def pair_names(self, pair: int) -> tuple[str, str]:
        """Owner names (link / object) of pair ``pair`` (index into the world pairs, then the
        self pairs of the checker)."""
        return self.tables.names[pair]

    def exact_distances(self, q: np.ndarray) -> np.ndarray:
        """coal's distance of every pair at q [m] (world pairs without padding subtracted)."""
        return self.distances.exact_raw(np.asarray(q, dtype=float), np.arange(len(self.tables.pa)))

    def validate_path(self, robot: Robot, path: np.ndarray) -> CertifiedPathCheck:
        """Joint limits at every waypoint, then every segment certified (``paths.validate_path``'s
        contract, with continuous instead of sampled collision checking)."""
        path = np.atleast_2d(np.asarray(path, dtype=float))
        if robot.dof != self.robot.dof:
            raise ValueError(f"robot has {robot.dof} joints, the validator's robot {self.robot.dof}")
        if not np.all(np.isfinite(path)):
            return CertifiedPathCheck(False, 0, 0.0, evidence="path has non-finite values")
        for k, q in enumerate(path):
            v = robot.limit_violations(q, tol=1e-9)
            if v:
                return CertifiedPathCheck(False, 0, 0.0, None, q, k, limit_violation="; ".join(v))
        n0, x0 = self.n_queries, self.n_exact
        A = path[:1] if len(path) == 1 else path[:-1]
        B = path[:1] if len(path) == 1 else path[1:]
        # every segment a linear piece a + u (b - a), u ∈ [0, 1], all certified in one search
        D = np.array([self.robot.distance(a, b) for a, b in zip(A, B, strict=True)]).reshape(len(A), -1)
        failed, worst, _n = certify_segments(self, A, D)
        if failed:
            s = min(failed)
            q_bad, info = failed[s]
            worst = min(worst, info.get("min_clearance", math.inf))
            return CertifiedPathCheck(False, self.n_queries - n0, 0.0, None, q_bad, s, evidence=self._evidence(info),
                                      n_exact=self.n_exact - x0, min_clearance=worst)
        return CertifiedPathCheck(True, self.n_queries - n0, 0.0, n_exact=self.n_exact - x0, min_clearance=worst)

    def validate_trajectory(self, traj: Any) -> CertifiedPathCheck:  # noqa: ANN401 - timing.Trajectory
        """Certify the *timed* trajectory's geometric path: every cubic piece of its spline q(s)
        proven free as a continuous motion (the same bounds as :meth:`validate_path`, with each
        joint's motion over a piece bounded by its largest |q'(s)| there, computed exactly from
        the cubic's coefficients). ``segment`` of a failure is the spline piece; ``first_invalid_q``
        the configuration found touching (or least clear).

        A spline already certified by this validator (the same breakpoints and coefficients, e.g.
        by :meth:`uncertified_pieces` during collision-aware retiming) is not certified again."""
        hit = self._certified(traj)
        if hit is not None:
            return hit[0]
        res, _bad = self._certify_pieces(traj, first_only=True)
        return res

    def _certified(self, traj: Any) -> tuple[CertifiedPathCheck, list[int]] | None:  # noqa: ANN401
        """The result and refused pieces of a spline certified before with the same breakpoints
        and coefficients as ``traj``'s (the same geometric path), or None."""
        self._sync()  # a held joint moved: what was certified before no longer holds
        sp = getattr(traj, "_spline", None)
        if sp is None or getattr(traj, "duration", 0.0) == 0.0:
            return None
        for done, res, bad in self._certified_splines:
            if done is sp or (done.c.shape == sp.c.shape and np.array_equal(done.x, sp.x)
                              and np.array_equal(done.c, sp.c)):
                return res, bad
        return None

    def uncertified_pieces(self, traj: Any) -> np.ndarray:  # noqa: ANN401 - timing.Trajectory
        """Indices of the spline pieces of ``traj`` (intervals of its ``_spline.x``) that could not
        be certified free (every piece is tried; empty: the whole timed path is certified, and
        :meth:`validate_trajectory` of the same spline then answers without certifying again).
        -1 when the trajectory has no spline and its single configuration is not free. A spline
        certified before (the same breakpoints and coefficients) is answered from that."""
        hit = self._certified(traj)
        res, bad = hit if hit is not None else self._certify_pieces(traj, first_only=False)
        return np.asarray(bad if not res.ok else [], dtype=np.int64)

    # it reads only the spline's geometry and remembers what it certified: retime_validated may
    # certify the geometry before timing it (timing.validated._Geometry)
    uncertified_pieces.geometric = True  # type: ignore[attr-defined]

    def uncertified_pieces_begin(self, traj: Any) -> Pending[np.ndarray]:  # noqa: ANN401
        """:meth:`uncertified_pieces` of ``traj``, begun now and read by calling what this returns:
        with the compiled search the spline is certified on the library's own thread meanwhile
        (the caller's Python goes on; ``ready()`` says when it is done); otherwise (or when
        answered from what was certified before) it is computed when read. Make no other call on
        this validator in between (the counters of the search are read at the end)."""
        if self._certified(traj) is None and self.native_search is not None:
            inputs = self._spline_inputs(traj)
            if inputs is not None:
                sp, c, x, absd = inputs
                n0, x0 = self.n_queries, self.n_exact
                finish = certify_spline_begin(self, c, x, absd)

                def done() -> np.ndarray:
                    failed, worst, _n = finish()
                    res, bad = self._pieces_result(sp, failed, worst, n0, x0)
                    return np.asarray(bad if not res.ok else [], dtype=np.int64)

                return Pending(done, finish.ready)
        return Pending(lambda: self.uncertified_pieces(traj))

    @property
    def piece_certifier(self) -> PieceCertifier:
        """:meth:`uncertified_pieces` as ``retime_validated``'s ``certify`` (geometric, with ``begin``)."""
        return PieceCertifier(self)

    def _spline_inputs(self, traj: Any) -> tuple[Any, np.ndarray, np.ndarray, np.ndarray] | None:  # noqa: ANN401
        """(spline, coefficients (4, K, dof), breakpoints, each joint's motion bound per piece)
        of ``traj``'s spline; None when it has none (a single configuration)."""
        sp = getattr(traj, "_spline", None)
        if sp is None or getattr(traj, "duration", 0.0) == 0.0:
            return None
        x = np.asarray(sp.x, dtype=float)
        c = np.asarray(sp.c, dtype=float)  # (4, pieces, dof): c0 u^3 + c1 u^2 + c2 u + c3
        h_all = np.diff(x)
        # each joint's largest |q'| over each piece, all pieces at once (exact: ends and vertex)
        absd_all = _max_abs_quadratic(3.0 * c[0], 2.0 * c[1], c[2], h_all[:, None]) * h_all[:, None]
        return sp, c, x, absd_all * (1.0 + 1e-9) + 1e-12

    def _certify_pieces(self, traj: Any, first_only: bool) -> tuple[CertifiedPathCheck, list[int]]:  # noqa: ANN401
        n0, x0 = self.n_queries, self.n_exact
        inputs = self._spline_inputs(traj)
        if inputs is None:
            q = np.asarray(traj.waypoints[0], dtype=float)
            ok, q_bad, _n, info = self._check(q, q)
            return CertifiedPathCheck(ok, self.n_queries - n0, 0.0, None, q_bad, 0 if not ok else None,
                                      evidence="" if ok else self._evidence(info),
                                      n_exact=self.n_exact - x0,
                                      min_clearance=info.get("min_clearance", math.inf)), ([] if ok else [-1])
        sp, c, x, absd_all = inputs
        failed, worst, _n = certify_spline(self, c, x, absd_all)
        res, bad = self._pieces_result(sp, failed, worst, n0, x0)
        return res, (bad[:1] if first_only else bad)

    def _pieces_result(self, sp: Any, failed: dict[int, tuple], worst: float, n0: int,  # noqa: ANN401
                       x0: int) -> tuple[CertifiedPathCheck, list[int]]:
        """The check of a spline from its search's answer (``certify_spline``: it tries every
        piece, so the list is all of the spline's refusals), remembered for the same spline."""
        bad = sorted(failed)
        if bad:
            k = bad[0]
            q_bad, info = failed[k]
            worst = min(worst, info.get("min_clearance", math.inf))
            res = CertifiedPathCheck(False, self.n_queries - n0, 0.0, None, q_bad, k,
                                     evidence=self._evidence(info), n_exact=self.n_exact - x0,
                                     min_clearance=worst)
        else:
            res = CertifiedPathCheck(True, self.n_queries - n0, 0.0, n_exact=self.n_exact - x0, min_clearance=worst)
        self._certified_splines = [*self._certified_splines[-3:], (sp, res, bad)]
        return res, bad

    def clearance_profile_start(self, Q: np.ndarray) -> Callable[[], tuple[np.ndarray, np.ndarray]]:
        """:meth:`clearance_profile` of ``Q``, begun now and read by calling what this returns:
        with the compiled search the profile runs on the library's own thread meanwhile (the
        caller's Python goes on); otherwise it is computed when read."""
        Q = np.ascontiguousarray(np.atleast_2d(np.asarray(Q, dtype=float)))
        pd = self.distances  # rebuilt first if a held joint moved
        if self.native_search is None or Q.shape[1:] != (self.robot.dof,):
            return lambda: self.clearance_profile(Q)
        job = self.native_search.clearance_start(Q)

        def result() -> tuple[np.ndarray, np.ndarray]:
            out, arg, n_hull, n_mesh = job()
            pd.n_hull += n_hull
            pd.n_exact += n_mesh
            return out, arg

        return result

    def clearance_profile(self, Q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Clearance of each row of ``Q`` [m] (robot and attached objects vs the world, no
        padding: what ``CoalChecker.min_distance`` returns) and the index of the closest pair
        (-1 if there is no world pair; :meth:`pair_names` names it).

        One kernel call gives sphere lower and upper bounds on every pair's distance; coal is asked
        only about the pairs whose lower bound is below the best upper bound of that state (the
        pairs that can be the closest one): on convex hulls, and on the meshes where the hull
        distance is below ``CLEARANCE_EXACT_WITHIN`` (2 cm), in order of hull distance and only
        while the hull distance can still beat the smallest value found (:meth:`_closest`: the
        same answer). Entries above that are the hull distance (a lower bound, within the hull's
        gap of coal's); the profile's minimum is always coal's exact mesh distance. Compiled (one
        call) with the compiled search."""
        Q = np.ascontiguousarray(np.atleast_2d(np.asarray(Q, dtype=float)))
        pd = self.distances  # rebuilt first if a held joint moved
        if self.native_search is not None and Q.shape[1:] == (self.robot.dof,):  # the same, compiled
            out, arg, n_hull, n_mesh = self.native_search.clearance(Q)
            pd.n_hull += n_hull
            pd.n_exact += n_mesh
            return out, arg
        M = len(Q)
        out = np.full(M, np.inf)
        arg = np.full(M, -1, dtype=np.int64)
        world = np.flatnonzero(self.tables.pw)
        if not len(world) or not M:
            return out, arg
        z = np.zeros((len(self.tables.pa), self.robot.dof))
        lb, ub, _A = self._evaluate(Q, z, z)
        lbw, ubw = lb[:, world], ub[:, world]
        best_ub = ubw.min(axis=1)
        for m in range(M):
            out[m], arg[m] = self._closest(Q[m], world[lbw[m] <= best_ub[m]], CLEARANCE_EXACT_WITHIN)
        if M:  # the minimum itself is always coal's exact mesh distance
            m = int(np.argmin(out))
            out[m], arg[m] = self._closest(Q[m], world[lbw[m] <= best_ub[m]], math.inf)
        return out, arg

    def _closest(self, q: np.ndarray, cand: np.ndarray, near: float) -> tuple[float, int]:
        """(smallest value, its pair; the lowest index among equals) over ``cand`` at q: the hull
        distance, or coal's distance where the hull distance is below ``near`` (a mesh's; every
        pair's own for ``near`` = inf). Those go in order of hull distance, and one whose hull
        distance (a lower bound) exceeds the smallest value by more than ``_PRUNE_SLACK`` is not
        asked: the answer every exact distance would give, for fewer of them."""
        pd = self.distances
        h = pd.hull_raw(q, cand)
        need = (~pd.hull_exact[cand] | math.isinf(near)) & (h < near)
        best, arg = math.inf, -1
        for j in np.flatnonzero(~need):
            if arg < 0 or h[j] < best or (h[j] == best and cand[j] < arg):
                best, arg = float(h[j]), int(cand[j])
        for j in sorted(np.flatnonzero(need), key=lambda j: (h[j], cand[j])):
            if arg >= 0 and h[j] > best + _PRUNE_SLACK:
                break
            d = float(pd.exact_raw(q, cand[j:j + 1])[0])
            if arg < 0 or d < best or (d == best and cand[j] < arg):
                best, arg = d, int(cand[j])
        return best, arg

    def _evidence(self, info: dict) -> str:
        p = info.get("pair", -1)
        who = ""
        if p is not None and p >= 0:
            a, b = self.tables.names[p]
            kind = "obstacle " if self.tables.pw[p] else ""
            who = f"{a} vs {kind}{b!r}" if kind else f"{a} vs {b}"
        if info.get("reason") == "collision or contact":
            return (f"certified check: {who} clearance {info['clearance'] * 1000:.3f} mm "
                    f"(<= {self.touch_tolerance * 1000:g} mm) at s={info['s']:.4f} of the segment")
        return f"certified check: {info.get('reason', 'refused')}" + (f" (closest: {who})" if who else "")


class CertifiedChecker:
    """A checker that answers like ``inner`` but certifies whole segments (``segment_valid``) with
    a :class:`CertifiedValidator`: the OMPL motion validator and the shortcutter pick it up."""

    def __init__(self, inner: CollisionChecker, validator: CertifiedValidator | None = None) -> None:
        from dataclasses import replace

        self.inner = inner
        self.certified = validator if validator is not None else CertifiedValidator(inner)
        self.capabilities = replace(inner.capabilities, segment=True)

    def is_valid(self, q: np.ndarray) -> bool:
        return self.inner.is_valid(q)

    def is_valid_batch(self, Q: np.ndarray) -> np.ndarray:
        return self.inner.is_valid_batch(Q)

    def segment_valid(self, a: np.ndarray, b: np.ndarray, resolution: float | None = None) -> bool:
        """Certified: the whole segment, ends included (``resolution`` ignored)."""
        return self.certified.segment_valid(a, b)

    def __getattr__(self, name: str) -> Any:  # noqa: ANN401 - everything else is the inner checker's
        if name in ("inner", "certified"):
            raise AttributeError(name)
        return getattr(self.inner, name)


def make_certified_checker(checker: CollisionChecker) -> CertifiedChecker:
    """``checker`` with certified segment checks; e.g. ``dataclasses.replace(problem,
    planning_checker=make_certified_checker(problem.planner_checker))`` plans with certified edges."""
    return CertifiedChecker(checker)


def certified_validator(problem: Any) -> CertifiedValidator:  # noqa: ANN401
    """The certified validator of a planning problem's (unpadded) checker, built anew; a
    :class:`~manipplan.planning.context.PlanningContext` keeps one per problem
    (``context.certified_validator``)."""
    return CertifiedValidator(problem.checker)


class PieceCertifier:
    """A validator's :meth:`CertifiedValidator.uncertified_pieces` as ``retime_validated``'s
    ``certify``: ``geometric`` (it reads only the spline and remembers it), and ``begin(traj)``
    (:meth:`CertifiedValidator.uncertified_pieces_begin`: the geometry certified while TOPP-RA
    times the same path)."""

    geometric = True

    def __init__(self, validator: CertifiedValidator) -> None:
        self.validator = validator

    def __call__(self, traj: Any) -> np.ndarray:  # noqa: ANN401
        return self.validator.uncertified_pieces(traj)

    def begin(self, traj: Any) -> Pending[np.ndarray]:  # noqa: ANN401
        return self.validator.uncertified_pieces_begin(traj)


__all__ = ["CertifiedChecker", "CertifiedPathCheck", "CertifiedValidator", "MAX_CONFIGS", "PieceCertifier", "TOUCH_TOLERANCE",
           "certified_validator", "make_certified_checker"]

