"""Tests of manipplan.timing: TOPP-RA retiming, limit validation, repairs, trapezoidal baseline."""

from __future__ import annotations

import dataclasses
import importlib.metadata

import numpy as np
import pytest

from manipplan.errors import TimingError
from manipplan.timing import (
    TimingOptions,
    Trajectory,
    check_limits,
    collision_samples,
    compare_to_trapezoidal,
    max_deviation_from_polyline,
    peak_torque_utilisation,
    retime,
    retime_validated,
    trapezoidal,
)

VEL_TOL = 1e-3
ACC_TOL = 1e-2
RATE = 1000.0


def names(n: int) -> list[str]:
    return [f"j{i + 1}" for i in range(n)]


def random_problem(seed: int, n: int, k: int | None = None):
    """Seeded random path of 3-12 waypoints in [-2, 2]^n with realistic limits."""
    rng = np.random.default_rng(seed)
    k = int(rng.integers(3, 13)) if k is None else k
    path = rng.uniform(-2.0, 2.0, (k, n))
    vmax = rng.uniform(1.5, 2.5, n)  # [rad/s]
    amax = rng.uniform(5.0, 15.0, n)  # [rad/s^2]
    return path, vmax, amax


def distance_to_polyline(q: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """Independent reference: distance of each row of q to the polyline through poly."""
    best = np.full(len(q), np.inf)
    for a, b in zip(poly[:-1], poly[1:], strict=True):
        d = b - a
        lam = np.clip((q - a) @ d / (d @ d), 0.0, 1.0)
        best = np.minimum(best, np.linalg.norm(q - a - lam[:, None] * d, axis=1))
    return best


def assert_within_limits(traj, vmax, amax):
    t, q, qd, qdd = traj.sample_uniform(RATE)
    assert np.all(np.diff(t) > 0) and np.max(np.diff(t)) <= 1.0 / RATE + 1e-12
    assert np.all(np.isfinite(q)) and np.all(np.isfinite(qd)) and np.all(np.isfinite(qdd))
    assert np.all(np.abs(qd) <= vmax * (1 + VEL_TOL)), np.max(np.abs(qd) / vmax)
    assert np.all(np.abs(qdd) <= amax * (1 + ACC_TOL)), np.max(np.abs(qdd) / amax)
    return t, q, qd, qdd


# ---------------------------------------------------------------------------- options


def test_options_are_validated_with_timing_error():
    for bad in (
        {"velocity_scaling": 0.0},
        {"velocity_scaling": 1.5},
        {"acceleration_scaling": -0.1},
        {"acceleration_scaling": float("nan")},
        {"grid_points": 1},
        {"sample_rate_hz": 0.0},
        {"max_limit_repairs": -1},
        {"stop_angle_deg": 200.0},
        {"max_knot_spacing": 0.0},
    ):
        with pytest.raises(TimingError):
            TimingOptions(**bad)
    opts = TimingOptions(velocity_scaling=0.5)
    with pytest.raises(dataclasses.FrozenInstanceError):
        opts.velocity_scaling = 1.0  # type: ignore[misc]
    with pytest.raises(TypeError):
        TimingOptions(0.5)  # type: ignore[misc]  # keyword-only


# ---------------------------------------------------------------------------- limits on random paths


@pytest.mark.parametrize("n", [6, 7])
@pytest.mark.parametrize("seed", [0, 1, 2, 3, 4])
def test_random_paths_respect_limits_and_endpoints(seed, n):
    path, vmax, amax = random_problem(seed, n)
    traj = retime(path, vmax, amax, joint_names=names(n))
    assert isinstance(traj, Trajectory)
    assert traj.duration > 0
    t, q, qd, qdd = assert_within_limits(traj, vmax, amax)
    # endpoints match the path's, at rest
    np.testing.assert_allclose(q[0], path[0], atol=1e-9)
    np.testing.assert_allclose(q[-1], path[-1], atol=1e-9)
    np.testing.assert_allclose(qd[0], 0.0, atol=1e-9)
    np.testing.assert_allclose(qd[-1], 0.0, atol=1e-9)
    # passes through every input waypoint
    src = traj.waypoint_source_index
    on_input = np.isclose(src, np.round(src))
    q_wp = traj.sample(traj.waypoint_times[on_input])[0]
    np.testing.assert_allclose(q_wp, path[np.round(src[on_input]).astype(int)], atol=1e-7)
    # the attached report agrees
    assert traj.limits is not None and traj.limits.ok and traj.limits.at_rest
    assert traj.limits.rate_hz == RATE
    assert traj.limit_repairs >= 0


@pytest.mark.parametrize("seed", range(8))
def test_trapezoidal_is_not_faster_than_toppra(seed):
    n = 6 + seed % 2
    path, vmax, amax = random_problem(100 + seed, n)
    traj = retime(path, vmax, amax, joint_names=names(n))
    trap = trapezoidal(path, vmax, amax)
    t_opt, t_trap, saving = compare_to_trapezoidal(traj)
    assert t_trap == pytest.approx(trap.duration)
    # TOPP-RA never loses to stop-and-go beyond its grid discretisation (<= 0.5 %)
    assert t_trap >= t_opt * (1 - 0.005), (t_opt, t_trap)
    assert saving == pytest.approx(100 * (1 - t_opt / t_trap))


def test_toppra_saving_on_a_dense_planner_like_path():
    # 40 waypoints along a smooth curve (like an unsimplified planner path): stopping at each is slow
    s = np.linspace(0, 1, 40)[:, None]
    path = np.hstack([np.sin(2 * np.pi * s + k) * (0.5 + 0.1 * k) for k in range(7)])
    vmax, amax = np.full(7, 2.0), np.full(7, 10.0)
    traj = retime(path, vmax, amax, joint_names=names(7))
    _, _, saving = compare_to_trapezoidal(traj)
    assert saving > 30.0
    assert_within_limits(traj, vmax, amax)


def test_two_waypoints_equal_trapezoid_and_stay_on_the_line():
    path, vmax, amax = random_problem(7, 7, k=2)
    traj = retime(path, vmax, amax, joint_names=names(7))
    trap = trapezoidal(path, vmax, amax)
    assert traj.duration == pytest.approx(trap.duration, rel=5e-3)
    assert max_deviation_from_polyline(traj) < 1e-9


def test_trapezoidal_answers_are_kept_for_the_same_inputs_only():
    """The baseline of the same path and limits is the profile computed before (read-only, so
    shared safely); another path, limit or scaling gets its own, and lists are not kept."""
    path, vmax, amax = random_problem(5, 7, k=5)
    a = trapezoidal(path, vmax, amax)
    assert trapezoidal(path.copy(), vmax.copy(), amax.copy()) is a
    with pytest.raises(ValueError):
        a.segment_durations[0] = 0.0
    other = path.copy()
    other[2, 0] += 0.1
    b = trapezoidal(other, vmax, amax)
    assert b is not a and b.duration != a.duration
    assert trapezoidal(path, 2 * vmax, amax).duration < a.duration
    assert trapezoidal(path, vmax, amax, velocity_scaling=0.5).duration > a.duration
    assert trapezoidal(path.tolist(), vmax, amax) is not a  # not kept, the same answer
    assert trapezoidal(path.tolist(), vmax, amax).duration == a.duration


def test_scaling_slows_the_trajectory_down():
    path, vmax, amax = random_problem(11, 6)
    full = retime(path, vmax, amax, joint_names=names(6))
    slow = retime(
        path,
        vmax,
        amax,
        joint_names=names(6),
        options=TimingOptions(velocity_scaling=0.5, acceleration_scaling=0.25),
    )
    assert slow.duration > 1.5 * full.duration
    assert_within_limits(slow, 0.5 * vmax, 0.25 * amax)
    np.testing.assert_allclose(slow.velocity_limits, 0.5 * vmax)


def test_sampling_matches_toppra_const_accel_parametrizer():
    import toppra

    path, vmax, amax = random_problem(5, 7, k=5)
    one_piece = TimingOptions(stop_angle_deg=None, trapezoidal_fallback=False)
    traj = retime(path, vmax, amax, joint_names=names(7), options=one_piece)
    assert traj.stop_source_indices == (0, 4)
    ref = toppra.parametrizer.ParametrizeConstAccel(
        toppra.SplineInterpolator(traj.waypoint_s, traj.waypoints), traj.gridpoints, traj.sd
    )
    assert ref.duration == pytest.approx(traj.duration, rel=1e-12)
    ts = np.linspace(0.0, traj.duration * 0.999, 37)
    q, qd, qdd = traj.sample(ts)
    np.testing.assert_allclose(q, ref(ts, 0), atol=1e-9)
    np.testing.assert_allclose(qd, ref(ts, 1), atol=1e-9)
    np.testing.assert_allclose(qdd, ref(ts, 2), atol=1e-7)


def test_sample_scalar_array_and_clamping():
    path, vmax, amax = random_problem(3, 6, k=4)
    traj = retime(path, vmax, amax, joint_names=names(6))
    q, qd, qdd = traj.sample(0.5 * traj.duration)
    assert q.shape == qd.shape == qdd.shape == (6,)
    qa, _, _ = traj.sample(np.array([0.5 * traj.duration]))
    assert qa.shape == (1, 6)
    np.testing.assert_allclose(qa[0], q)
    q_before, qd_before, qdd_before = traj.sample(-1.0)
    np.testing.assert_allclose(q_before, path[0], atol=1e-12)
    assert not qd_before.any() and not qdd_before.any()
    q_after, qd_after, _ = traj.sample(traj.duration + 5.0)
    np.testing.assert_allclose(q_after, path[-1], atol=1e-9)
    assert not qd_after.any()
    with pytest.raises(TimingError):
        traj.sample(float("nan"))


def test_stops_at_sharp_corners_only_when_asked():
    # a near reversal at waypoint 1
    path = np.array([[0.0, 0, 0], [1.5, 0.2, 0], [0.1, 0.4, 0.1], [0.1, 1.6, 0.3]])
    vmax, amax = np.full(3, 2.0), np.full(3, 8.0)

    def speed_at_waypoint(traj, i):
        t = traj.waypoint_times[np.isclose(traj.waypoint_source_index, i)][0]
        return np.max(np.abs(traj.sample(t)[1]))

    stopping = retime(
        path, vmax, amax, joint_names=names(3), options=TimingOptions(stop_angle_deg=130.0)
    )
    assert stopping.stop_source_indices == (0, 1, 3)
    assert speed_at_waypoint(stopping, 1) < 1e-9
    blended = retime(
        path,
        vmax,
        amax,
        joint_names=names(3),
        options=TimingOptions(stop_angle_deg=None, trapezoidal_fallback=False),
    )
    assert blended.stop_source_indices == (0, 3)
    assert speed_at_waypoint(blended, 1) > 0.05
    for tr in (stopping, blended):
        assert_within_limits(tr, vmax, amax)


def test_trapezoidal_fallback_stops_where_blending_loses():
    # a near reversal: the blended corner is slower than stopping, so the default stops there
    path = np.array([[0.0, 0.0], [2.0, 0.1], [0.0, 0.2]])
    vmax, amax = np.full(2, 2.0), np.full(2, 20.0)
    nofb = retime(
        path, vmax, amax, joint_names=names(2), options=TimingOptions(trapezoidal_fallback=False)
    )
    trap = trapezoidal(path, vmax, amax)
    assert nofb.duration > trap.duration  # blending loses here
    traj = retime(path, vmax, amax, joint_names=names(2))
    assert traj.stop_source_indices == (0, 1, 2)
    assert traj.duration <= trap.duration * 1.005
    assert max_deviation_from_polyline(traj) < 1e-9  # straight pieces: exactly the polyline


# ---------------------------------------------------------------------------- degenerate input


def test_single_waypoint_gives_a_zero_duration_trajectory():
    q0 = np.array([0.1, -0.2, 0.3])
    traj = retime(q0[None, :], np.ones(3), np.ones(3), joint_names=names(3))
    assert traj.duration == 0.0
    t, q, qd, qdd = traj.sample_uniform(RATE)
    assert len(t) == 1
    np.testing.assert_allclose(q[0], q0)
    assert not qd.any() and not qdd.any()
    # only duplicates of one point: the same
    traj2 = retime(np.tile(q0, (4, 1)), np.ones(3), np.ones(3), joint_names=names(3))
    assert traj2.duration == 0.0


def test_duplicate_consecutive_waypoints_are_merged():
    path, vmax, amax = random_problem(9, 6, k=5)
    dup = np.vstack([path[:2], path[1:2], path[2:], path[-1:]])
    a = retime(path, vmax, amax, joint_names=names(6))
    b = retime(dup, vmax, amax, joint_names=names(6))
    assert b.duration == pytest.approx(a.duration, rel=1e-9)
    assert len(b.source_waypoints) == len(dup)
    assert_within_limits(b, vmax, amax)


@pytest.mark.parametrize(
    "mutate, match",
    [
        (
            lambda p, v, a: (np.where(np.arange(p.size).reshape(p.shape) == 7, np.nan, p), v, a),
            "waypoint 1",
        ),
        (lambda p, v, a: (p, np.where(np.arange(len(v)) == 2, 0.0, v), a), "vmax"),
        (lambda p, v, a: (p, v, -a), "amax"),
        (lambda p, v, a: (p, v[:-1], a), "shape"),
        (lambda p, v, a: (p[:, :-1], v, a), "columns"),
        (lambda p, v, a: (p[0], v, a), "shape"),
    ],
)
def test_nonsense_input_raises_timing_error(mutate, match):
    path, vmax, amax = random_problem(1, 6, k=4)
    p, v, a = mutate(path, vmax, amax)
    with pytest.raises(TimingError, match=match):
        retime(p, v, a, joint_names=names(6))


def test_bad_joint_names_and_torque_options():
    path, vmax, amax = random_problem(1, 6, k=4)
    with pytest.raises(TimingError, match="duplicates"):
        retime(path, vmax, amax, joint_names=["a"] * 6)
    with pytest.raises(TimingError, match="torque_fn"):
        retime(path, vmax, amax, joint_names=names(6), options=TimingOptions(use_torque=True))


# ---------------------------------------------------------------------------- repairs


COARSE = {
    "grid_points": 30,
    "end_refinement": 0,
    "trapezoidal_fallback": False,
    "max_knot_spacing": None,
    "stop_angle_deg": 130.0,
}


def test_coarse_grid_is_repaired_and_counted():
    path, vmax, amax = random_problem(4, 7, k=8)
    traj = retime(path, vmax, amax, joint_names=names(7), options=TimingOptions(**COARSE))
    assert traj.limit_repairs >= 1
    fine = retime(
        path,
        vmax,
        amax,
        joint_names=names(7),
        options=TimingOptions(**{**COARSE, "grid_points": 400}),
    )
    assert traj.duration < 1.2 * fine.duration  # no stall (TOPP-RA creeping through an interval)
    assert traj.limits is not None and traj.limits.ok
    assert_within_limits(traj, vmax, amax)


def test_stall_on_a_coarse_grid_is_an_error_when_repairs_are_off():
    path, vmax, amax = random_problem(4, 7, k=8)
    with pytest.raises(TimingError, match="nearly stops.*waypoints"):
        retime(
            path,
            vmax,
            amax,
            joint_names=names(7),
            options=TimingOptions(**COARSE, max_limit_repairs=0),
        )


def test_unrepairable_violation_names_joint_and_excess():
    path, vmax, amax = random_problem(4, 7, k=8)
    with pytest.raises(TimingError, match=r"joint 'j\d+'.*%"):
        retime(
            path,
            vmax,
            amax,
            joint_names=names(7),
            options=TimingOptions(**{**COARSE, "grid_points": 40}, max_limit_repairs=0),
        )


# ---------------------------------------------------------------------------- check_limits


def test_check_limits_reports_worst_violation():
    path, vmax, amax = random_problem(2, 6, k=4)
    traj = retime(path, vmax, amax, joint_names=names(6))
    ok = check_limits(traj, vmax, amax)
    assert ok.ok and ok.violations == ()
    assert ok.worst is not None and ok.worst.excess <= VEL_TOL
    tight = vmax.copy()
    tight[3] *= 0.5
    bad = check_limits(traj, tight, amax)
    assert not bad.ok
    worst = bad.worst
    assert worst.quantity == "velocity" and worst.joint == "j4"
    assert 0 <= worst.time <= traj.duration
    _, _, qd, _ = traj.sample_uniform(RATE)
    assert abs(worst.value) == pytest.approx(np.max(np.abs(qd[:, 3])))
    assert (
        worst.excess == pytest.approx(np.max(np.abs(qd[:, 3])) / tight[3] - 1)
        and worst.excess > 0.3
    )
    assert "j4" in worst.describe()
    # position limits
    lo = np.min(path, axis=0) - 0.5
    hi = np.max(path, axis=0) + 0.5
    assert check_limits(traj, vmax, amax, position_lower=lo, position_upper=hi).ok
    hi2 = hi.copy()
    hi2[0] = np.max(path[:, 0]) - 0.1  # a waypoint is beyond this
    rep = check_limits(traj, vmax, amax, position_lower=lo, position_upper=hi2)
    assert not rep.ok and rep.worst.quantity == "position" and rep.worst.joint == "j1"


def test_csv_export(tmp_path):
    path, vmax, amax = random_problem(6, 6, k=3)
    traj = retime(path, vmax, amax, joint_names=names(6))
    out = traj.to_csv(tmp_path / "traj.csv", rate_hz=250.0)
    lines = out.read_text().splitlines()
    header = lines[0].split(",")
    assert (
        header[0] == "t" and header[1] == "q_j1" and header[7] == "qd_j1" and header[13] == "qdd_j1"
    )
    assert len(header) == 1 + 3 * 6
    data = np.loadtxt(out, delimiter=",", skiprows=1)
    assert data.shape == (len(traj.sample_uniform(250.0)[0]), 19)
    assert data[-1, 0] == pytest.approx(traj.duration)
    np.testing.assert_allclose(data[-1, 1:7], path[-1], atol=1e-8)


# ---------------------------------------------------------------------------- torque


def test_torque_limits_with_an_analytic_model():
    rng = np.random.default_rng(21)
    n = 6
    path, vmax, amax = random_problem(21, n, k=5)
    M = np.diag(rng.uniform(0.5, 2.0, n))  # [kg m^2]
    g = rng.uniform(1.0, 3.0, n)  # [N m]

    def tau(q, qd, qdd):
        return M @ qdd + g * np.cos(q) + 0.1 * qd * np.abs(qd)

    free = retime(path, vmax, amax, joint_names=names(n))
    util_free = peak_torque_utilisation(free, tau, np.ones(n))
    effort = np.maximum(np.max(g) * 1.05, 0.5 * util_free)  # holds every pose, binds in motion
    assert np.any(peak_torque_utilisation(free, tau, effort) > 1.05)  # the constraint must bind
    opts = TimingOptions(use_torque=True)
    traj = retime(
        path, vmax, amax, joint_names=names(n), options=opts, torque_fn=tau, effort_max=effort
    )
    assert traj.duration > free.duration
    # the stop-and-go fallback compares torque-limited versions, never makes things slower
    no_fallback = TimingOptions(use_torque=True, trapezoidal_fallback=False)
    plain = retime(
        path,
        vmax,
        amax,
        joint_names=names(n),
        options=no_fallback,
        torque_fn=tau,
        effort_max=effort,
    )
    assert traj.duration <= plain.duration * (1 + 1e-9)
    assert np.all(traj.limits.torque_utilisation <= 1 + 1e-2)
    assert np.all(peak_torque_utilisation(traj, tau, effort) <= 1 + 1e-2)
    assert_within_limits(traj, vmax, amax)


def test_torque_that_cannot_hold_the_pose_is_an_error():
    path, vmax, amax = random_problem(3, 6, k=3)

    def tau(q, qd, qdd):
        return qdd + 5.0

    with pytest.raises(TimingError, match="hold the pose"):
        retime(
            path,
            vmax,
            amax,
            joint_names=names(6),
            options=TimingOptions(use_torque=True),
            torque_fn=tau,
            effort_max=np.full(6, 4.0),
        )


@pytest.fixture(scope="module")
def panda():
    pin = pytest.importorskip("pinocchio")
    files = importlib.metadata.files("example-robot-data") or []
    urdf = next(f for f in files if str(f).endswith("panda_description/urdf/panda.urdf"))
    model = pin.buildModelFromUrdf(str(urdf.locate()))
    lock = [model.getJointId(j) for j in ("panda_finger_joint1", "panda_finger_joint2")]
    model = pin.buildReducedModel(model, lock, pin.neutral(model))
    data = model.createData()

    def rnea(q, qd, qdd):
        return pin.rnea(model, data, q, qd, qdd)

    return model, rnea, [model.names[i] for i in range(1, model.njoints)]


def test_torque_limits_with_pinocchio_rnea_on_panda(panda):
    model, rnea, joint_names = panda
    rng = np.random.default_rng(3)
    lo, hi = model.lowerPositionLimit, model.upperPositionLimit
    path = rng.uniform(lo * 0.8, hi * 0.8, (5, 7))
    vmax, amax = model.velocityLimit.copy(), np.full(7, 10.0)
    free = retime(path, vmax, amax, joint_names=joint_names)
    _, q, qd, qdd = free.sample_uniform(100.0)
    static = np.max(np.abs([rnea(x, 0 * x, 0 * x) for x in q]), axis=0)
    dynamic = np.max(np.abs([rnea(*x) for x in zip(q, qd, qdd, strict=True)]), axis=0)
    effort = np.maximum(np.maximum(1.15 * static, 0.6 * dynamic), 0.05)
    assert np.any(peak_torque_utilisation(free, rnea, effort) > 1.1)
    traj = retime(
        path,
        vmax,
        amax,
        joint_names=joint_names,
        options=TimingOptions(use_torque=True),
        torque_fn=rnea,
        effort_max=effort,
    )
    assert traj.duration > free.duration
    assert np.all(peak_torque_utilisation(traj, rnea, effort) <= 1 + 1e-2)
    assert_within_limits(traj, vmax, amax)
    np.testing.assert_allclose(traj.effort_limits, effort)


# ---------------------------------------------------------------------------- collision repair


def test_collision_repair_densifies_until_the_spline_hugs_the_polyline():
    path, vmax, amax = random_problem(12, 7, k=6)
    limit = 0.02  # [rad] the fake checker forbids leaving the checked polyline by more

    calls = []

    def is_free(q):
        calls.append(len(q))
        return distance_to_polyline(q, path) <= limit

    plain = retime(path, vmax, amax, joint_names=names(7))
    assert max_deviation_from_polyline(plain) > limit  # the repair is needed
    traj = retime_validated(path, vmax, amax, joint_names=names(7), is_collision_free=is_free)
    assert traj.path_repairs >= 1 and traj.inserted_waypoints > 0
    t, q = collision_samples(traj, max_step=0.005)
    assert np.max(np.linalg.norm(np.diff(q, axis=0), axis=1)) <= 0.005 * 1.01
    assert np.all(distance_to_polyline(q, path) <= limit)
    assert max_deviation_from_polyline(traj) <= limit
    assert_within_limits(traj, vmax, amax)
    np.testing.assert_allclose(traj.sample(traj.duration)[0], path[-1], atol=1e-9)
    assert calls[0] == len(path)  # the waypoints themselves are checked first


def test_certify_replaces_the_sample_check_and_densifies_refused_pieces():
    """With ``certify`` (pieces of the spline refused as a whole, like the certified validator),
    the refused pieces are densified until every piece is accepted; the sample check is not used
    on the samples (only on the input waypoints)."""
    path, vmax, amax = random_problem(12, 7, k=6)
    limit = 0.02
    sample_calls = []
    refused_total = []

    def is_free(q):
        sample_calls.append(len(q))
        return np.ones(len(q), dtype=bool)

    def certify(traj):  # refuse every piece that strays more than ``limit`` from the polyline
        x = traj._spline.x
        bad = []
        for k in range(len(x) - 1):
            s = np.linspace(x[k], x[k + 1], 40)
            q = traj._spline(s)
            if np.any(distance_to_polyline(q, path) > limit):
                bad.append(k)
        refused_total.append(len(bad))
        return np.array(bad, dtype=int)

    traj = retime_validated(path, vmax, amax, joint_names=names(7), is_collision_free=is_free,
                            certify=certify)
    assert refused_total[0] > 0 and refused_total[-1] == 0  # repaired until all certified
    assert traj.path_repairs >= 1 and traj.inserted_waypoints > 0
    assert sample_calls == [len(path)]  # only the input waypoints went through is_collision_free
    _t, q = collision_samples(traj, max_step=0.005)
    assert np.all(distance_to_polyline(q, path) <= limit * 1.05)
    assert_within_limits(traj, vmax, amax)


def _far_pieces(path, limit):
    """A ``certify`` for retime_validated: the spline pieces of a trajectory (or of the geometry)
    that stray more than ``limit`` [rad] from the polyline ``path``."""
    def refuse(traj):
        x = traj._spline.x
        return np.array([k for k in range(len(x) - 1)
                         if np.any(distance_to_polyline(traj._spline(np.linspace(x[k], x[k + 1], 40)), path) > limit)],
                        dtype=int)

    return refuse


def _all_free(q):
    return np.ones(len(q), dtype=bool)


def test_only_a_geometric_certify_is_asked_before_timing():
    """A ``certify`` is given timed trajectories only, unless it says it reads the geometry alone
    (``geometric = True``): then the path's geometry is certified first, and its refused pieces
    densified before TOPP-RA runs; both ways end with every piece accepted."""
    from manipplan.timing import Trajectory

    path, vmax, amax = random_problem(12, 7, k=6)
    limit = 0.02

    refuse = _far_pieces(path, limit)  # every piece straying more than ``limit`` from the polyline

    seen: dict[str, list] = {"plain": [], "geometric": []}

    def plain(traj):
        seen["plain"].append((type(traj).__name__, len(refuse(traj))))
        return refuse(traj)

    def geometric(traj):
        seen["geometric"].append((type(traj).__name__, len(refuse(traj))))
        return refuse(traj)

    geometric.geometric = True  # type: ignore[attr-defined]
    for name, fn in (("plain", plain), ("geometric", geometric)):
        traj = retime_validated(path, vmax, amax, joint_names=names(7), certify=fn,
                                is_collision_free=_all_free)
        assert traj.path_repairs >= 1 and seen[name][-1][1] == 0
    assert {t for t, _ in seen["plain"]} == {Trajectory.__name__}
    kinds = [t for t, _ in seen["geometric"]]
    assert kinds[0] == "_Geometry" and kinds[-1] == Trajectory.__name__
    assert seen["geometric"][0][1] > 0  # refused before any timing


def test_a_certificate_begun_beside_timing_gives_the_same_trajectory():
    """A geometric ``certify`` with ``begin`` (its certificate run while TOPP-RA times the path,
    as ``CertifiedValidator.piece_certifier``): the same repairs, waypoints and timing as without
    ``begin``; a timing of a refused geometry is discarded (asked about the same geometries)."""
    path, vmax, amax = random_problem(12, 7, k=6)
    limit = 0.02

    refuse = _far_pieces(path, limit)

    asked: dict[str, list] = {"sync": [], "begun": []}

    class Sync:
        geometric = True

        def __call__(self, traj):
            asked["sync"].append(type(traj).__name__)
            return refuse(traj)

    class Begun(Sync):
        def __call__(self, traj):
            asked["begun"].append(type(traj).__name__)
            return refuse(traj)

        def begin(self, traj):
            return lambda: self(traj)

    a = retime_validated(path, vmax, amax, joint_names=names(7), certify=Sync(),
                         is_collision_free=_all_free)
    b = retime_validated(path, vmax, amax, joint_names=names(7), certify=Begun(),
                         is_collision_free=_all_free)
    assert a.path_repairs >= 1 and (a.path_repairs, a.inserted_waypoints) == (b.path_repairs, b.inserted_waypoints)
    np.testing.assert_array_equal(a.waypoints, b.waypoints)
    assert a.duration == b.duration
    assert asked["sync"] == asked["begun"]


@pytest.mark.parametrize("ready_after", [0, 3, None])
def test_timing_of_a_refused_geometry_stops_when_its_certificate_answers(monkeypatch, ready_after):
    """With ``begin``, TOPP-RA asks the begun certificate (``Pending.ready``, a poll that never
    waits) once its constraints are set up and every few stage solves: a geometry refused by then
    is not timed to the end (GeometryRefused inside, densified at once); the trajectory is the
    one timed without ``begin``. ``ready_after``: polls answered "not yet" before "ready" (0: ready
    at the first; None: never ready while timing, so every timing runs to its end)."""
    from manipplan._pending import Pending
    from manipplan.timing import validated
    from manipplan.timing.prepare import GeometryRefused

    path, vmax, amax = random_problem(12, 7, k=6)
    limit = 0.02

    refuse = _far_pieces(path, limit)

    class Sync:
        geometric = True

        def __call__(self, traj):
            return refuse(traj)

    class Begun(Sync):
        def begin(self, traj):
            polls = [0]

            def ready():
                polls[0] += 1
                return ready_after is not None and polls[0] > ready_after

            return Pending(lambda: self(traj), ready)

    stopped = []
    retime_problem = validated._retime_problem

    def counted(prob):
        try:
            return retime_problem(prob)
        except GeometryRefused:
            stopped.append(len(prob.knots))
            raise

    monkeypatch.setattr(validated, "_retime_problem", counted)
    a = retime_validated(path, vmax, amax, joint_names=names(7), certify=Sync(), is_collision_free=_all_free)
    b = retime_validated(path, vmax, amax, joint_names=names(7), certify=Begun(), is_collision_free=_all_free)
    assert a.path_repairs >= 1 and (a.path_repairs, a.inserted_waypoints) == (b.path_repairs, b.inserted_waypoints)
    np.testing.assert_array_equal(a.waypoints, b.waypoints)
    np.testing.assert_array_equal(a.sd, b.sd)
    assert a.duration == b.duration
    assert len(stopped) == (0 if ready_after is None else a.path_repairs)


def test_collision_repair_gives_up_with_time_and_waypoint():
    path, vmax, amax = random_problem(12, 7, k=6)
    blocked = 0.5 * (
        path[2] + path[3]
    )  # an obstacle on the polyline itself: no densification helps

    def is_free(q):
        return np.linalg.norm(q - blocked, axis=1) > 0.05

    with pytest.raises(
        TimingError, match=r"t=\d+\.\d+ s, between waypoints 2 and 3.*itself invalid"
    ):
        retime_validated(
            path,
            vmax,
            amax,
            joint_names=names(7),
            is_collision_free=is_free,
            options=TimingOptions(max_path_repairs=2),
        )


def test_collision_of_an_input_waypoint_is_reported():
    path, vmax, amax = random_problem(12, 7, k=6)

    def is_free(q):
        return np.linalg.norm(q - path[3], axis=1) > 1e-6

    with pytest.raises(TimingError, match="input waypoint 3"):
        retime_validated(path, vmax, amax, joint_names=names(7), is_collision_free=is_free)


def test_validated_without_a_checker_respects_position_limits():
    path, vmax, amax = random_problem(8, 6, k=6)
    lo = np.min(path, axis=0) - 1e-3  # the polyline's own box: any overshoot is a violation
    hi = np.max(path, axis=0) + 1e-3
    traj = retime_validated(
        path, vmax, amax, joint_names=names(6), position_lower=lo, position_upper=hi
    )
    _, q = collision_samples(traj)
    assert np.all(q >= lo - 1e-9) and np.all(q <= hi + 1e-9)


def test_certified_retiming_respects_position_limits_without_sampling():
    """With ``certify`` (here: every piece accepted), the position limits are checked on each
    spline piece's exact joint range: the overshoots are densified away, and dense sampling of
    the result finds every sample inside the limits."""
    path, vmax, amax = random_problem(8, 6, k=6)
    lo = np.min(path, axis=0) - 1e-3  # the polyline's own box: any overshoot is a violation
    hi = np.max(path, axis=0) + 1e-3
    plain = retime(path, vmax, amax, joint_names=names(6))
    _, q0 = collision_samples(plain)
    assert np.any(q0 < lo) or np.any(q0 > hi)  # the bare spline overshoots (the case is real)
    traj = retime_validated(path, vmax, amax, joint_names=names(6), position_lower=lo, position_upper=hi,
                            certify=lambda tr: np.zeros(0, dtype=int))
    assert traj.path_repairs >= 1
    _, q = collision_samples(traj, max_step=0.001)
    assert np.all(q >= lo - 1e-9) and np.all(q <= hi + 1e-9)


# ---------------------------------------------------------------------------- trapezoidal baseline


def test_trapezoidal_profile_limits_and_stops():
    path, vmax, amax = random_problem(13, 7, k=6)
    trap = trapezoidal(path, vmax, amax, joint_names=names(7))
    t, q, qd, qdd = trap.sample_uniform(RATE)
    assert np.all(np.abs(qd) <= vmax * (1 + 1e-9))
    assert np.all(np.abs(qdd) <= amax * (1 + 1e-9))
    for k, tk in enumerate(trap.segment_start_times):
        qk, qdk, _ = trap.sample(tk)
        np.testing.assert_allclose(qk, path[k], atol=1e-9)
        np.testing.assert_allclose(qdk, 0.0, atol=1e-9)
    # on the polyline everywhere
    assert np.max(distance_to_polyline(q, path)) < 1e-9
    # the slowest joint saturates on every segment
    assert check_limits(trap, vmax, amax).worst.excess == pytest.approx(0.0, abs=1e-2)


def test_trapezoidal_closed_form():
    # one joint, distance 4, v 1, a 1: trapezoid of 4/1 + 1/1 = 5 s; distance 0.5: triangle 2 sqrt(0.5)
    trap = trapezoidal(np.array([[0.0], [4.0]]), [1.0], [1.0])
    assert trap.duration == pytest.approx(5.0)
    tri = trapezoidal(np.array([[0.0], [0.5]]), [1.0], [1.0])
    assert tri.duration == pytest.approx(2 * np.sqrt(0.5))
    # synchronized: joint 2 moves half as far, both arrive together
    sync = trapezoidal(np.array([[0.0, 0.0], [4.0, 2.0]]), [1.0, 1.0], [1.0, 1.0])
    assert sync.duration == pytest.approx(5.0)
    np.testing.assert_allclose(sync.sample(2.5)[0], [2.0, 1.0], atol=1e-12)
    assert trapezoidal(np.array([[1.0, 2.0]]), [1.0, 1.0], [1.0, 1.0]).duration == 0.0


def test_uniform_samples_are_shared_and_equal_sample_uniform():
    """The limit checks during and after retiming share one sampling of the trajectory at a rate:
    the same values as sample_uniform, read-only, shared by with_info copies, not by a retimed one."""
    path, vmax, amax = random_problem(11, 7)
    traj = retime(path, vmax, amax, joint_names=names(7))
    t, q, qd, qdd = traj.sample_uniform(1000.0)
    t2, q2, qd2, qdd2 = traj.uniform_samples(1000.0, positions=False)
    assert q2 is None and np.array_equal(t, t2) and np.array_equal(qd, qd2) and np.array_equal(qdd, qdd2)
    t3, q3, qd3, _ = traj.uniform_samples(1000.0)  # positions added to the cached entry
    assert np.array_equal(q, q3) and qd3 is qd2 and not qd3.flags.writeable
    copy = traj.with_info(path_repairs=3)
    assert copy.path_repairs == 3 and copy.uniform_samples(1000.0)[2] is qd3
    slower = traj.time_scaled(2.0)
    assert slower.uniform_samples(1000.0)[2] is not qd3
    assert np.array_equal(slower.uniform_samples(1000.0)[2], slower.sample_uniform(1000.0)[2])
    with pytest.raises(TypeError, match="change the motion"):
        traj.with_info(sd=traj.sd)


def test_grid_is_each_segments_linspace():
    """TOPP-RA's grid over a piece (``_make_grid``, built for all segments at once): each knot
    segment's ``np.linspace`` over its share of intervals (without its end) to the bit, the last
    knot, and the halved end intervals; with a given total, every knot is a grid point and every
    segment has an interval."""
    from manipplan._arrays import unique_sorted
    from manipplan.timing.prepare import _make_grid

    opts = TimingOptions()
    frac = 0.5 ** np.arange(1, opts.end_refinement + 1)
    rng = np.random.default_rng(8)
    for trial in range(200):
        n = int(rng.integers(2, 25))
        s = np.cumsum(np.r_[rng.uniform(0.0, 3.0), rng.uniform(1e-3, 2.0, n - 1)])
        seg, length = np.diff(s), s[-1] - s[0]
        if trial % 3:
            grid = _make_grid(s, opts, None)
            k = np.maximum(opts.min_intervals_per_segment,
                           np.ceil(seg / length * max(int(np.ceil(length / opts.grid_step)), 20))).astype(int)
            ref = np.concatenate([np.linspace(s[i], s[i + 1], k[i] + 1)[:-1] for i in range(n - 1)] + [s[-1:]])
            ref = unique_sorted(np.concatenate([ref, ref[0] + (ref[1] - ref[0]) * frac,
                                                ref[-1] - (ref[-1] - ref[-2]) * frac]))
            np.testing.assert_array_equal(grid, ref)
        else:
            grid = _make_grid(s, opts, int(rng.integers(2, 120)))
            assert set(s.tolist()) <= set(grid.tolist())
            assert all(((grid >= a) & (grid < b)).any() for a, b in zip(s[:-1], s[1:], strict=True))


def test_limit_peaks_per_joint_match_a_direct_computation() -> None:
    """check_limits' per-joint peaks (computed on the samples laid out joint by joint): the
    largest |value| / limit of each joint, at its first sample, and the positions' excess."""
    from manipplan.timing.limits import _peak, _position_peaks

    rng = np.random.default_rng(4)
    M, n = 3001, 6
    V = rng.normal(size=(M, n))
    V[[17, 400], 2] = [9.0, -9.0]  # a tie in |value|: the first sample is the peak's
    lim = rng.uniform(0.5, 2.0, n)
    t = np.arange(M) / 1000.0
    names = [f"j{k}" for k in range(n)]
    util, peaks = _peak("velocity", V, lim, t, names, 1e-3)
    ratio = np.abs(V) / lim
    for j, p in enumerate(peaks):
        k = int(np.flatnonzero(ratio[:, j] == ratio[:, j].max())[0])
        assert util[j] == ratio[k, j] and p.time == t[k] and p.value == V[k, j] and p.joint == names[j]
    assert peaks[2].time == t[17]
    bound = np.full(n, 1.5)
    for sign, b in ((1.0, bound), (-1.0, -bound)):
        for j, p in enumerate(_position_peaks(V, b, sign, t, names, 1e-9)):
            over = sign * (V[:, j] - b[j])
            k = int(np.argmax(over))
            assert p.excess == over[k] and p.value == V[k, j] and p.time == t[k]


def test_limit_checks_of_one_trajectory_share_their_peaks(monkeypatch: pytest.MonkeyPatch) -> None:
    """The limit checks during and after retiming measure the same samples: a trajectory's
    velocity and acceleration peaks at one rate, limits and tolerance are computed once (the
    retiming's own check, then the same report again), anew for other limits or tolerances, and
    for the same path slowed down."""
    from manipplan.timing import limits

    path = np.array([[0.0, 0.0, 0.0], [0.6, -0.4, 0.3], [1.0, 0.2, -0.5]])
    v, a = np.array([1.0, 1.2, 0.8]), np.array([3.0, 2.0, 4.0])
    traj = retime(path, v, a, joint_names=names(3))
    calls: list[str] = []
    real = limits._peak

    def counted(quantity, *args, **kw):  # noqa: ANN001, ANN002, ANN003, ANN202
        calls.append(quantity)
        return real(quantity, *args, **kw)

    monkeypatch.setattr(limits, "_peak", counted)
    first = check_limits(traj, v, a, rate_hz=RATE)
    assert calls == []  # measured by retime's own check of this trajectory
    direct = real("velocity", traj.sample_uniform(RATE)[2], v, traj.sample_uniform(RATE)[0], names(3), VEL_TOL)
    np.testing.assert_array_equal(first.velocity_utilisation, direct[0])
    again = check_limits(traj.with_info(limit_repairs=3), v, a, rate_hz=RATE)
    assert calls == []  # with_info keeps the motion's samples
    assert again.peaks == first.peaks
    again.velocity_utilisation[:] = 0.0  # each report owns its arrays
    assert check_limits(traj, v, a, rate_hz=RATE).velocity_utilisation.max() > 0.5
    check_limits(traj, v * 2.0, a, rate_hz=RATE, acceleration_tolerance=0.0)
    assert calls == ["velocity", "acceleration"]
    slow = check_limits(traj.time_scaled(2.0), v, a, rate_hz=RATE)
    assert calls[2:] == ["velocity", "acceleration"]
    np.testing.assert_allclose(slow.velocity_utilisation, first.velocity_utilisation / 2.0, rtol=1e-3)
