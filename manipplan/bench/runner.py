"""Run a batch: every (problem, planner configuration, run index) not yet in the database.

The local backend keeps a pool of worker processes (``spawn``: each builds its own robot and
problem, OMPL holds the GIL so threads would not help). A worker gets one run at a time; the
parent waits on the workers' pipes and process sentinels, so a worker that dies (segfault,
``os._exit``, killed) is recorded as a ``crash`` and one that has not answered
``time_limit + simplify_time_limit + timeout_margin`` seconds after its run started is killed
and recorded as a ``timeout``; a fresh worker takes its place. Every finished run is committed
to the database at once, so an interrupted batch loses at most the runs in flight, and
``resume`` skips the runs already recorded.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import signal
import socket
import sys
import time
from collections import deque
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from multiprocessing.connection import Connection, wait
from pathlib import Path
from typing import Any

from .arena import ArenaDB, write_logs
from .errors import BenchError
from .options import BenchOptions
from .problem_sets import ProblemRef
from .worker import RunTask, fault_record

#: Called with (task, record) after each run is committed.
RunCallback = Callable[[RunTask, dict[str, Any]], None]


@dataclass
class BatchResult:
    """What a batch did (the runs themselves are in the database)."""

    total: int  # runs in the batch (all keys)
    skipped: int  # already in the database (resume)
    completed: int = 0  # recorded by this call
    faults: dict[str, int] = field(default_factory=dict)  # crash / timeout / exception counts
    interrupted: bool = False
    elapsed: float = 0.0  # [s] the whole call
    run_elapsed: float = 0.0  # [s] from the first run started to the last recorded
    logs: list[Path] = field(default_factory=list)
    db: Path | None = None

    @property
    def runs_per_second(self) -> float:
        return self.completed / self.run_elapsed if self.run_elapsed > 0 else 0.0


def plan_tasks(problems: Sequence[ProblemRef], options: BenchOptions) -> list[RunTask]:
    """Every run of the batch, problem-major, planners interleaved within a run index. Each task
    carries its planner's registry entry, so planners registered at run time reach the workers."""
    from ..planning.registry import get_planner_spec

    specs = {cfg.planner: get_planner_spec(cfg.planner) for cfg in options.planners}
    return [
        RunTask(problem=p, planner=cfg, run_index=i, seed=options.seed + i, time_limit=options.time_limit,
                simplify_time_limit=options.simplify_time_limit, collision_backend=options.collision_backend,
                validation_backend=options.validation_backend, independent_check=options.independent_check,
                planner_spec=specs[cfg.planner])
        for p in problems for i in range(options.runs) for cfg in options.planners
    ]


