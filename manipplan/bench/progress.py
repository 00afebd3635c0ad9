"""A rich progress bar with ETA for a batch (quiet when not a terminal or with --quiet)."""

from __future__ import annotations

import sys
from typing import Any


class BenchProgress:
    """Progress of a batch on stderr: runs done / total, elapsed, ETA, solved and fault counts."""

    def __init__(self, *, quiet: bool = False, stream: Any = None) -> None:
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = not quiet and bool(getattr(self.stream, "isatty", lambda: False)())
        self._progress: Any = None
        self._task: Any = None
        self.solved = 0
        self.faults = 0

    def start(self, total: int, done: int) -> None:
        if not self.enabled:
            return
        from rich.console import Console
        from rich.progress import (
            BarColumn,
            MofNCompleteColumn,
            Progress,
            TextColumn,
            TimeElapsedColumn,
            TimeRemainingColumn,
        )

        self._progress = Progress(
            TextColumn("[bold]bench[/]"), BarColumn(), MofNCompleteColumn(), TextColumn("runs"),
            TimeElapsedColumn(), TextColumn("ETA"), TimeRemainingColumn(), TextColumn("{task.fields[info]}"),
            console=Console(file=self.stream), transient=False,
        )
        self._progress.start()
        self._task = self._progress.add_task("runs", total=total, completed=done, info="")

    def advance(self, task: Any, record: dict[str, Any]) -> None:
        if record.get("trajectory valid"):
            self.solved += 1
        if record.get("fault"):
            self.faults += 1
        if self._progress is not None:
            info = f"ok {self.solved}" + (f", faults {self.faults}" if self.faults else "")
            self._progress.update(self._task, advance=1, info=f"{info}  {task.problem.name} {task.planner.name}")

    def stop(self) -> None:
        if self._progress is not None:
            self._progress.stop()
            self._progress = None
