"""Collision-aware retiming: check the *timed* trajectory and densify the path where it strays."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence

import numpy as np

from manipplan._arrays import unique_sorted
from manipplan._pending import Pending
from manipplan.errors import TimingError
from manipplan.timing.limits import _vector
from manipplan.timing.options import CollisionFreeFn, TimingOptions, TorqueFn
from manipplan.timing.prepare import (
    GeometryRefused,
    _arc_length,
    _pieces,
    _prepare,
    _Problem,
    _source_location,
)
from manipplan.timing.spline import PiecewiseCubic, not_a_knot
from manipplan.timing.topp import _retime_problem
from manipplan.timing.trajectory import TimedPath, Trajectory, _uniform_times


def collision_samples(
    traj: TimedPath, *, max_step: float = 0.005, rate_hz: float = 1000.0
) -> tuple[np.ndarray, np.ndarray]:
    """Times and positions ``(t (M,), q (M, n))`` with at most ``max_step`` [rad] joint-space
    (Euclidean) motion between consecutive samples (and at least ``rate_hz`` samples per second)."""
    if not (math.isfinite(max_step) and max_step > 0):
        raise TimingError(f"max_step must be > 0, got {max_step!r}")
    t = _uniform_times(traj.duration, rate_hz)
    q = traj.sample(t)[0]
    if len(t) < 2:
        return t, q
    step = np.linalg.norm(np.diff(q, axis=0), axis=1)
    m = np.ceil(step / max_step).astype(int)
    if np.all(m <= 1):
        return t, q
    extra = [np.linspace(t[i], t[i + 1], m[i] + 1)[1:-1] for i in np.flatnonzero(m > 1)]
    t = np.sort(np.concatenate([t, *extra]))
    return t, traj.sample(t)[0]


def polyline_deviation(
    traj: TimedPath,
    *,
    rate_hz: float = 1000.0,
    polyline: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """``(t, d)``: joint-space distance [rad] from each sample to the polyline.

    The polyline defaults to ``traj.source_waypoints`` (the straight segments a planner checked);
    the distance is to the nearest point of any of its segments.
    """
    if polyline is None:
        polyline = getattr(traj, "source_waypoints", None)
        if polyline is None:
            polyline = traj.waypoints  # type: ignore[attr-defined]
    poly = np.asarray(polyline, dtype=float)
    t = _uniform_times(traj.duration, rate_hz)
    q = traj.sample(t)[0]
    return t, _distance_to_polyline(q, poly)


def _distance_to_polyline(q: np.ndarray, poly: np.ndarray) -> np.ndarray:
    if len(poly) == 1:
        return np.linalg.norm(q - poly[0], axis=1)
    best = np.full(len(q), np.inf)
    for a, b in zip(poly[:-1], poly[1:], strict=True):
        d = b - a
        dd = float(d @ d)
        if dd == 0.0:
            dist = np.linalg.norm(q - a, axis=1)
        else:
            lam = np.clip((q - a) @ d / dd, 0.0, 1.0)
            dist = np.linalg.norm(q - a - lam[:, None] * d[None, :], axis=1)
        np.minimum(best, dist, out=best)
    return best


def max_deviation_from_polyline(
    traj: TimedPath, rate_hz: float = 1000.0, polyline: np.ndarray | None = None
) -> float:
    """Largest joint-space distance [rad] of the trajectory from its source polyline."""
    _, d = polyline_deviation(traj, rate_hz=rate_hz, polyline=polyline)
    return float(np.max(d)) if len(d) else 0.0


def _invalid_mask(
    q: np.ndarray,
    is_collision_free: CollisionFreeFn | None,
    lower: np.ndarray | None,
    upper: np.ndarray | None,
    tol: float,
) -> np.ndarray:
    bad = np.zeros(len(q), dtype=bool)
    if is_collision_free is not None:
        try:
            free = np.asarray(is_collision_free(q), dtype=bool).reshape(-1)
        except Exception as exc:
            raise TimingError(f"is_collision_free(q (M, n)) raised: {exc}") from exc
        if free.shape != (len(q),):
            raise TimingError(
                f"is_collision_free must return a bool array of shape ({len(q)},), got {free.shape}"
            )
        bad |= ~free
    if lower is not None:
        bad |= np.any(q < lower[None, :] - tol, axis=1)
    if upper is not None:
        bad |= np.any(q > upper[None, :] + tol, axis=1)
    return bad


def _uncertified_samples(
    traj: Trajectory, certify: Callable[[Trajectory], np.ndarray], t: np.ndarray
) -> np.ndarray:
    """Samples (times ``t``) on the spline pieces ``certify`` refuses."""
    try:
        pieces = np.asarray(certify(traj), dtype=np.int64).reshape(-1)
    except Exception as exc:
        raise TimingError(f"certify(trajectory) raised: {exc}") from exc
    out = np.zeros(len(t), dtype=bool)
    if not len(pieces):
        return out
    sp = traj._spline
    if sp is None or (pieces < 0).any():
        out[:] = True
        return out
    x = np.asarray(sp.x, dtype=float)
    s, _, _ = traj.path_state(t)
    k = np.clip(np.searchsorted(x, s, side="right") - 1, 0, len(x) - 2)
    out = np.isin(k, pieces)
    if not out.any():  # a refused piece between two samples: mark the samples around it
        for p in pieces:
            i = int(np.clip(np.searchsorted(s, 0.5 * (x[p] + x[p + 1])), 1, len(t) - 1))
            out[i - 1 : i + 1] = True
    return out


def _piece_position_range(sp: object) -> tuple[np.ndarray, np.ndarray]:
    """Exact (K, n) minimum and maximum of every joint over every cubic piece of ``sp``
    (``c`` (4, K, n), breakpoints ``x``): at the piece's ends and where its derivative vanishes."""
    c = np.asarray(sp.c, dtype=float)  # type: ignore[attr-defined]
    h = np.diff(np.asarray(sp.x, dtype=float))[:, None]  # type: ignore[attr-defined]
    a, b, cc = 3.0 * c[0], 2.0 * c[1], c[2]  # q'(u) = a u^2 + b u + cc
    disc = b * b - 4.0 * a * cc
    real = disc >= 0.0
    # the stable quadratic formula (a may be ~0: a parabola's cubic term is round-off)
    qq = -0.5 * (b + np.where(b >= 0.0, 1.0, -1.0) * np.sqrt(np.where(real, disc, 0.0)))
    with np.errstate(divide="ignore", invalid="ignore"):
        r1 = np.where(real & (a != 0.0), qq / a, 0.0)
        r2 = np.where(real & (qq != 0.0), cc / qq, 0.0)
    r1 = np.where(np.isfinite(r1), r1, 0.0)
    r2 = np.where(np.isfinite(r2), r2, 0.0)
    us = np.stack([np.zeros_like(h + a), np.broadcast_to(h, a.shape), np.clip(r1, 0.0, h), np.clip(r2, 0.0, h)])
    q = ((c[0] * us + c[1]) * us + c[2]) * us + c[3]  # (4 candidates, K, n)
    return q.min(axis=0), q.max(axis=0)