# ------------------------------------------------------------------------------ local workers
def _worker_main(conn: Connection, log_path: str, warm: tuple[ProblemRef, ...]) -> None:
    """Worker process: warm up, then run tasks until the pipe closes."""
    import faulthandler

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent handles Ctrl-C
    try:
        fd = os.open(log_path, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
        os.dup2(fd, 1)
        os.dup2(fd, 2)
        os.close(fd)
    except OSError:  # pragma: no cover
        pass
    faulthandler.enable()  # a segfault leaves a Python traceback in the worker log (quoted in the record)
    from .worker import execute_run, warm_up

    try:
        warm_up(warm)
    except Exception as exc:  # noqa: BLE001 - reported; runs will fail with evidence
        print(f"warm-up failed: {exc!r}", flush=True)
    conn.send(("ready", None))
    while True:
        try:
            task = conn.recv()
        except (EOFError, OSError):
            break
        if task is None:
            break
        conn.send(("result", execute_run(task)))
    sys.stdout.flush()
    os._exit(0)  # skip interpreter finalizers (nanobind leak reports)


class _Worker:
    def __init__(self, ctx: Any, index: int, log_dir: Path, warm: tuple[ProblemRef, ...]) -> None:
        self.index = index
        self.log_path = log_dir / f"worker-{index}.log"
        parent, child = ctx.Pipe(duplex=True)
        self.conn: Connection = parent
        self.proc = ctx.Process(target=_worker_main, args=(child, str(self.log_path), warm),
                                name=f"manipplan-bench-{index}", daemon=True)
        self.proc.start()
        child.close()
        self.ready = False
        self.task: RunTask | None = None
        self.started = 0.0
        self.log_offset = 0
        self.name = f"{socket.gethostname()}:{self.proc.pid}"

    def send(self, task: RunTask) -> None:
        self.task, self.started = task, time.perf_counter()
        try:
            self.log_offset = self.log_path.stat().st_size
        except OSError:
            self.log_offset = 0
        self.conn.send(task)

    def log_tail(self, n: int = 4) -> str:
        """What the worker printed during its run: a fatal-error summary (faulthandler: the error and
        the innermost frames) or the last lines."""
        try:
            with open(self.log_path, "rb") as f:
                f.seek(self.log_offset)
                text = f.read().decode("utf-8", "replace")
        except OSError:
            return ""
        lines = [ln.strip() for ln in text.splitlines() if ln.strip() and not ln.startswith("Extension modules:")]
        fatal = [i for i, ln in enumerate(lines) if ln.startswith("Fatal Python error")]
        if fatal:
            i = fatal[-1]
            frames = [ln for ln in lines[i + 1:] if ln.startswith("File ")][:3]
            lines = [lines[i], *frames]
        else:
            lines = lines[-n:]
        return " / ".join(ln[:200] for ln in lines)

    def kill(self) -> None:
        if self.proc.is_alive():
            self.proc.kill()
        self.proc.join(timeout=5)
        self.conn.close()

    def stop(self) -> None:
        try:
            self.conn.send(None)
        except (OSError, BrokenPipeError):
            pass
        self.proc.join(timeout=2)
        if self.proc.is_alive():
            self.kill()
        else:
            self.conn.close()


def _death_message(exitcode: int | None) -> str:
    if exitcode is None:
        return "worker vanished"
    if exitcode < 0:
        try:
            return f"worker killed by signal {signal.Signals(-exitcode).name}"
        except ValueError:
            return f"worker killed by signal {-exitcode}"
    return f"worker exited with code {exitcode}"


def run_local(tasks: Sequence[RunTask], options: BenchOptions, record: RunCallback,
              on_start: Callable[[], None] | None = None) -> None:
    """Run ``tasks`` on a local process pool, calling ``record`` for each finished or lost run."""
    if not tasks:
        return
    ctx = mp.get_context("spawn")
    n = min(options.n_workers, len(tasks))
    log_dir = options.logs_path / "workers"  # each worker's stdout/stderr (OMPL messages)
    log_dir.mkdir(parents=True, exist_ok=True)
    warm = tuple(dict.fromkeys(t.problem for t in tasks[: max(1, n)]))[:2]
    pending: deque[RunTask] = deque(tasks)
    workers = [_Worker(ctx, i, log_dir, warm) for i in range(n)]
    deadline = options.run_deadline
    startup_failures = 0
    started = False
    try:
        while pending or any(w.task is not None for w in workers):
            for w in workers:
                if w.ready and w.task is None and pending:
                    if not started and on_start is not None:
                        on_start()
                    started = True
                    w.send(pending.popleft())
            now = time.perf_counter()
            busy = [w for w in workers if w.task is not None]
            timeout = min([max(0.0, w.started + deadline - now) for w in busy], default=1.0)
            ready = wait([w.conn for w in workers] + [w.proc.sentinel for w in workers], timeout=min(timeout, 1.0))
            for i, w in enumerate(list(workers)):
                dead = False
                if w.conn in ready:
                    try:
                        kind, payload = w.conn.recv()
                    except (EOFError, OSError):
                        dead = True
                    else:
                        if kind == "ready":
                            w.ready = True
                        elif kind == "result" and w.task is not None:
                            task, w.task = w.task, None
                            record(task, payload)
                if not dead and w.proc.sentinel in ready and not w.proc.is_alive():
                    dead = True
                if not dead and w.task is not None and time.perf_counter() - w.started > deadline:
                    task, waited = w.task, time.perf_counter() - w.started
                    w.kill()
                    record(task, fault_record(task, "timeout", (
                        f"no result {waited:.1f} s after the run started (limit {options.time_limit:g} s + "
                        f"simplification {options.simplify_time_limit:g} s + margin {options.timeout_margin:g} s); "
                        "worker killed"), waited, worker=w.name))
                    workers[i] = _Worker(ctx, w.index, log_dir, warm)
                    continue
                if dead:
                    w.proc.join(timeout=5)
                    msg = _death_message(w.proc.exitcode)
                    tail = w.log_tail()
                    if w.task is not None:
                        task = w.task
                        record(task, fault_record(task, "crash", msg + (f"; last output: {tail}" if tail else ""),
                                                  time.perf_counter() - w.started, worker=w.name))
                    elif not w.ready:
                        startup_failures += 1
                        if startup_failures > 2 * n + 2:
                            raise BenchError(f"benchmark workers die while starting ({msg}); see {w.log_path}"
                                             + (f": {tail}" if tail else ""))
                    w.conn.close()
                    workers[i] = _Worker(ctx, w.index, log_dir, warm)
    finally:
        for w in workers:
            if w.task is not None:
                w.kill()
            else:
                w.stop()


# ------------------------------------------------------------------------------ batch
@contextmanager
def _sigterm_as_interrupt() -> Iterator[None]:
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt

    old = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)


