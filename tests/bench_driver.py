"""``python tests/bench_driver.py <manipplan bench arguments>``: the bench command, printing one
line per recorded run to stdout (after it is committed to the database), so a test can act in
the middle of a batch by reading lines instead of polling the database with sleeps."""

from __future__ import annotations

import sys
from typing import Any

from manipplan.bench import progress
from manipplan.bench.cli import main


class _Lines(progress.BenchProgress):
    def advance(self, task: Any, record: dict[str, Any]) -> None:  # noqa: ANN401
        super().advance(task, record)
        print(f"recorded {task.problem.name} {task.planner.name} {task.run_index}", flush=True)


progress.BenchProgress = _Lines  # type: ignore[misc]  # the command builds its progress from here

if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