def _certified_bad_segments(
    traj: Trajectory,
    prob: _Problem,
    certify: Callable[[Trajectory], np.ndarray],
    lower: np.ndarray | None,
    upper: np.ndarray | None,
    tol: float,
) -> np.ndarray | None:
    """The knot segments to densify when ``certify`` answers for the timed spline: the pieces it
    refuses and those whose exact joint range leaves the position limits; no sampling (the spline's
    pieces are the knot segments). None when the spline's pieces are not the knot segments (then
    the caller samples)."""
    return _begin_certified_bad_segments(traj, prob, lambda t: lambda: certify(t), lower, upper, tol)()


def _begin_certified_bad_segments(
    traj: Trajectory,
    prob: _Problem,
    begin: Callable[[Trajectory], Callable[[], np.ndarray]],
    lower: np.ndarray | None,
    upper: np.ndarray | None,
    tol: float,
) -> Pending[np.ndarray | None]:
    """:func:`_certified_bad_segments` with the certificate begun now (``begin(traj)``, e.g.
    ``PieceCertifier.begin``: on the library's thread) and its answer read by calling what this
    returns (whose ``ready()`` is the begun certificate's, when it has one)."""
    sp = traj._spline
    x = None if sp is None else np.asarray(sp.x, dtype=float)
    if x is None or len(x) != len(prob.s_knots) or not np.allclose(x, prob.s_knots, rtol=0.0, atol=1e-12):
        return Pending(lambda: None)
    try:
        finish = begin(traj)
    except Exception as exc:
        raise TimingError(f"certify(trajectory) raised: {exc}") from exc

    def done() -> np.ndarray | None:
        try:
            pieces = np.asarray(finish(), dtype=np.int64).reshape(-1)
        except Exception as exc:
            raise TimingError(f"certify(trajectory) raised: {exc}") from exc
        if (pieces < 0).any() or (pieces >= len(x) - 1).any():
            return None
        bad = np.zeros(len(x) - 1, dtype=bool)
        bad[pieces] = True
        if lower is not None or upper is not None:
            qmin, qmax = _piece_position_range(sp)
            if lower is not None:
                bad |= np.any(qmin < lower[None, :] - tol, axis=1)
            if upper is not None:
                bad |= np.any(qmax > upper[None, :] + tol, axis=1)
        return np.flatnonzero(bad)

    ready = getattr(finish, "ready", None)
    return Pending(done, ready if callable(ready) else None)


