"""Results in the Planner Arena format: an SQLite database and OMPL benchmark log files.

The database has the schema ``ompl_benchmark_statistics`` creates (tables ``experiments``,
``plannerConfigs``, ``enums``, ``runs``, ``progress`` and the ``bestPlannerConfigs*`` views), with
one ``runs`` column per run property (``"min clearance REAL"`` → column ``min_clearance``), and is
written directly: one transaction per finished run. Log files (one per experiment) follow the
grammar of OMPL's benchmark log (https://ompl.kavrakilab.org/benchmark.html) and are generated
from the database, so ``ompl_benchmark_statistics results_logs/*.log -d copy.db`` rebuilds the
same tables. Runs are keyed by (experiment, planner configuration, ``run_index``), unique.
"""

from __future__ import annotations

import math
import platform
import socket
import sqlite3
import time
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .errors import BenchError

if TYPE_CHECKING:
    from .options import BenchOptions, PlannerConfig
    from .problem_sets import ProblemRef

#: Per-run properties, ``(name, type)`` as in an OMPL log; the DB column is the name with "_".
RUN_PROPERTIES: tuple[tuple[str, str], ...] = (
    ("run index", "INTEGER"),  # 0 .. runs-1; with the experiment and planner config, the run's key
    ("seed", "INTEGER"),
    ("status", "ENUM"),  # see STATUS_ENUM
    ("outcome", "STRING"),  # manipplan Status value of the whole pipeline (solved, timeout, crashed, ...)
    ("solved", "BOOLEAN"),  # the planner returned a path that passed dense re-validation
    ("approximate solution", "BOOLEAN"),
    ("correct solution", "BOOLEAN"),  # the returned path passed re-validation (NULL: no path)
    ("trajectory valid", "BOOLEAN"),  # the final timed trajectory passed every check
    ("time", "REAL"),  # [s] planning
    ("ik time", "REAL"),  # [s] goal-set IK (pose goals)
    ("simplification time", "REAL"),  # [s]
    ("validation time", "REAL"),  # [s] dense re-validation of the path
    ("retiming time", "REAL"),  # [s] TOPP-RA
    ("check time", "REAL"),  # [s] limit (and independent) checks of the timed trajectory
    ("analysis time", "REAL"),  # [s] manipulability and clearance analysis
    ("total time", "REAL"),  # [s] wall time of the whole run in the worker (or until it was lost)
    ("solution length", "REAL"),  # [rad] before simplification
    ("solution segments", "INTEGER"),
    ("simplified solution length", "REAL"),  # [rad]
    ("simplified solution segments", "INTEGER"),
    ("trajectory duration", "REAL"),  # [s]
    ("graph states", "INTEGER"),
    ("validity checks", "INTEGER"),  # state validity checks during planning
    ("motion checks", "INTEGER"),
    ("min manipulability", "REAL"),  # along the timed trajectory
    ("min clearance", "REAL"),  # [m] along the timed trajectory
    ("planner parameters", "STRING"),  # parameters the planner reported (k=v,...)
    ("fault", "STRING"),  # NULL, or crash / timeout / exception (the worker failed, not the planner)
    ("message", "STRING"),
    ("worker", "STRING"),  # host:pid
)
RUN_COLUMNS: tuple[str, ...] = tuple(n.replace(" ", "_") for n, _ in RUN_PROPERTIES)

#: Experiment properties (single tokens: OMPL's reader joins the words of a name without "_"), in
#: sorted order as OMPL's reader adds the columns.
EXPERIMENT_PROPERTIES: tuple[tuple[str, str], ...] = (
    ("manipplan_version", "STRING"),
    ("problem", "STRING"),
    ("problem_kind", "STRING"),
    ("problem_set", "STRING"),
    ("request_file", "STRING"),
    ("robot", "STRING"),
    ("scene_file", "STRING"),
    ("suite", "STRING"),
)
_MISSING = "-"  # OMPL's log grammar has no empty experiment property values

