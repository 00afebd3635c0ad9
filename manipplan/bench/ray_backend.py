"""The Ray backend: the same runs as Ray tasks, on a local Ray instance or a cluster.

``ray.init(address=options.ray_address)``: with no address, Ray connects to the cluster named by
``$RAY_ADDRESS`` if set, else starts a local instance with ``options.n_workers`` CPUs. Each task
takes one CPU, runs :func:`manipplan.bench.worker.execute_run` in a Ray worker process (reused
between tasks, so robot/problem caches persist) and is never retried: a worker that dies is
recorded as a ``crash``, a task that has not finished ``run_deadline`` seconds after it was
submitted (plus a start-up allowance for the first wave) is cancelled with ``force=True`` (its
worker is killed) and recorded as a ``timeout``. Problem files must be readable at the same
paths on every node (shared filesystem).
"""

from __future__ import annotations

import os
import time
from collections import deque
from collections.abc import Callable, Sequence
from typing import Any

from ..errors import BackendNotFound
from .options import BenchOptions
from .worker import RunTask, execute_run, fault_record

#: [s] extra time for tasks submitted before Ray's workers have started (imports, warm-up): the
#: first wave, and the task submitted after each lost worker.
STARTUP_ALLOWANCE = 60.0


def _ray() -> Any:
    try:
        import ray
    except ImportError as exc:
        raise BackendNotFound(
            "the ray backend needs Ray: pip install 'manipplan[ray]' (or pip install 'ray>=2.9'); "
            "or use --backend local"
        ) from exc
    return ray


_warm = False


def _ray_execute(task: RunTask) -> dict[str, Any]:
    """The Ray task: warm the worker process up once (untimed), then run."""
    global _warm
    if not _warm:
        from .worker import warm_up

        _warm = True
        warm_up((task.problem,))
    return execute_run(task)


def run_ray(tasks: Sequence[RunTask], options: BenchOptions,
            record: Callable[[RunTask, dict[str, Any]], None], on_start: Callable[[], None] | None = None) -> None:
    """Run ``tasks`` as Ray tasks, calling ``record`` for each finished or lost run."""
    if not tasks:
        return
    ray = _ray()
    started_here = False
    if not ray.is_initialized():
        address = options.ray_address or os.environ.get("RAY_ADDRESS") or None
        kw: dict[str, Any] = {"address": address, "include_dashboard": False, "log_to_driver": False,
                              "configure_logging": False}
        if address is None:
            kw["num_cpus"] = options.n_workers
        ray.init(**kw)
        started_here = True
    try:
        remote = ray.remote(num_cpus=1, max_retries=0)(_ray_execute)
        cpus = int(ray.cluster_resources().get("CPU", options.n_workers)) or 1
        slots = max(1, min(cpus, options.workers) if options.workers else cpus)
        pending: deque[RunTask] = deque(tasks)
        inflight: dict[Any, tuple[RunTask, float, float]] = {}  # ref -> (task, submitted, deadline)
        first_wave = slots
        if on_start is not None:
            on_start()
        while pending or inflight:
            while pending and len(inflight) < slots:
                task = pending.popleft()
                now = time.perf_counter()
                extra = STARTUP_ALLOWANCE if first_wave > 0 else 0.0
                first_wave -= 1
                inflight[remote.remote(task)] = (task, now, now + options.run_deadline + extra)
            done, _ = ray.wait(list(inflight), num_returns=1, timeout=0.5)
            for ref in done:
                task, t0, _ = inflight.pop(ref)
                try:
                    rec = ray.get(ref)
                except ray.exceptions.TaskCancelledError:  # pragma: no cover - cancelled below
                    continue
                except ray.exceptions.RayError as exc:
                    msg = f"{type(exc).__name__}: " + " ".join(str(exc).split())[:300]
                    rec = fault_record(task, "crash", msg, time.perf_counter() - t0, worker=None)
                    first_wave += 1  # the next task waits for a replacement worker to start
                record(task, rec)
            now = time.perf_counter()
            for ref, (task, t0, deadline) in list(inflight.items()):
                if now > deadline:
                    ray.cancel(ref, force=True)
                    inflight.pop(ref)
                    record(task, fault_record(task, "timeout", (
                        f"no result {now - t0:.1f} s after the Ray task was submitted (limit "
                        f"{options.time_limit:g} s + simplification {options.simplify_time_limit:g} s + margin "
                        f"{options.timeout_margin:g} s); task cancelled, worker killed"), now - t0, worker=None))
                    first_wave += 1
    finally:
        if started_here:
            ray.shutdown()