def _densify(prob: _Problem, bad_segments: np.ndarray) -> tuple[_Problem, int]:
    """Bisect the marked knot segments; knots stay on the polyline.

    Then bisect neighbours until adjacent segments differ in length by at most 2x: a cubic
    spline through unevenly spaced knots rings (measured: up to 20 rad off the polyline when a
    long segment sits between two short ones).
    """
    knots, src, stop = prob.knots, prob.knot_source_index, prob.knot_stop
    marked = {int(i) for i in bad_segments}
    inserted = 0
    while marked:
        new_k: list[np.ndarray] = [knots[0]]
        new_src: list[float] = [float(src[0])]
        new_stop: list[bool] = [bool(stop[0])]
        for i in range(len(knots) - 1):
            if i in marked:
                new_k.append(0.5 * (knots[i] + knots[i + 1]))
                new_src.append(0.5 * (src[i] + src[i + 1]))
                new_stop.append(False)
                inserted += 1
            new_k.append(knots[i + 1])
            new_src.append(float(src[i + 1]))
            new_stop.append(bool(stop[i + 1]))
        knots, src, stop = np.array(new_k), np.array(new_src), np.array(new_stop)
        seg = np.linalg.norm(np.diff(knots, axis=0), axis=1)
        across = stop[1:-1]  # no grading needed across a stop (separate splines)
        left_long = (seg[:-1] > 2.0001 * seg[1:]) & ~across
        right_long = (seg[1:] > 2.0001 * seg[:-1]) & ~across
        marked = {int(i) for i in np.flatnonzero(left_long)} | {
            int(i) + 1 for i in np.flatnonzero(right_long)
        }
    return (
        dataclasses.replace(
            prob, knots=knots, knot_source_index=src, knot_stop=stop, s_knots=_arc_length(knots)
        ),
        inserted,
    )


