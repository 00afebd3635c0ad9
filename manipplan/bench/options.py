"""Options of a benchmark batch: planner configurations and batch settings (frozen dataclasses).

Nothing here imports OMPL, Pinocchio or numpy.
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .errors import BenchError

BACKENDS = ("local", "ray")
COLLISION_BACKENDS = ("coal", "fcl")
_NAME_RE = re.compile(r"^[A-Za-z0-9_.:+\-]+$")


@dataclass(frozen=True, kw_only=True)
class PlannerConfig:
    """One planner configuration: a registry planner with parameters, under a unique name.

    ``name`` is what the database and logs call it (``plannerConfigs.name`` is ``geometric_<name>``).
    """

    name: str
    planner: str
    params: tuple[tuple[str, Any], ...] = ()

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not _NAME_RE.match(self.name):
            raise BenchError(
                f"planner configuration name {self.name!r}: use letters, digits and _ . : + - only "
                "(it becomes a log-file token)"
            )

    @property
    def params_dict(self) -> dict[str, Any]:
        return dict(self.params)

    @classmethod
    def make(cls, planner: str, *, name: str | None = None, params: dict[str, Any] | None = None,
             check: bool = True) -> PlannerConfig:
        """Build a configuration; ``check`` resolves ``planner`` in the planner registry
        (case-insensitive, with a did-you-mean hint on a typo)."""
        if check:
            from ..planning.registry import get_planner_spec  # numpy only

            planner = get_planner_spec(planner).name
        items = tuple(sorted((str(k), _freeze(v)) for k, v in (params or {}).items()))
        return cls(name=name or planner, planner=planner, params=items)


def _freeze(v: Any) -> Any:
    if isinstance(v, list):
        return tuple(v)
    if isinstance(v, dict):
        raise BenchError(f"planner parameter values must be scalars, got a mapping {v!r}")
    return v


def parse_planners(text: str, *, check: bool = True) -> tuple[PlannerConfig, ...]:
    """``"RRTConnect,PRM"`` → configurations (duplicates are an error)."""
    names = [t.strip() for t in text.split(",") if t.strip()]
    if not names:
        raise BenchError("--planners: give at least one planner name, e.g. RRTConnect,PRM")
    return check_unique(tuple(PlannerConfig.make(n, check=check) for n in names))


def check_unique(configs: tuple[PlannerConfig, ...]) -> tuple[PlannerConfig, ...]:
    seen: set[str] = set()
    for c in configs:
        if c.name in seen:
            raise BenchError(
                f"planner configuration {c.name!r} is given twice; give each configuration a distinct name"
            )
        seen.add(c.name)
    return configs


def _positive(name: str, v: Any, *, integer: bool = False, zero_ok: bool = False) -> None:
    ok_type = isinstance(v, int) if integer else isinstance(v, int | float)
    if isinstance(v, bool) or not ok_type or not math.isfinite(v) or v < 0 or (v == 0 and not zero_ok):
        what = "integer" if integer else "number"
        raise BenchError(f"{name} must be a {'non-negative' if zero_ok else 'positive'} {what}, got {v!r}")


@dataclass(frozen=True, kw_only=True)
class BenchOptions:
    """How a batch runs. Times in seconds. ``workers=0`` means one per CPU core."""

    planners: tuple[PlannerConfig, ...] = field(
        default_factory=lambda: (PlannerConfig(name="RRTConnect", planner="RRTConnect"),)
    )
    runs: int = 10  # runs per (problem, planner configuration)
    time_limit: float = 1.0  # [s] planning time per run
    seed: int = 0  # run i uses seed + i
    db: Path = Path("results.db")
    log_dir: Path | None = None  # OMPL logs; None: <db stem>_logs beside the database
    workers: int = 0
    backend: str = "local"  # local | ray
    ray_address: str | None = None  # None: $RAY_ADDRESS, else a local Ray instance
    resume: bool = False
    independent_check: bool = False  # re-check timed trajectories with the other backend
    validation_backend: str = "coal"
    collision_backend: str = "coal"
    simplify_time_limit: float = 0.5  # [s]
    timeout_margin: float = 30.0  # [s] a run is killed after time_limit + simplify_time_limit + this
    quiet: bool = False
    name: str = ""  # the suite's name (goes into the experiment properties)

    def __post_init__(self) -> None:
        if not self.planners:
            raise BenchError("no planner configurations given")
        check_unique(tuple(self.planners))
        _positive("runs", self.runs, integer=True)
        _positive("time_limit", self.time_limit)
        _positive("simplify_time_limit", self.simplify_time_limit)
        _positive("timeout_margin", self.timeout_margin)
        _positive("seed", self.seed, integer=True, zero_ok=True)
        _positive("workers", self.workers, integer=True, zero_ok=True)
        if self.backend not in BACKENDS:
            raise BenchError(f"backend must be one of {', '.join(BACKENDS)}, got {self.backend!r}")
        for k in ("validation_backend", "collision_backend"):
            if getattr(self, k) not in COLLISION_BACKENDS:
                raise BenchError(f"{k} must be one of {', '.join(COLLISION_BACKENDS)}, got {getattr(self, k)!r}")
        object.__setattr__(self, "db", Path(self.db))
        if self.log_dir is not None:
            object.__setattr__(self, "log_dir", Path(self.log_dir))

    @property
    def n_workers(self) -> int:
        return self.workers or os.cpu_count() or 1

    @property
    def logs_path(self) -> Path:
        """Where the OMPL log files go."""
        return self.log_dir if self.log_dir is not None else self.db.with_name(self.db.stem + "_logs")

    @property
    def run_deadline(self) -> float:
        """[s] wall time after which a run that has not reported is killed and recorded as a timeout."""
        return self.time_limit + self.simplify_time_limit + self.timeout_margin

    def planner_settings(self, cfg: PlannerConfig) -> dict[str, str]:
        """The ``common properties`` of a configuration (its ``plannerConfigs.settings``)."""
        out: dict[str, str] = {}
        from ..planning.registry import get_planner_spec

        out.update({k: _fmt(v) for k, v in get_planner_spec(cfg.planner).defaults.items()})
        out.update({k: _fmt(v) for k, v in cfg.params})
        out.update({
            "planner": cfg.planner,
            "time_limit": _fmt(self.time_limit),
            "simplify_time_limit": _fmt(self.simplify_time_limit),
            "collision_backend": self.collision_backend,
            "validation_backend": self.validation_backend,
            "independent_check": "1" if self.independent_check else "0",
        })
        return dict(sorted(out.items()))


def _fmt(v: Any) -> str:
    if isinstance(v, bool):
        return "1" if v else "0"
    if isinstance(v, tuple):
        return " ".join(_fmt(x) for x in v)
    s = str(v)
    return s.replace("\n", " ").replace(";", ",")
