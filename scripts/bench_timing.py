"""Benchmark manipplan.timing: TOPP-RA retiming time and durations vs the trapezoidal baseline.

    python scripts/bench_timing.py [--trials 30] [--waypoints 10] [--seed 0] [--grid-step 0.2]

Times ``retime`` (build + TOPP-RA + 1 kHz validation + repairs) on seeded random 7-DOF paths
(waypoints uniform in [-2, 2]^7) under one robot's limits (Panda-like vmax, amax), and under
random limits per path (vmax 1.5-2.5 rad/s, amax 5-15 rad/s^2; toppra's constraint objects are
then rebuilt every call), a dense planner-like path family, and the Panda of example-robot-data
with a torque constraint (Pinocchio RNEA). Each path is timed ``--repeat`` times and the fastest
run counts (the machine is shared). Goal: median <= 15 ms for a 7-DOF path of ~10 waypoints.
"""

from __future__ import annotations

import argparse
import importlib.metadata
import statistics
import time

import numpy as np

from manipplan.timing import TimingOptions, compare_to_trapezoidal, retime

PANDA_VMAX = np.array([2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61])  # [rad/s]
PANDA_AMAX = np.array([15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0])  # [rad/s^2]


def _random_problem(rng: np.random.Generator, n: int, k: int):
    return rng.uniform(-2.0, 2.0, (k, n)), rng.uniform(1.5, 2.5, n), rng.uniform(5.0, 15.0, n)


def _fixed_limits_problem(rng: np.random.Generator, k: int):
    return rng.uniform(-2.0, 2.0, (k, 7)), PANDA_VMAX, PANDA_AMAX


def _dense_problem(rng: np.random.Generator, n: int, k: int):
    """k waypoints along a random smooth curve, like an unsimplified planner path."""
    s = np.linspace(0.0, 1.0, k)[:, None]
    phase = rng.uniform(0, 2 * np.pi, n)
    amp = rng.uniform(0.4, 1.0, n)
    return amp * np.sin(2 * np.pi * s + phase), rng.uniform(1.5, 2.5, n), rng.uniform(5.0, 15.0, n)


def _panda():
    try:
        import pinocchio as pin
    except ImportError:
        return None
    files = importlib.metadata.files("example-robot-data") or []
    urdf = next((f for f in files if str(f).endswith("panda_description/urdf/panda.urdf")), None)
    if urdf is None:
        return None
    model = pin.buildModelFromUrdf(str(urdf.locate()))
    lock = [model.getJointId(j) for j in ("panda_finger_joint1", "panda_finger_joint2")]
    model = pin.buildReducedModel(model, lock, pin.neutral(model))
    data = model.createData()

    def rnea(q, qd, qdd):
        return pin.rnea(model, data, q, qd, qdd)

    return model, rnea


def _run(label: str, problems, opts: TimingOptions, repeat: int, **kw) -> None:
    """Per problem: the fastest of ``repeat`` runs (the machine is shared), then the median."""
    ms, solve_ms, savings, t_opt, t_trap, repairs, grid = [], [], [], [], [], [], []
    for path, vmax, amax in problems:
        names = [f"j{i + 1}" for i in range(path.shape[1])]
        best = best_solve = np.inf
        for _ in range(repeat):
            t0 = time.perf_counter()
            traj = retime(path, vmax, amax, joint_names=names, options=opts, **kw)
            best = min(best, time.perf_counter() - t0)
            best_solve = min(best_solve, traj.solve_time_s)
        ms.append(1e3 * best)
        solve_ms.append(1e3 * best_solve)
        a, b, c = compare_to_trapezoidal(traj)
        t_opt.append(a)
        t_trap.append(b)
        savings.append(c)
        repairs.append(traj.limit_repairs)
        grid.append(len(traj.gridpoints))
    print(
        f"{label:<34} median {statistics.median(ms):6.1f} ms (TOPP-RA solve {statistics.median(solve_ms):5.1f} ms, "
        f"p90 {np.percentile(ms, 90):6.1f} ms) | grid {statistics.median(grid):5.0f} | "
        f"T_topp {np.mean(t_opt):6.2f} s vs T_trap {np.mean(t_trap):6.2f} s, saving "
        f"mean {np.mean(savings):5.1f} % [min {np.min(savings):5.1f}, max {np.max(savings):5.1f}] | "
        f"repairs {sum(repairs)}"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=30)
    ap.add_argument("--waypoints", type=int, default=10)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--grid-step", type=float, default=TimingOptions().grid_step)
    ap.add_argument("--repeat", type=int, default=3, help="runs per problem; the fastest counts")
    args = ap.parse_args()

    rng = np.random.default_rng(args.seed)
    opts = TimingOptions(grid_step=args.grid_step)
    fixed = [_fixed_limits_problem(rng, args.waypoints) for _ in range(args.trials)]
    problems = [_random_problem(rng, 7, args.waypoints) for _ in range(args.trials)]
    warm = problems[0]
    retime(*warm, joint_names=[f"j{i}" for i in range(7)], options=opts)  # imports, caches

    r = args.repeat
    print(
        f"manipplan.timing benchmark: {args.trials} paths, seed {args.seed}, grid_step {args.grid_step}, "
        f"best of {r} runs per path; times include TOPP-RA + 1 kHz validation + repairs"
    )
    _run(f"7-DOF {args.waypoints} wp, Panda-like limits", fixed, opts, r)
    _run(f"7-DOF {args.waypoints} wp, random limits", problems, opts, r)
    _run(
        "  same, stop at corners > 130 deg",
        problems,
        TimingOptions(grid_step=args.grid_step, stop_angle_deg=130.0),
        r,
    )
    _run(
        "  same, no trapezoidal fallback",
        problems,
        TimingOptions(grid_step=args.grid_step, trapezoidal_fallback=False),
        r,
    )
    _run(
        "  same, plain spline (no resampling)",
        problems,
        TimingOptions(grid_step=args.grid_step, max_knot_spacing=None, trapezoidal_fallback=False),
        r,
    )
    dense = [_dense_problem(rng, 7, 40) for _ in range(args.trials)]
    _run("dense planner-like 7-DOF, 40 wp", dense, opts, r)

    panda = _panda()
    if panda is None:
        print("torque: pinocchio / example-robot-data not available, skipped")
        return
    model, rnea = panda
    lo, hi = model.lowerPositionLimit, model.upperPositionLimit
    tq = [
        (
            rng.uniform(0.8 * lo, 0.8 * hi, (args.waypoints, 7)),
            model.velocityLimit.copy(),
            np.full(7, 10.0),
        )
        for _ in range(args.trials)
    ]
    topts = TimingOptions(grid_step=args.grid_step, use_torque=True)
    _run("Panda, no torque limit", tq, opts, r)
    _run(
        "Panda + RNEA torque (URDF effort)",
        tq,
        topts,
        r,
        torque_fn=rnea,
        effort_max=model.effortLimit.copy(),
    )
    tight = np.maximum(0.6 * model.effortLimit, [1, 60, 1, 30, 1, 3, 1])  # stays above gravity
    _run("Panda + RNEA torque (60 % effort)", tq, topts, r, torque_fn=rnea, effort_max=tight)


if __name__ == "__main__":
    main()