def retime_validated(
    path: np.ndarray,
    vmax: np.ndarray,
    amax: np.ndarray,
    *,
    joint_names: Sequence[str],
    options: TimingOptions | None = None,
    torque_fn: TorqueFn | None = None,
    effort_max: np.ndarray | None = None,
    is_collision_free: CollisionFreeFn | None = None,
    position_lower: np.ndarray | None = None,
    position_upper: np.ndarray | None = None,
    certify: Callable[[Trajectory], np.ndarray] | None = None,
) -> Trajectory:
    """:func:`retime`, then check the *timed* trajectory, not just the waypoints.

    The trajectory is sampled with at most ``options.collision_step`` [rad] of joint-space motion
    between samples (and at least at ``options.sample_rate_hz``); ``is_collision_free(q (M, n)) ->
    bool (M,)`` is called on the samples, and samples outside ``[position_lower,
    position_upper]`` also count as invalid. If any sample is invalid, the knot segments around it
    (and their neighbours) are bisected so the spline hugs the straight polyline, and the path is
    retimed; at most ``options.max_path_repairs`` passes. ``Trajectory.path_repairs`` and
    ``inserted_waypoints`` report what was done. Raises :class:`TimingError` naming the time and
    waypoint index of the first invalid sample if it cannot be repaired, or if an input waypoint
    itself is invalid.

    ``certify(traj) -> indices of the spline pieces (intervals of ``traj._spline.x``) not proven
    collision-free`` (e.g. ``CertifiedValidator.uncertified_pieces``: continuous motion) replaces
    ``is_collision_free`` on the samples when given: the pieces it refuses are densified like
    segments with invalid samples (``is_collision_free`` still checks the input waypoints, and the
    samples are still checked against the position limits). A ``certify`` with the attribute
    ``geometric = True`` (it reads only ``traj._spline`` and remembers what it certified, as
    ``uncertified_pieces`` does) is also asked about the path's geometry before TOPP-RA times it;
    if it also has ``begin(traj)`` (returning a call that gives the same answer, e.g.
    ``CertifiedValidator.piece_certifier``, whose answer's ``ready()`` polls it), that certificate
    runs while TOPP-RA times the path; TOPP-RA polls it (once its constraints are set up, then
    every few stage solves) and stops as soon as it has refused the geometry, whose timing would be
    thrown away (the same result, sooner).
    """
    opts = TimingOptions() if options is None else options
    prob = _prepare(path, vmax, amax, joint_names, opts, torque_fn, effort_max)
    n = len(prob.names)
    lo = None if position_lower is None else _vector(position_lower, n, "position_lower", positive=False)
    hi = None if position_upper is None else _vector(position_upper, n, "position_upper", positive=False)
    _check_waypoints(prob, is_collision_free, lo, hi, opts.position_tolerance)
    inserted = 0
    passes = 0
    begin = getattr(certify, "begin", None)
    while True:
        accepted: _Geometry | None = None  # the geometry certified (pieces and position range) this pass
        if getattr(certify, "geometric", False) and passes < opts.max_path_repairs and len(prob.knots) >= 2:
            # the spline TOPP-RA will time is the knots' geometry alone: certify it first, and
            # densify without timing a path that would be refused (the certificate of the timed
            # spline below is then the same spline, not asked again). With ``begin`` the
            # certificate runs on the library's thread while TOPP-RA times the path, TOPP-RA
            # polling it and stopping on a refused geometry (its timing would be thrown away).
            geometry = _Geometry(prob)
            failed: TimingError | None = None
            if begin is not None:
                pending = _begin_certified_bad_segments(geometry, prob, begin, lo, hi, opts.position_tolerance)
                verdict = _Verdict(pending)
                try:
                    traj = _retime_problem(dataclasses.replace(prob, gate=verdict.gate))
                except GeometryRefused:  # densified below: the rest of that TOPP-RA is not spent
                    pass
                except TimingError as exc:  # raised below unless the geometry is densified anyway
                    failed = exc
                finally:
                    early = verdict()  # joined whatever TOPP-RA did
            else:
                early = _certified_bad_segments(geometry, prob, certify, lo, hi, opts.position_tolerance)
            if early is not None and len(early):
                prob, k = _densify(prob, _marked(prob, early))
                inserted += k
                passes += 1
                continue
            if failed is not None:
                raise failed
            if begin is None:
                traj = _retime_problem(prob)
            accepted = geometry if early is not None else None
        else:
            traj = _retime_problem(prob)
        if traj.duration == 0.0:
            return traj
        segs = None
        if accepted is not None and _same_spline(traj._spline, accepted._spline):
            segs = np.zeros(0, dtype=np.int64)  # the very spline just certified, its range checked
        elif certify is not None and passes < opts.max_path_repairs:
            # the certificate covers the whole spline, the position limits are exact per piece:
            # no sampling needed (the sampled diagnosis below runs only for the error message)
            segs = _certified_bad_segments(traj, prob, certify, lo, hi, opts.position_tolerance)
        if segs is None:
            segs = _sampled_bad_segments(traj, prob, is_collision_free, certify, lo, hi, passes, inserted)
        if not len(segs):
            return traj.with_info(path_repairs=passes, inserted_waypoints=inserted)
        prob, k = _densify(prob, _marked(prob, segs))
        inserted += k
        passes += 1


def _same_spline(a: PiecewiseCubic | None, b: PiecewiseCubic | None) -> bool:
    """The same breakpoints and coefficients (the same geometric path)."""
    if a is None or b is None:
        return False
    return a is b or (a.c.shape == b.c.shape and np.array_equal(a.x, b.x) and np.array_equal(a.c, b.c))


class _Verdict:
    """The answer of a certificate begun beside TOPP-RA (``pending()``, read once), and the
    ``gate`` TOPP-RA asks once its constraints are set up on its grid."""

    def __init__(self, pending: Pending[np.ndarray | None]) -> None:
        self._pending = pending
        self._answer: list[np.ndarray | None] = []

    def __call__(self) -> np.ndarray | None:
        if not self._answer:
            self._answer.append(self._pending())
        return self._answer[0]

    def gate(self) -> bool:
        """False (stop: the timing would be thrown away) when the certificate has answered and
        refused the geometry; True when it accepted it or is still running (never waited for
        here: the timing of a geometry refused later is discarded by the caller)."""
        if not self._answer and not self._pending.ready():
            return True
        bad = self()
        return bad is None or not len(bad)