#: The ``status`` enum: OMPL's PlannerStatus codes first (Planner Arena reads them), then ours.
STATUS_ENUM: tuple[str, ...] = (
    "Unknown status", "Invalid start", "Invalid goal", "Unrecognized goal type", "Timeout",
    "Approximate solution", "Exact solution", "Crash", "Abort", "No IK solution", "Invalid path",
    "Timing failed", "Rejected singularity", "No path",
)
STATUS_CODE: dict[str, int] = {
    "solved": 6, "approximate": 5, "timeout": 4, "invalid_start": 1, "invalid_goal": 2, "crashed": 7,
    "no_ik_solution": 9, "invalid_path": 10, "timing_failed": 11, "rejected_singularity": 12,
    "no_path": 13,
}

_TABLES = """
CREATE TABLE IF NOT EXISTS experiments
    (id INTEGER PRIMARY KEY AUTOINCREMENT, name VARCHAR(512),
    totaltime REAL, timelimit REAL, memorylimit REAL, runcount INTEGER,
    version VARCHAR(128), hostname VARCHAR(1024), cpuinfo TEXT,
    date DATETIME, seed VARCHAR(24), setup TEXT);
CREATE TABLE IF NOT EXISTS plannerConfigs
    (id INTEGER PRIMARY KEY AUTOINCREMENT, name VARCHAR(512) NOT NULL, settings TEXT);
CREATE TABLE IF NOT EXISTS enums
    (name VARCHAR(512), value INTEGER, description TEXT, PRIMARY KEY (name, value));
CREATE TABLE IF NOT EXISTS runs
    (id INTEGER PRIMARY KEY AUTOINCREMENT, experimentid INTEGER, plannerid INTEGER,
    FOREIGN KEY (experimentid) REFERENCES experiments(id) ON DELETE CASCADE,
    FOREIGN KEY (plannerid) REFERENCES plannerConfigs(id) ON DELETE CASCADE);
CREATE TABLE IF NOT EXISTS progress
    (runid INTEGER, time REAL, PRIMARY KEY (runid, time),
    FOREIGN KEY (runid) REFERENCES runs(id) ON DELETE CASCADE);
"""

_VIEW_RUNS = """SELECT plannerid, plannerConfigs.name AS plannerName, experimentid, solved,
    time + simplification_time AS total_time
    FROM plannerConfigs INNER JOIN experiments INNER JOIN runs
    ON plannerConfigs.id=runs.plannerid AND experiments.id=runs.experimentid"""


def planner_config_name(cfg_name: str) -> str:
    """``plannerConfigs.name`` of a configuration (OMPL's ``geometric_`` prefix)."""
    return "geometric_" + cfg_name


def settings_text(settings: Mapping[str, str]) -> str:
    """``plannerConfigs.settings`` exactly as OMPL's reader builds it from the common properties."""
    return "".join(f"{k} = {v}\n;" for k, v in settings.items())


def clean_text(v: Any) -> str | None:
    """A STRING value safe in a log line (no ``;``, ``|`` or newlines); empty → None."""
    if v is None:
        return None
    s = " ".join(str(v).replace(";", ",").replace("|", "/").split())
    return s or None


def _db_value(kind: str, v: Any) -> Any:
    if v is None:
        return None
    if kind == "BOOLEAN":
        return int(bool(v))
    if kind in ("INTEGER", "ENUM"):
        return int(v)
    if kind == "REAL":
        f = float(v)
        return f if math.isfinite(f) else None
    return clean_text(v)


def _version() -> str:
    from importlib import metadata

    try:
        return "OMPL " + metadata.version("ompl")
    except metadata.PackageNotFoundError:  # pragma: no cover
        return "OMPL 0.0.0"


def _manipplan_version() -> str:
    from importlib import metadata

    try:
        return metadata.version("manipplan")
    except metadata.PackageNotFoundError:  # pragma: no cover
        return "0+unknown"


def _cpuinfo() -> str:
    model = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:  # pragma: no cover
        pass
    import os

    return f"Model name: {model}\nCPU(s): {os.cpu_count()}\nPlatform: {platform.platform()}\n"


