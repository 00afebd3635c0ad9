"""Benchmark runner: batches on worker processes (local, Ray), Planner Arena DB + OMPL logs that
``ompl_benchmark_statistics`` ingests, crash/timeout recording, kill + resume, suite files."""

from __future__ import annotations

import os
import shutil
import signal
import sqlite3
import subprocess
import sys
from pathlib import Path

import pytest

from manipplan.bench import (
    RUN_PROPERTIES,
    BenchError,
    BenchOptions,
    expand_problems,
    parse_planners,
    parse_suite,
    run_batch,
    summarize,
)
from manipplan.bench.arena import EXPERIMENT_PROPERTIES, STATUS_CODE, STATUS_ENUM

REPO = Path(__file__).resolve().parents[1]
SCENES = [REPO / "scenes" / n for n in ("panda_table.yaml", "panda_shelf.yaml", "xarm7_shelf.yaml")]
PY = sys.executable
DRIVER = Path(__file__).with_name("bench_driver.py")  # `manipplan bench`, one stdout line per recorded run
STATS = Path(PY).with_name("ompl_benchmark_statistics")

# every run has these; runs whose final trajectory is valid also have SOLVED_COLUMNS
ALWAYS = ("run_index", "seed", "status", "outcome", "solved", "trajectory_valid", "total_time", "worker")
SOLVED_COLUMNS = ("time", "simplification_time", "validation_time", "retiming_time", "solution_length",
                  "simplified_solution_length", "solution_segments", "trajectory_duration", "validity_checks",
                  "min_manipulability", "min_clearance", "correct_solution", "planner_parameters", "analysis_time")


def _rows(db: Path, sql: str, args: tuple = ()) -> list[sqlite3.Row]:
    conn = sqlite3.connect(str(db))
    conn.row_factory = sqlite3.Row
    try:
        return conn.execute(sql, args).fetchall()
    finally:
        conn.close()


def _keyed_runs(db: Path) -> dict[tuple[str, str, int], dict]:
    rows = _rows(db, "SELECT e.name AS exp, p.name AS cfg, r.* FROM runs r JOIN experiments e ON e.id = "
                     "r.experimentid JOIN plannerConfigs p ON p.id = r.plannerid")
    out = {}
    for r in rows:
        d = dict(r)
        key = (d.pop("exp"), d.pop("cfg"), d["run_index"])
        assert key not in out, f"duplicate run {key}"
        for k in ("id", "experimentid", "plannerid"):
            d.pop(k)
        out[key] = d
    return out


def _columns(db: Path, table: str) -> list[tuple[str, str]]:
    return [(r[1], r[2]) for r in _rows(db, f"PRAGMA table_info({table})")]


def _check_batch_db(db: Path, n_problems: int, n_planners: int, runs: int) -> dict:
    runs_by_key = _keyed_runs(db)
    assert len(runs_by_key) == n_problems * n_planners * runs
    assert len(_rows(db, "SELECT * FROM experiments")) == n_problems
    assert len(_rows(db, "SELECT * FROM plannerConfigs")) == n_planners
    enums = _rows(db, "SELECT value, description FROM enums WHERE name = 'status' ORDER BY value")
    assert [e["description"] for e in enums] == list(STATUS_ENUM)
    for key, r in runs_by_key.items():
        for c in ALWAYS:
            assert r[c] is not None, (key, c)
        assert r["status"] == STATUS_CODE[r["outcome"]]
        assert r["fault"] is None, (key, r["message"])
        if r["trajectory_valid"]:
            assert r["solved"] == 1
            for c in SOLVED_COLUMNS:
                assert r[c] is not None, (key, c)
            assert r["simplified_solution_length"] <= r["solution_length"] + 1e-9
            assert r["trajectory_duration"] > 0 and r["validity_checks"] > 0
    # seeds are base + run index; every (experiment, planner, run) key is there
    assert all(r["seed"] == r["run_index"] for r in runs_by_key.values())
    assert sum(r["trajectory_valid"] for r in runs_by_key.values()) >= len(runs_by_key) // 2
    return runs_by_key