class _Geometry:
    """The geometric path TOPP-RA times for ``prob`` (each rest-to-rest piece's not-a-knot spline
    through its knots, joined: the same arrays as the timed trajectory's ``_spline`` when no
    piece is re-split), as a timed path at one unit of path length per second (``sample``,
    ``duration``, ``waypoints``: what a ``certify`` callable may read of a trajectory; the
    certificate itself reads only the spline)."""

    def __init__(self, prob: _Problem) -> None:
        self._spline = PiecewiseCubic.join([not_a_knot(prob.s_knots[a : b + 1], prob.knots[a : b + 1])
                                            for a, b in _pieces(prob.knot_stop)])
        self.duration = float(prob.s_knots[-1] - prob.s_knots[0])
        self.waypoints = prob.knots
        self._s0 = float(prob.s_knots[0])

    def sample(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        s = np.clip(np.asarray(t, dtype=float) + self._s0, self._s0, self._s0 + self.duration)
        sp = self._spline
        return sp(s), sp(s, 1), sp(s, 2)


def _marked(prob: _Problem, segs: np.ndarray) -> np.ndarray:
    """The knot segments to bisect for the refused ones: they and their neighbours."""
    marked = unique_sorted(np.concatenate([segs - 1, segs, segs + 1]))
    return marked[(marked >= 0) & (marked < len(prob.knots) - 1)]


def _check_waypoints(prob: _Problem, is_collision_free: CollisionFreeFn | None, lo: np.ndarray | None,
                     hi: np.ndarray | None, tol: float) -> None:
    """Raise when an input waypoint is itself invalid (no timing can help)."""
    bad_wp = _invalid_mask(prob.source, is_collision_free, lo, hi, tol)
    if bad_wp.any():
        i = int(np.flatnonzero(bad_wp)[0])
        raise TimingError(
            f"input waypoint {i} is itself invalid (in collision or outside the position limits): "
            f"q={np.round(prob.source[i], 6).tolist()}; the path must be valid before retiming"
        )


def _sampled_bad_segments(
    traj: Trajectory,
    prob: _Problem,
    is_collision_free: CollisionFreeFn | None,
    certify: Callable[[Trajectory], np.ndarray] | None,
    lo: np.ndarray | None,
    hi: np.ndarray | None,
    passes: int,
    inserted: int,
) -> np.ndarray:
    """The knot segments with invalid samples of the timed trajectory (at most
    ``opts.collision_step`` apart; the pieces ``certify`` refuses when given); raises
    :class:`TimingError` with the evidence when there are some and no repair pass is left."""
    opts = prob.opts
    t, q = collision_samples(traj, max_step=opts.collision_step, rate_hz=opts.sample_rate_hz)
    sample_fn = is_collision_free if certify is None else None
    bad = _invalid_mask(q, sample_fn, lo, hi, opts.position_tolerance)
    if certify is not None:
        bad |= _uncertified_samples(traj, certify, t)
    if not bad.any():
        return np.zeros(0, dtype=np.int64)
    s_bad, _, _ = traj.path_state(t[bad])
    if passes >= opts.max_path_repairs:
        raise _unrepaired(prob, is_collision_free, lo, hi, float(t[bad][0]), float(s_bad[0]),
                          int(bad.sum()), passes, inserted)
    return np.clip(np.searchsorted(prob.s_knots, s_bad, side="right") - 1, 0, len(prob.knots) - 2)


def _unrepaired(prob: _Problem, is_collision_free: CollisionFreeFn | None, lo: np.ndarray | None,
                hi: np.ndarray | None, t0: float, s0: float, n_bad: int, passes: int,
                inserted: int) -> TimingError:
    """The error for a timed trajectory still invalid at time ``t0`` (path parameter ``s0``) after
    every repair pass, saying whether the straight segment there is itself invalid."""
    where = _source_location(prob, s0)
    # is the straight segment itself invalid there? (then no timing can help)
    f = float(np.interp(s0, prob.s_knots, prob.knot_source_index))
    i = min(int(math.floor(f)), len(prob.source) - 2)
    q_poly = prob.source[i] + (f - i) * (prob.source[i + 1] - prob.source[i])
    own = bool(_invalid_mask(q_poly[None, :], is_collision_free, lo, hi, prob.opts.position_tolerance)[0])
    hint = (
        "the straight segment of the input path is itself invalid there: re-plan it"
        if own
        else "give the planner's path more clearance or more waypoints"
    )
    return TimingError(
        f"the timed trajectory leaves the valid region at t={t0:.4f} s, {where} of the input "
        f"path ({n_bad} invalid samples) and {passes} densification passes "
        f"({inserted} inserted waypoints) did not fix it; {hint}"
    )
