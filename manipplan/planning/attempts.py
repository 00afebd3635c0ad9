"""Several planning attempts within one time budget, the shortest solution kept.

MoveIt's ``num_planning_attempts`` (``MotionPlanRequest``): with more than one attempt, MoveIt's
OMPL interface (``ModelBasedPlanningContext::solve(timeout, count)``) runs ``count`` planners
under one termination condition, the request's ``allowed_planning_time`` for all of them
together; up to ``max_planning_threads`` at once (in parallel threads), the rest in further rounds
after them, and keeps the best (shortest) solution found.

manipplan runs the attempts one after another in this process, under one deadline: the ``ompl``
wheel's ``solve`` holds the GIL and calls back into Python for every state and motion, so two
solves in two threads take as long as one after the other (measured with
``scripts/bench_ompl_threads.py``: the second thread starts only when the first solve returns;
on the MBM problems 0.88x-1.11x, while each thread would also need its own collision checker,
10-26 ms to build against ~5 ms per attempt):

* a planner that stops at its first solution (RRTConnect, or an optimizing planner without
  ``optimize_full_time``) gets, for each attempt, all the time still left: a second attempt never
  takes time the first one needed, and runs only when the first one finished early;
* a planner that uses its whole budget (``optimize_full_time``, AORRTC) gets an equal share of
  what is left for each remaining attempt.

Each attempt has its own seed (``seed + k``); the shortest solved path (joint-space length)
is kept, ties going to the earlier attempt. What was run is in ``PlannerOutput.extra``:
``attempts_requested``, ``attempts`` (run), ``attempt_kept`` (1-based) and ``attempt_lengths`` [rad] (NaN: not solved).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import numpy as np

from .problem import Status
from .protocol import PlannerOutput

MIN_ATTEMPT_TIME = 0.005  # [s] an attempt with less time left is not started


def run_attempts(solve_once: Callable[[float, int], PlannerOutput], attempts: int, time_limit: float,
                 seed: int, *, full_time: bool, length: Callable[[np.ndarray], float],
                 seed_max: int = 2**32 - 1) -> PlannerOutput:
    """``attempts`` calls ``solve_once(time_limit_s, seed)`` within ``time_limit`` [s] in all
    (see the module docstring); the output of the shortest solution, with the counters of all
    attempts summed. One attempt: exactly ``solve_once(time_limit, seed)``."""
    if attempts <= 1:
        return solve_once(time_limit, seed)
    deadline = time.perf_counter() + time_limit
    outs: list[PlannerOutput] = []
    for k in range(attempts):
        left = deadline - time.perf_counter()
        if k and left < MIN_ATTEMPT_TIME:
            break
        budget = left / (attempts - k) if full_time else left
        outs.append(solve_once(max(budget, MIN_ATTEMPT_TIME), (seed + k) % (seed_max + 1)))
    lengths = [length(o.path) if o.status is Status.SOLVED and o.path is not None else math.nan for o in outs]
    solved = [i for i, v in enumerate(lengths) if not math.isnan(v)]
    best = min(solved, key=lambda i: (lengths[i], i)) if solved else 0
    b = outs[best]
    extra = {**b.extra, "attempts_requested": attempts, "attempts": len(outs), "attempt_kept": best + 1,
             "attempt_lengths": [round(v, 6) if not math.isnan(v) else math.nan for v in lengths]}
    plan_time = sum(o.plan_time for o in outs if o.plan_time is not None) if all(
        o.plan_time is not None for o in outs) else None
    return PlannerOutput(status=b.status, path=b.path, message=b.message, params=b.params,
                         vertices=sum(o.vertices for o in outs), plan_time=plan_time,
                         n_motion_checks=sum(o.n_motion_checks for o in outs), q_goal=b.q_goal, extra=extra)


def describe(extra: dict, time_limit: float) -> str:
    """The report's note on the attempts recorded in ``extra`` ("" for a single attempt)."""
    asked = int(extra.get("attempts_requested", 1))
    if asked <= 1:
        return ""
    n = int(extra.get("attempts", 0))
    lengths = extra.get("attempt_lengths", [])
    shown = ", ".join("not solved" if math.isnan(v) else f"{v:.3f} rad" for v in lengths)
    ran = f"{n} attempts" if n == asked else f"{n} of {asked} attempts (the budget ran out)"
    kept = f"the shortest kept (attempt {extra.get('attempt_kept')})" if any(
        not math.isnan(v) for v in lengths) else "none solved"
    return (f"num_planning_attempts {asked}: {ran} run one after another within {time_limit:g} s "
            f"({shown}); {kept}")