def run_batch(problems: Sequence[ProblemRef], options: BenchOptions, *,
              progress: Any = None, on_run: RunCallback | None = None, write_log_files: bool = True) -> BatchResult:
    """Run every missing run of ``problems`` × ``options.planners`` × ``options.runs``.

    ``progress`` is a :class:`Progress`-like object (``start(total, done)``, ``advance(task, record)``,
    ``stop()``) or None. Raises :class:`BenchError` when the database already holds runs and
    ``options.resume`` is false.
    """
    if not problems:
        raise BenchError("no problems to benchmark")
    t_start = time.perf_counter()
    db = ArenaDB(options.db)
    try:
        if not options.resume and db.count_runs():
            raise BenchError(f"{options.db} already holds {db.count_runs()} runs; pass --resume to continue "
                             "(runs already recorded are skipped) or choose a new --db")
        date = time.strftime("%Y-%m-%d %H:%M:%S")
        exp_ids = {p.name: db.experiment(p, options, date=date) for p in problems}
        cfg_ids = {c.name: db.planner_config(c, options) for c in options.planners}
        done = db.done()
        tasks = plan_tasks(problems, options)
        todo = [t for t in tasks if (exp_ids[t.problem.name], cfg_ids[t.planner.name], t.run_index) not in done]
        result = BatchResult(total=len(tasks), skipped=len(tasks) - len(todo), db=options.db)
        first = [0.0]

        def record(task: RunTask, rec: dict[str, Any]) -> None:
            rid = db.add_run(exp_ids[task.problem.name], cfg_ids[task.planner.name], rec)
            if rid is None:  # pragma: no cover - the key was recorded meanwhile
                return
            result.completed += 1
            result.run_elapsed = time.perf_counter() - first[0]
            if rec.get("fault"):
                result.faults[rec["fault"]] = result.faults.get(rec["fault"], 0) + 1
            if progress is not None:
                progress.advance(task, rec)
            if on_run is not None:
                on_run(task, rec)

        def on_start() -> None:
            first[0] = time.perf_counter()

        if progress is not None:
            progress.start(len(tasks), result.skipped)
        try:
            with _sigterm_as_interrupt():
                if options.backend == "ray":
                    from .ray_backend import run_ray

                    run_ray(todo, options, record, on_start)
                else:
                    run_local(todo, options, record, on_start)
        except KeyboardInterrupt:
            result.interrupted = True
        finally:
            if progress is not None:
                progress.stop()
        db.finish()
    finally:
        db.close()
    if write_log_files:
        result.logs = write_logs(options.db, options.logs_path, experiments=[p.name for p in problems])
    result.elapsed = time.perf_counter() - t_start
    return result