def _scene_robot(path: str) -> str:
    """The robot a manipplan scene file names (best effort, for the experiment properties)."""
    try:
        import yaml

        data = yaml.safe_load(Path(path).read_text(encoding="utf-8"))
    except Exception:  # noqa: BLE001 - the worker reports bad files with their evidence
        return _MISSING
    r = data.get("robot") if isinstance(data, dict) else None
    if isinstance(r, dict):
        r = r.get("name") or r.get("urdf")
    return clean_text(r) or _MISSING


class ArenaDB:
    """The Planner Arena database of a batch; the only writer is the batch's parent process."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        try:
            self.conn = sqlite3.connect(str(self.path), timeout=30.0)
            self.conn.execute("PRAGMA foreign_keys = ON")
            self._ensure_schema()
        except sqlite3.DatabaseError as exc:
            raise BenchError(f"{self.path}: not a usable SQLite database: {exc}") from exc

    # ------------------------------------------------------------------ schema
    def _columns(self, table: str) -> list[str]:
        return [r[1] for r in self.conn.execute(f"PRAGMA table_info({table})")]

    def _ensure_schema(self) -> None:
        c = self.conn
        c.executescript(_TABLES)
        have = set(self._columns("experiments"))
        for name, kind in EXPERIMENT_PROPERTIES:
            if name not in have:
                c.execute(f"ALTER TABLE experiments ADD {name} {kind}")
        have = set(self._columns("runs"))
        for (_, kind), col in zip(RUN_PROPERTIES, RUN_COLUMNS, strict=True):
            if col not in have:
                c.execute(f"ALTER TABLE runs ADD {col} {kind}")
        c.execute("CREATE UNIQUE INDEX IF NOT EXISTS runs_key ON runs (experimentid, plannerid, run_index)")
        c.executemany("INSERT OR IGNORE INTO enums VALUES (?, ?, ?)",
                      [("status", i, d) for i, d in enumerate(STATUS_ENUM)])
        c.commit()

    # ------------------------------------------------------------------ rows
    def count_runs(self) -> int:
        return int(self.conn.execute("SELECT COUNT(*) FROM runs").fetchone()[0])

    def experiment(self, ref: ProblemRef, options: BenchOptions, *, date: str | None = None) -> int:
        """The id of the experiment of ``ref`` (created if new). An existing one must have the
        same time limit; its run count is raised to ``options.runs``."""
        row = self.conn.execute("SELECT id, timelimit, runcount FROM experiments WHERE name = ?",
                                (ref.name,)).fetchone()
        if row is not None:
            eid, tl, rc = row
            if tl is not None and abs(float(tl) - options.time_limit) > 1e-9:
                raise BenchError(
                    f"{self.path}: experiment {ref.name} was run with a time limit of {float(tl):g} s, this "
                    f"batch asks for {options.time_limit:g} s; use the same settings to resume, or a new --db"
                )
            if rc is None or int(rc) < options.runs:
                self.conn.execute("UPDATE experiments SET runcount = ? WHERE id = ?", (options.runs, eid))
                self.conn.commit()
            return int(eid)
        robot = ref.robot if ref.kind == "moveit" else _scene_robot(ref.scene)
        setup = "\n".join([
            f"manipplan {_manipplan_version()} benchmark (manipplan.bench)",
            f"problem: {ref.name} ({ref.kind})",
            f"scene file: {ref.scene}",
            *([f"request file: {ref.request}"] if ref.request else []),
            f"robot: {robot}",
            f"planning time limit: {options.time_limit:g} s, simplification limit: "
            f"{options.simplify_time_limit:g} s",
            f"collision backend: {options.collision_backend}, validation backend: {options.validation_backend}, "
            f"independent check: {'on' if options.independent_check else 'off'}",
            "pipeline: plan, simplify, re-validate, retime (TOPP-RA), check limits, analyse",
        ]) + "\n"
        props = {
            "problem": ref.name.rsplit("/", 1)[-1], "problem_set": ref.problem_set, "problem_kind": ref.kind,
            "robot": robot, "scene_file": ref.scene, "request_file": ref.request or _MISSING,
            "suite": clean_text(options.name) or _MISSING, "manipplan_version": _manipplan_version(),
        }
        cols = ["name", "totaltime", "timelimit", "memorylimit", "runcount", "version", "hostname", "cpuinfo",
                "date", "seed", "setup", *props]
        vals = [ref.name, 0.0, float(options.time_limit), 0.0, int(options.runs), _version(),
                socket.gethostname().split()[0] if socket.gethostname() else "localhost", _cpuinfo(),
                date or time.strftime("%Y-%m-%d %H:%M:%S"), str(options.seed), setup,
                *[clean_text(v) or _MISSING for v in props.values()]]
        cur = self.conn.execute(
            f"INSERT INTO experiments ({', '.join(cols)}) VALUES ({', '.join('?' * len(cols))})", vals)
        self.conn.commit()
        return int(cur.lastrowid)

    def planner_config(self, cfg: PlannerConfig, options: BenchOptions) -> int:
        """The id of ``cfg`` with this batch's settings (created if new)."""
        name, settings = planner_config_name(cfg.name), settings_text(options.planner_settings(cfg))
        row = self.conn.execute("SELECT id FROM plannerConfigs WHERE name = ? AND settings = ?",
                                (name, settings)).fetchone()
        if row is not None:
            return int(row[0])
        cur = self.conn.execute("INSERT INTO plannerConfigs (name, settings) VALUES (?, ?)", (name, settings))
        self.conn.commit()
        return int(cur.lastrowid)

    def done(self) -> set[tuple[int, int, int]]:
        """Keys (experiment id, planner config id, run index) of the runs already recorded."""
        return {(int(e), int(p), int(i)) for e, p, i in self.conn.execute(
            "SELECT experimentid, plannerid, run_index FROM runs WHERE run_index IS NOT NULL")}

    def add_run(self, experiment_id: int, planner_id: int, record: Mapping[str, Any]) -> int | None:
        """Insert one run and commit. Returns the run id, or None if that key was already recorded."""
        vals = [_db_value(kind, record.get(name)) for name, kind in RUN_PROPERTIES]
        cols = ["experimentid", "plannerid", *RUN_COLUMNS]
        try:
            with self.conn:
                cur = self.conn.execute(
                    f"INSERT INTO runs ({', '.join(cols)}) VALUES ({', '.join('?' * len(cols))})",
                    [experiment_id, planner_id, *vals])
                total = _db_value("REAL", record.get("total time")) or 0.0
                self.conn.execute("UPDATE experiments SET totaltime = COALESCE(totaltime, 0) + ? WHERE id = ?",
                                  (total, experiment_id))
        except sqlite3.IntegrityError:
            return None
        return int(cur.lastrowid)

    def finish(self) -> None:
        """(Re)create the ``bestPlannerConfigs*`` views as ``ompl_benchmark_statistics`` does."""
        per_exp = (f"SELECT plannerid, plannerName, experimentid, AVG(solved) AS avg_solved, "
                   f"AVG(total_time) AS avg_total_time FROM ({_VIEW_RUNS}) GROUP BY plannerid, experimentid")
        overall = (f"SELECT plannerid, plannerName, AVG(solved) AS avg_solved, "
                   f"AVG(total_time) AS avg_total_time FROM ({_VIEW_RUNS}) GROUP BY plannerid")
        with self.conn:
            self.conn.execute("DROP VIEW IF EXISTS bestPlannerConfigsPerExperiment")
            self.conn.execute(
                "CREATE VIEW bestPlannerConfigsPerExperiment AS SELECT plannerid, experimentid, "
                f"MIN(avg_solved) AS avg_solved, avg_total_time FROM ({per_exp}) GROUP BY plannerName, "
                "experimentid ORDER BY avg_solved DESC, avg_total_time ASC")
            self.conn.execute("DROP VIEW IF EXISTS bestPlannerConfigs")
            self.conn.execute(
                "CREATE VIEW bestPlannerConfigs AS SELECT plannerid, MIN(avg_solved) AS avg_solved, "
                f"avg_total_time FROM ({overall}) GROUP BY plannerName ORDER BY avg_solved DESC, "
                "avg_total_time ASC")

    def close(self) -> None:
        self.conn.close()

    def __enter__(self) -> ArenaDB:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