def _check_ingest(db: Path, logs: list[Path], tmp: Path) -> None:
    """ompl_benchmark_statistics reads the logs into the same tables, columns and values."""
    assert STATS.is_file(), "ompl_benchmark_statistics is not installed in this environment"
    ing = tmp / "ingested.db"
    proc = subprocess.run([str(STATS), *map(str, logs), "-d", str(ing)], capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == 0, proc.stderr
    for table in ("experiments", "plannerConfigs", "enums", "runs", "progress"):
        assert _columns(ing, table) == _columns(db, table), table
        n = _rows(ing, f"SELECT COUNT(*) FROM {table}")[0][0]
        assert n == _rows(db, f"SELECT COUNT(*) FROM {table}")[0][0], table
    views = "SELECT name FROM sqlite_master WHERE type = 'view' ORDER BY name"
    assert [r[0] for r in _rows(ing, views)] == [r[0] for r in _rows(db, views)]
    mine, theirs = _keyed_runs(db), _keyed_runs(ing)
    assert mine.keys() == theirs.keys()
    for k, r in mine.items():
        for c, v in r.items():
            w = theirs[k][c]
            if isinstance(v, float) and isinstance(w, float):
                assert w == pytest.approx(v, rel=1e-12, abs=1e-15), (k, c)
            else:
                assert w == v, (k, c)
    cfg_sql = "SELECT name, settings FROM plannerConfigs ORDER BY name"
    assert [tuple(r) for r in _rows(ing, cfg_sql)] == [tuple(r) for r in _rows(db, cfg_sql)]
    props = ", ".join(n for n, _ in EXPERIMENT_PROPERTIES)
    exp_sql = f"SELECT name, timelimit, runcount, version, seed, {props} FROM experiments ORDER BY name"
    assert [tuple(r) for r in _rows(ing, exp_sql)] == [tuple(r) for r in _rows(db, exp_sql)]


def _options(tmp: Path, **kw) -> BenchOptions:
    base = dict(planners=parse_planners("RRTConnect,PRM"), runs=2, time_limit=0.3, simplify_time_limit=0.3,
                db=tmp / "results.db", workers=2, quiet=True)
    base.update(kw)
    return BenchOptions(**base)


# ------------------------------------------------------------------------------ light, no runs
def test_import_is_light() -> None:
    code = ("import sys, manipplan.bench, manipplan.bench.cli; "
            "print(','.join(m for m in ('ompl', 'pinocchio', 'numpy', 'coal', 'matplotlib', 'ray') "
            "if m in sys.modules))")
    out = subprocess.run([PY, "-c", code], capture_output=True, text=True, timeout=60, check=True)
    assert out.stdout.strip() == ""


def test_run_properties_are_log_tokens() -> None:
    for name, kind in RUN_PROPERTIES:
        assert kind in ("REAL", "INTEGER", "BOOLEAN", "ENUM", "STRING")
        assert name == name.strip() and ";" not in name
    for name, _ in EXPERIMENT_PROPERTIES:
        assert " " not in name
    assert [n for n, _ in EXPERIMENT_PROPERTIES] == sorted(n for n, _ in EXPERIMENT_PROPERTIES)


def test_expand_problems(tmp_path: Path, mbm_dir: Path) -> None:
    root = mbm_dir / "panda"
    every = expand_problems([root], limit=2)
    sets = sorted({p.problem_set for p in every})
    assert sets == sorted(d.name for d in root.iterdir() if d.is_dir()) and len(every) == 2 * len(sets)
    box = expand_problems([root / "box"])
    assert len(box) == 100 and box[0].name == "box/scene0001" and box[0].kind == "moveit"
    sc, rq = box[0].scene, box[0].request
    assert expand_problems([f"{sc}:{rq}"])[0] == box[0]
    assert expand_problems([sc, rq], moveit_pairs=True)[0] == box[0]
    scenes = expand_problems([REPO / "scenes"])
    assert {p.kind for p in scenes} == {"scene"} and len(scenes) == len(list((REPO / "scenes").glob("*.yaml")))
    assert len(expand_problems([SCENES[0], SCENES[0]])) == 1  # repeats are dropped
    other = tmp_path / "scenes"
    other.mkdir()
    shutil.copy(SCENES[0], other / SCENES[0].name)
    with pytest.raises(BenchError, match="experiment name"):
        expand_problems([SCENES[0], other / SCENES[0].name])
    with pytest.raises(BenchError, match="no such file"):
        expand_problems([tmp_path / "missing.yaml"])
    with pytest.raises(BenchError, match="MotionPlanRequest file not found"):
        expand_problems([f"{sc}:{tmp_path / 'nope.yaml'}"])


def test_suite_validation(tmp_path: Path) -> None:
    src = tmp_path / "suite.yaml"
    good = {
        "name": "demo", "problems": [str(SCENES[0]), {"path": str(SCENES[1]), "set": "mine", "name": "p1"}],
        "planners": ["rrtconnect", {"planner": "RRT", "name": "RRT_r05", "params": {"range": 0.5}}],
        "runs": 3, "time_limit": 0.5, "db": "out/r.db", "workers": 1,
    }
    s = parse_suite(good, src)
    assert [p.name for p in s.problems] == ["scenes/panda_table", "mine/p1"]
    assert [(c.name, c.planner, c.params) for c in s.planners] == [
        ("RRTConnect", "RRTConnect", ()), ("RRT_r05", "RRT", (("range", 0.5),))]
    assert s.db == tmp_path / "out" / "r.db" and s.options["runs"] == 3
    opts = BenchOptions(planners=s.planners, db=s.db, **s.options)
    assert opts.planner_settings(s.planners[1])["range"] == "0.5"
    bad = [
        ({**good, "run": 3}, r"run: unknown key 'run'; did you mean 'runs'"),
        ({**good, "problems": [{"path": str(SCENES[0]), "sets": "x"}]}, r"problems\[0\]\.sets: unknown key"),
        ({**good, "planners": [{"planner": "RRT", "param": {}}]}, r"planners\[0\]\.param: unknown key"),
        ({**good, "planners": ["RRTConnnect"]}, r"planners\[0\]: unknown planner .*RRTConnect"),
        ({**good, "planners": ["RRT", "RRT"]}, "given twice"),
        ({**good, "runs": "3"}, "runs: expected int"),
        ({**good, "problems": [str(tmp_path / "nope.yaml")]}, r"problems\[0\]: .*no such file"),
        ([1, 2], "a suite file is a mapping"),
    ]
    for data, msg in bad:
        with pytest.raises(BenchError, match=msg):
            parse_suite(data, src)
    # from a file, with command-line flags over the file's values
    from manipplan.bench.cli import _options, build_parser

    src.write_text(f"name: demo\nproblems: [{SCENES[0]}]\nplanners: [PRM]\nruns: 4\ndb: r.db\nworkers: 1\n")
    opts, problems, report = _options(build_parser().parse_args(["--suite", str(src), "--runs", "2"]))
    assert (opts.runs, opts.workers, opts.name, [c.name for c in opts.planners]) == (2, 1, "demo", ["PRM"])
    assert opts.db == tmp_path / "r.db" and report == tmp_path / "r_report" and len(problems) == 1
    src.write_text("runs: 1\nruns: 2\n")
    with pytest.raises(BenchError, match="duplicate key"):
        _options(build_parser().parse_args(["--suite", str(src)]))
    with pytest.raises(BenchError, match="backend must be"):
        BenchOptions(backend="slurm")
    with pytest.raises(BenchError, match="runs must be a positive integer"):
        BenchOptions(runs=0)


# ------------------------------------------------------------------------------ batches
@pytest.fixture(scope="module")
def local_batch(tmp_path_factory: pytest.TempPathFactory):
    tmp = tmp_path_factory.mktemp("bench_local")
    problems = expand_problems(SCENES)
    opts = _options(tmp)
    result = run_batch(problems, opts)
    return tmp, opts, result


def test_local_batch_records_every_run(local_batch) -> None:
    tmp, opts, result = local_batch
    assert result.completed == result.total == 12 and result.skipped == 0 and not result.faults
    _check_batch_db(opts.db, 3, 2, 2)
    assert len(result.logs) == 3 and all(p.suffix == ".log" for p in result.logs)
    assert (opts.logs_path / "workers").is_dir()  # each worker's stdout/stderr


def test_ompl_benchmark_statistics_ingests_the_logs(local_batch) -> None:
    tmp, opts, result = local_batch
    _check_ingest(opts.db, result.logs, tmp)


def test_summary_and_report(local_batch) -> None:
    tmp, opts, _ = local_batch
    rows = summarize(opts.db)
    # a folder of scene files of two robots is two sets: nothing pooled across robots
    assert [(r.set_label, r.planner, r.runs) for r in rows] == [
        ("panda / scenes", "RRTConnect", 4), ("panda / scenes", "PRM", 4),
        ("xarm7 / scenes", "RRTConnect", 2), ("xarm7 / scenes", "PRM", 2)]
    for r in rows:
        assert 0 <= r.success_pct <= 100 and r.plan_time_median <= r.plan_time_p95
    per = summarize(opts.db, per_problem=True)
    assert sorted({(r.robot, r.problem) for r in per}) == [
        ("panda", "panda_shelf"), ("panda", "panda_table"), ("xarm7", "xarm7_shelf")]
    assert all(r.runs == 2 for r in per)
    from manipplan.bench.summary import PROBLEM_COLUMNS, table_cells

    assert PROBLEM_COLUMNS[:3] == ("robot / set", "problem", "planner")
    assert table_cells(per[0])[:2] == [per[0].set_label, per[0].problem]
    from manipplan.bench.cli import write_report

    notes: list[str] = []
    html = write_report(opts.db, tmp / "report", say=notes.append).read_text()
    assert html.count("<table>") == 2 and "RRTConnect" in html and "per problem" in html
    assert "xarm7 / scenes" in html and "panda_shelf" in html
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        assert any("matplotlib" in n for n in notes)
    else:
        assert html.count("data:image/png;base64,") == 3
        assert {p.name for p in (tmp / "report").glob("*.png")} == {"plan_time.png", "path_length.png", "success.png"}


def test_ray_batch(tmp_path: Path) -> None:
    pytest.importorskip("ray", reason="ray is not installed (optional extra manipplan[ray])")
    problems = expand_problems(SCENES)
    opts = _options(tmp_path, backend="ray")
    result = run_batch(problems, opts)
    assert result.completed == 12 and not result.faults
    _check_batch_db(opts.db, 3, 2, 2)
    _check_ingest(opts.db, result.logs, tmp_path)


@pytest.fixture
def fault_planners():  # noqa: ANN201
    import fault_planners as fp

    fp.register()  # test planners, through the public registry (the spawned workers register them too)
    yield fp.KINDS
    fp.unregister()


def test_crash_and_hang_are_recorded(tmp_path: Path, fault_planners: dict[str, str]) -> None:
    KINDS = fault_planners  # noqa: N806
    opts = _options(tmp_path, planners=parse_planners(",".join(KINDS)),
                    runs=2, time_limit=0.2, simplify_time_limit=0.2, timeout_margin=1.0)
    result = run_batch(expand_problems(SCENES[:1]), opts)
    assert result.completed == 8 and result.faults == {"crash": 4, "timeout": 2, "exception": 1}
    runs = _keyed_runs(opts.db)
    for (_, cfg, i), r in runs.items():
        kind = KINDS[cfg.removeprefix("geometric_")]
        kind = "" if kind == "raise" and i != 1 else kind  # FlakyRRTConnect raises only with seed 1
        if kind == "":
            assert r["outcome"] == "solved" and r["fault"] is None
        elif kind == "raise":
            assert (r["fault"], r["status"]) == ("exception", STATUS_CODE["crashed"])
            assert "injected fault" in r["message"]
        elif kind == "hang":
            assert (r["fault"], r["outcome"], r["status"]) == ("timeout", "timeout", STATUS_CODE["timeout"])
            assert r["total_time"] >= 1.4 and "worker killed" in r["message"]
        else:
            assert (r["fault"], r["outcome"], r["status"]) == ("crash", "crashed", STATUS_CODE["crashed"])
            sig = "code 139" if kind == "crash" else "SIGSEGV"
            assert sig in r["message"], r["message"]
        assert r["seed"] == i and r["worker"]
    assert "Segmentation fault" in next(r["message"] for k, r in runs.items() if "Segfault" in k[1])
    assert _rows(opts.db, "SELECT COUNT(*) FROM runs")[0][0] == 8


def test_kill_midway_and_resume(tmp_path: Path) -> None:
    from manipplan.bench.cli import main

    db = tmp_path / "kill.db"
    args = [*map(str, SCENES), "--planners", "RRTConnect,PRM", "--runs", "3", "--time-limit", "0.2",
            "--simplify-time-limit", "0.2", "--db", str(db), "--no-report", "-q"]
    total = 3 * 2 * 3
    # the driver prints a line per committed run: read 4, then kill (no polling)
    proc = subprocess.Popen([PY, str(DRIVER), *args, "--workers", "1"], cwd=tmp_path, start_new_session=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert proc.stdout is not None
        n = 0
        for line in proc.stdout:  # blocks until the next line (EOF: the batch ended)
            n += line.startswith("recorded ")
            if n == 4:
                break
        assert n == 4 and proc.poll() is None, f"batch ended before it could be killed: {proc.stderr.read()}"
        os.killpg(proc.pid, signal.SIGKILL)  # the batch's own process group: parent and its workers
    finally:
        proc.wait(timeout=30)
        for stream in (proc.stdout, proc.stderr):
            if stream:
                stream.close()
    before = _keyed_runs(db)
    assert 4 <= len(before) < total
    # without --resume an existing database is refused
    assert main([*args, "--workers", "2"]) == 2
    assert main([*args, "--workers", "2", "--resume"]) == 0
    after = _keyed_runs(db)  # raises on a duplicated key
    assert len(after) == total
    assert {(e, c, i) for e, c, i in after} == {
        (f"scenes/{s.stem}", f"geometric_{p}", i) for s in SCENES for p in ("RRTConnect", "PRM") for i in range(3)}
    for k, r in before.items():  # runs recorded before the kill are untouched
        assert after[k] == r
    assert _rows(db, "SELECT runcount FROM experiments")[0][0] == 3
    # a second resume has nothing left to do
    assert main([*args, "--workers", "1", "--resume"]) == 0
    assert len(_keyed_runs(db)) == total
