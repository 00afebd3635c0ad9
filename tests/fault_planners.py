"""Planners that misbehave on purpose, for the benchmark runner's crash/timeout/exception recording.

They are test code, reached like any planner: :func:`register` adds them through the public
planner registry (:func:`manipplan.planning.register_planner`) with an importable ``impl``, so the
benchmark's worker processes (spawned, so they import afresh) register them too.

* ``FaultCrash``: the worker exits with code 139 (``os._exit``);
* ``FaultSegfault``: the worker dies of SIGSEGV (reads address 0 through ctypes);
* ``FaultHang``: never returns (waits on an event nobody sets) until the runner kills the worker;
* ``FlakyRRTConnect``: RRTConnect, but raises on the run with seed 1 (an exception in a real run).
"""

from __future__ import annotations

import ctypes
import os
import threading
from typing import Any

from manipplan.planning import (
    Planner,
    PlannerOutput,
    PlannerSpec,
    get_planner,
    register_planner,
    unregister_planner,
)

KINDS = {"FaultCrash": "crash", "FaultSegfault": "segfault", "FaultHang": "hang", "FlakyRRTConnect": "raise"}


class FaultPlanner(Planner):
    """Misbehaves as its name says (see the module docstring)."""

    def solve(self, problem: Any, context: Any) -> PlannerOutput:  # noqa: ANN401
        kind = KINDS[self.name]
        if kind == "crash":
            os._exit(139)
        if kind == "segfault":
            ctypes.string_at(0)
        if kind == "hang":
            threading.Event().wait()
        if problem.settings.seed == 1:
            raise RuntimeError("injected fault (raise)")
        return get_planner("RRTConnect").solve(problem, context)


def register() -> None:
    """Register the four planners (idempotent)."""
    for name in KINDS:
        register_planner(PlannerSpec(name, "manipplan", impl=f"{__name__}:FaultPlanner",
                                     description=f"test planner: {KINDS[name]}"))


def unregister() -> None:
    """Remove them again (the registry is process-wide)."""
    for name in KINDS:
        unregister_planner(name)