# ---------------------------------------------------------------------------------------- logs
def _log_value(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else ""
    return str(v)


def log_file_name(experiment: str) -> str:
    return experiment.replace("/", "__") + ".log"


def write_logs(db_path: str | Path, log_dir: str | Path, *, experiments: Iterable[str] | None = None) -> list[Path]:
    """Write one OMPL benchmark log per experiment of the database (those named, or all)."""
    out_dir = Path(log_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    conn = sqlite3.connect(str(db_path), timeout=30.0)
    try:
        exp_cols = [r[1] for r in conn.execute("PRAGMA table_info(experiments)")]
        prop_names = [n for n, _ in EXPERIMENT_PROPERTIES if n in exp_cols]
        kinds = dict(EXPERIMENT_PROPERTIES)
        wanted = set(experiments) if experiments is not None else None
        enums = conn.execute("SELECT name, value, description FROM enums ORDER BY name, value").fetchall()
        enum_lines: dict[str, list[str]] = {}
        for n, _, d in enums:
            enum_lines.setdefault(n, []).append(d)
        written = []
        for row in conn.execute(f"SELECT id, name, totaltime, timelimit, memorylimit, runcount, version, hostname, "
                                f"cpuinfo, date, seed, setup{''.join(', ' + p for p in prop_names)} "
                                "FROM experiments ORDER BY id").fetchall():
            eid, name, totaltime, timelimit, memlimit, runcount, version, host, cpuinfo, date, seed, setup = row[:12]
            if wanted is not None and name not in wanted:
                continue
            props = dict(zip(prop_names, row[12:], strict=True))
            lib, _, ver = (version or "OMPL 0.0.0").partition(" ")
            lines = [f"{lib} version {ver or '0.0.0'}", f"Experiment {name}",
                     f"{len(props)} experiment properties"]
            lines += [f"{k} {kinds[k]} = {v if v not in (None, '') else _MISSING}" for k, v in props.items()]
            lines += [f"Running on {host}", f"Starting at {date}", "<<<|", (setup or "").rstrip("\n"), "|>>>"]
            if cpuinfo:
                lines += ["<<<|", cpuinfo.rstrip("\n"), "|>>>"]
            lines += [f"{seed} is the random seed", f"{timelimit!r} seconds per run", f"{memlimit or 0.0!r} MB per run",
                      f"{runcount} runs per planner", f"{totaltime or 0.0!r} seconds spent to collect the data",
                      f"{len(enum_lines)} enum type" + ("s" if len(enum_lines) != 1 else "")]
            lines += ["|".join([n, *ds]) for n, ds in enum_lines.items()]
            planners = conn.execute(
                "SELECT DISTINCT p.id, p.name, p.settings FROM plannerConfigs p JOIN runs r ON r.plannerid = p.id "
                "WHERE r.experimentid = ? ORDER BY p.id", (eid,)).fetchall()
            lines.append(f"{len(planners)} planners")
            for pid, pname, settings in planners:
                common = [s.rstrip("\n") for s in (settings or "").split("\n;") if s.strip()]
                lines += [pname, f"{len(common)} common properties", *common,
                          f"{len(RUN_PROPERTIES)} properties for each run"]
                lines += [f"{n} {k}" for n, k in RUN_PROPERTIES]
                runs = conn.execute(f"SELECT {', '.join(RUN_COLUMNS)} FROM runs WHERE experimentid = ? AND "
                                    "plannerid = ? ORDER BY run_index, id", (eid, pid)).fetchall()
                lines.append(f"{len(runs)} runs")
                lines += ["".join(_log_value(v) + "; " for v in r) for r in runs]
                lines.append(".")
            path = out_dir / log_file_name(name)
            tmp = path.with_suffix(".log.tmp")
            tmp.write_text("\n".join(lines) + "\n", encoding="utf-8")
            tmp.replace(path)
            written.append(path)
        return written
    finally:
        conn.close()
