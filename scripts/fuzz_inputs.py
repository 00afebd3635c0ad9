"""Property-based fuzzing of every input reader: bad input must raise ``ManipplanError``, nothing else.

Documents are generated from valid seeds (the bundled scenes, robot configs, a synthetic MoveIt
scene/request pair and, when present, MotionBenchMaker pairs) by random mutations: dropped keys,
renamed (typo) keys, unknown keys, values replaced by wrong types / NaN / infinities / huge
numbers / unicode, lists made too short or too long, nodes wrapped or turned into strings; plus
corrupted YAML text. Each document goes through

* ``scene``: :func:`manipplan.scene.parse_scene`, then (when it parses)
  :func:`manipplan.resolve.problem_from_spec`;
* ``scene_text``: :func:`manipplan.scene.load_scene` on corrupted YAML text;
* ``moveit``: :func:`planning_scene_from_dict` + :func:`motion_plan_request_from_dict`, then
  :func:`moveit_problem` and :func:`problem_from_moveit` (Panda) when both parse;
* ``robot``: :func:`manipplan.registry.load_robot_spec` on the YAML written to a file, then
  :meth:`Robot.from_spec` when it loads;
* ``suite``: :func:`manipplan.bench.suite.parse_suite`, then ``BenchOptions`` from what it sets.

An *escape* is any exception that is not a :class:`~manipplan.errors.ManipplanError`.

    python scripts/fuzz_inputs.py --examples 10000          # all targets, 10,000 examples in total
    python scripts/fuzz_inputs.py --examples 2000 --target moveit

Prints examples run per target and the escapes found (distinct by exception type and place);
exit code 1 if there was any escape. ``tests/test_fuzz.py`` runs the same properties with a
small, derandomized example budget.
"""

from __future__ import annotations

import argparse
import copy
import sys
import tempfile
import time
import traceback
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

if __name__ == "__main__":  # keep hypothesis' caches out of the working tree
    import os

    os.environ.setdefault("HYPOTHESIS_STORAGE_DIRECTORY", str(Path(tempfile.gettempdir()) / "manipplan-hypothesis"))
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

REPO = Path(__file__).resolve().parents[1]
MBM = REPO.parent / "shared" / "mbm" / "panda"

# --------------------------------------------------------------------------------------------
# Seeds
# --------------------------------------------------------------------------------------------

_MESH_OBJ = "v 0 0 0\nv 0.1 0 0\nv 0 0.1 0\nv 0 0 0.1\nf 1 2 3\nf 1 2 4\nf 1 3 4\nf 2 3 4\n"

EXTRA_SCENES: list[dict[str, Any]] = [
    {
        "robot": {"name": "panda", "fixed_joints": {"panda_finger_joint1": 0.02}},
        "start": [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785],
        "goal": {"position": [0.4, 0.1, 0.5], "rpy": [3.14159, 0.0, 0.0], "position_tolerance": 0.01,
                 "orientation_tolerance": 0.1},
        "obstacles": [
            {"name": "m", "type": "mesh", "path": "tetra.obj", "scale": [1, 2, 1],
             "pose": {"position": [0.6, 0, 0.2], "quat_xyzw": [0, 0, 0, 1]}},
            {"name": "c", "type": "capsule", "radius": 0.05, "length": 0.1, "pose": {"position": [0, 0.6, 0.3]}},
            {"name": "s", "type": "sphere", "radius": 0.05, "pose": {"position": [0, -0.6, 0.3]}},
        ],
        "attached": [{"name": "tool", "type": "box", "size": [0.02, 0.02, 0.05], "link": "panda_hand",
                      "pose": {"position": [0, 0, 0.12]}, "touch_links": ["panda_leftfinger"]}],
        "allowed_collisions": [["m", "panda_link0"]],
        "padding": 0.001,
        "planner": {"name": "RRTConnect", "time_limit": 0.5, "seed": 3, "simplify": True,
                    "simplify_time_limit": 0.1, "params": {"range": 0.5}},
        "limits": {"velocity_scaling": 0.5, "acceleration_scaling": 0.5, "torque": False},
    },
    {
        "name": "ur5_named", "description": "named states",
        "robot": "ur5", "start": "ready", "goal": "zero",
        "constraints": [{"type": "orientation", "frame": "tool0", "axis": [0, 0, 1], "direction": [0, 0, -1],
                         "tolerance": 0.1}],
    },
]


def scene_seeds() -> list[dict[str, Any]]:
    out = []
    for p in sorted((REPO / "scenes").glob("*.yaml")):
        out.append(yaml.safe_load(p.read_text()))
    return out + copy.deepcopy(EXTRA_SCENES)


SYN_MOVEIT_SCENE: dict[str, Any] = {
    "name": "syn",
    "robot_model_name": "panda",
    "fixed_frame_transforms": [{"header": {"frame_id": "world"}, "child_frame_id": "table_frame",
                                "transform": {"translation": [0.5, 0, 0], "rotation": [0, 0, 0, 1]}}],
    "robot_state": {
        "joint_state": {"name": ["panda_joint1", "panda_finger_joint1"], "position": [0.0, 0.04]},
        "multi_dof_joint_state": {"transforms": [{"translation": {"x": 0, "y": 0, "z": 0},
                                                  "rotation": {"x": 0, "y": 0, "z": 0, "w": 1}}]},
        "attached_collision_objects": [{
            "link_name": "panda_hand", "touch_links": ["panda_leftfinger"],
            "object": {"id": "held", "header": {"frame_id": "panda_hand"},
                       "primitives": [{"type": 2, "dimensions": [0.02]}],
                       "primitive_poses": [{"position": [0, 0, 0.1], "orientation": [0, 0, 0, 1]}]}}],
    },
    "world": {"collision_objects": [
        {"id": "table", "header": {"frame_id": "table_frame"}, "operation": "ADD",
         "pose": {"position": {"x": 0, "y": 0, "z": 0}, "orientation": {"x": 0, "y": 0, "z": 0, "w": 1}},
         "primitives": [{"type": "box", "dimensions": [0.5, 1.0, 0.04]},
                        {"type": "cylinder", "dimensions": [0.2, 0.03]}],
         "primitive_poses": [{"position": [0, 0, 0.1], "orientation": [0, 0, 0, 1]},
                             {"position": [0, 0.3, 0.2], "orientation": [0, 0, 0, 1]}]},
        {"id": "tri", "header": {"frame_id": "world"},
         "meshes": [{"vertices": [[0, 0, 0], [0.1, 0, 0], [0, 0.1, 0]], "triangles": [{"vertex_indices": [0, 1, 2]}]}],
         "mesh_poses": [{"position": [0, -0.6, 0.5], "orientation": [0, 0, 0, 1]}]},
        {"id": "gone", "operation": 1},
    ]},
    "allowed_collision_matrix": {
        "entry_names": ["table", "panda_link0"],
        "entry_values": [{"enabled": [False, True]}, [True, False]],
        "default_entry_names": ["tri"], "default_entry_values": [False],
    },
}

SYN_MOVEIT_REQUEST: dict[str, Any] = {
    "group_name": "panda_arm",
    "planner_id": "panda_arm[RRTConnectkConfigDefault]",
    "allowed_planning_time": 0.5,
    "num_planning_attempts": 1,
    "max_velocity_scaling_factor": 0.5,
    "max_acceleration_scaling_factor": 0,
    "start_state": {"joint_state": {
        "name": [f"panda_joint{i}" for i in range(1, 8)] + ["panda_finger_joint1", "panda_finger_joint2"],
        "position": [0, -0.785, 0, -2.356, 0, 1.571, 0.785, 0.04, 0.04]}},
    "goal_constraints": [{"joint_constraints": [
        {"joint_name": f"panda_joint{i}", "position": v, "tolerance_above": 0.001, "tolerance_below": 0.001}
        for i, v in zip(range(1, 8), [0.5, -0.5, 0, -2.0, 0, 1.6, 0.8], strict=True)]}],
}

SYN_POSE_REQUEST: dict[str, Any] = {
    "group_name": "panda_arm",
    "start_state": {"joint_state": {"name": [f"panda_joint{i}" for i in range(1, 8)],
                                    "position": [0, -0.785, 0, -2.356, 0, 1.571, 0.785]}},
    "goal_constraints": [{
        "position_constraints": [{"link_name": "panda_hand", "header": {"frame_id": "world"},
                                  "target_point_offset": {"x": 0, "y": 0, "z": 0},
                                  "constraint_region": {"primitives": [{"type": "sphere", "dimensions": [0.01]}],
                                                        "primitive_poses": [{"position": [0.4, 0, 0.5]}]}}],
        "orientation_constraints": [{"link_name": "panda_hand", "header": {"frame_id": ""},
                                     "orientation": [1, 0, 0, 0], "absolute_x_axis_tolerance": 0.1,
                                     "absolute_y_axis_tolerance": 0.1, "absolute_z_axis_tolerance": 0.1}]}],
}


def moveit_seeds() -> list[tuple[dict[str, Any], dict[str, Any]]]:
    out = [(copy.deepcopy(SYN_MOVEIT_SCENE), copy.deepcopy(SYN_MOVEIT_REQUEST)),
           (copy.deepcopy(SYN_MOVEIT_SCENE), copy.deepcopy(SYN_POSE_REQUEST))]
    if MBM.is_dir():
        for d in sorted(MBM.iterdir()):
            sc, rq = d / "scene0001.yaml", d / "request0001.yaml"
            if sc.is_file() and rq.is_file():
                out.append((yaml.safe_load(sc.read_text()), yaml.safe_load(rq.read_text())))
    return out


def robot_seeds() -> list[dict[str, Any]]:
    out = []
    for p in sorted((REPO / "robots").glob("*.yaml")):
        doc = yaml.safe_load(p.read_text())
        # the fuzzed copy is written elsewhere: make relative file paths absolute
        for k in ("urdf", "srdf"):
            v = doc.get(k)
            if isinstance(v, str) and not v.startswith("package://") and not Path(v).is_absolute():
                doc[k] = str((p.parent / v).resolve())
        out.append(doc)
    return out


def suite_seeds() -> list[dict[str, Any]]:
    scenes = REPO / "scenes"
    out: list[dict[str, Any]] = [{
        "name": "fuzz", "problems": [str(scenes / "panda_table.yaml"),
                                     {"path": str(scenes / "ur5_table.yaml"), "set": "demo", "name": "u"}],
        "robot": "panda", "limit": 1,
        "planners": ["RRTConnect", {"planner": "RRT", "name": "RRT_r05", "params": {"range": 0.5}}],
        "runs": 2, "time_limit": 0.5, "seed": 0, "db": "r.db", "log_dir": "logs", "report": "rep",
        "workers": 1, "backend": "local", "independent_check": False, "validation_backend": "coal",
        "collision_backend": "coal", "simplify_time_limit": 0.1, "timeout_margin": 5,
    }]
    if MBM.is_dir():
        d = MBM / "box"
        out.append({"problems": [str(MBM), {"scene": str(d / "scene0001.yaml"), "request": str(d / "request0001.yaml"),
                                            "set": "mine", "robot": "panda"}],
                    "planners": ["PRM"], "limit": 2})
    return out


# --------------------------------------------------------------------------------------------
# Mutations
# --------------------------------------------------------------------------------------------

NASTY: list[Any] = [
    None, True, False, 0, 1, -1, 2**63, -(2**63), 10**400, 1e308, -1e308, 5e-324, -0.0,
    float("nan"), float("inf"), float("-inf"), "", " ", "nan", "inf", "1e-3", "1e999", "0x10", "ready",
    "panda", "box", "ADD", "ü∂ñíçødé ✓", "\x00", "a" * 300, "package://nope/x.urdf", "../../etc/passwd",
    [], {}, [[]], [None], {"": None}, {None: 1}, {1: 2}, [float("nan")] * 3, [1, 2], [1, 2, 3], [0, 0, 0, 0],
    [1, 2, 3, 4, 5, 6, 7, 8], {"x": 1, "y": 2}, {"position": [0, 0, 0]}, "\udc80", "~nobody/x",
    "/", ".", "scene.yaml:request.yaml",
]

finite = st.floats(allow_nan=False, allow_infinity=False, width=64)
scalar = st.one_of(
    st.sampled_from(NASTY), st.integers(), st.floats(), st.text(max_size=12), st.booleans(), st.none(),
    finite.map(lambda x: str(x)),
    st.builds(lambda: 10**5000),  # beyond str(); not in NASTY, whose repr hypothesis prints
)
value = st.recursive(
    scalar,
    lambda inner: st.one_of(st.lists(inner, max_size=5),
                            st.dictionaries(st.one_of(st.text(max_size=8), st.integers()), inner, max_size=4)),
    max_leaves=12,
)


def _paths(node: Any, prefix: tuple = ()) -> list[tuple]:
    out = [prefix]
    if isinstance(node, dict):
        for k, v in node.items():
            out += _paths(v, (*prefix, k))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            out += _paths(v, (*prefix, i))
    return out


def _get(node: Any, path: tuple) -> Any:
    for k in path:
        node = node[k]
    return node


def _typo(k: Any, draw: Callable) -> Any:
    s = str(k)
    if not s:
        return "x"
    i = draw(st.integers(0, len(s) - 1))
    op = draw(st.sampled_from(["drop", "dup", "swap", "upper"]))
    if op == "drop":
        return s[:i] + s[i + 1:] or "x"
    if op == "dup":
        return s[:i] + s[i] + s[i:]
    if op == "swap" and i + 1 < len(s):
        return s[:i] + s[i + 1] + s[i] + s[i + 2:]
    return s.upper() if s.upper() != s else s + "_"


MUTATIONS = ("replace", "replace", "drop", "drop", "typo_key", "unknown_key", "shorten", "lengthen", "wrap",
             "stringify", "to_list", "to_dict", "negate", "scale", "nan_in", "perturb", "perturb", "perturb")


@st.composite
def mutated(draw: Callable, seeds: list[Any], max_mutations: int = 4) -> Any:
    doc = copy.deepcopy(draw(st.sampled_from(seeds)))
    n = draw(st.sampled_from([1, 1, 1, 1, 2, 2, 3, 4]))
    for _ in range(min(n, max_mutations)):
        paths = _paths(doc)
        path = draw(st.sampled_from(paths))
        op = draw(st.sampled_from(MUTATIONS))
        node = _get(doc, path)
        new: Any = node
        if op == "replace":
            new = copy.deepcopy(draw(value))
        elif op == "drop" and path:
            parent = _get(doc, path[:-1])
            del parent[path[-1]]
            continue
        elif op == "typo_key" and path and isinstance(_get(doc, path[:-1]), dict):
            parent = _get(doc, path[:-1])
            parent[_typo(path[-1], draw)] = parent.pop(path[-1])
            continue
        elif op == "unknown_key" and isinstance(node, dict):
            node[draw(st.one_of(st.text(max_size=10), st.sampled_from(["type", "name", "position", "radius",
                                                                       "size", "pose", "robot", "x"])))] = copy.deepcopy(draw(value))
            continue
        elif op == "shorten" and isinstance(node, list | str) and len(node):
            new = node[: draw(st.integers(0, len(node) - 1))]
        elif op == "lengthen" and isinstance(node, list):
            new = node + [node[-1] if node else 0] * draw(st.integers(1, 3))
        elif op == "wrap":
            new = draw(st.sampled_from([[node], {"x": node}]))
        elif op == "stringify":
            new = _safe_repr(node, 10_000) if not isinstance(node, str) else node + " x"
        elif op == "to_list" and isinstance(node, dict):
            new = list(node.values())
        elif op == "to_dict" and isinstance(node, list):
            new = {str(i): v for i, v in enumerate(node)}
        elif op == "negate" and isinstance(node, int | float) and not isinstance(node, bool):
            new = -node
        elif op == "scale" and isinstance(node, int | float) and not isinstance(node, bool):
            try:
                new = node * draw(st.sampled_from([0, 1e-12, 1e6, 1e300, 10**30]))
            except OverflowError:
                new = float("inf")
        elif op == "perturb" and isinstance(node, int | float) and not isinstance(node, bool):
            try:
                new = node + draw(st.sampled_from([0.01, -0.01, 0.3, -0.3, 1.0, -1.0, 3.0, -3.0, 10.0]))
            except OverflowError:
                new = node
        elif op == "perturb" and isinstance(node, list) and node and all(
                isinstance(x, int | float) and not isinstance(x, bool) for x in node):
            try:
                new = [x + draw(st.sampled_from([0.0, 0.1, -0.1, 0.5, -0.5, 2.0])) for x in node]
            except OverflowError:
                new = node
        elif op == "nan_in" and isinstance(node, list) and node:
            new = list(node)
            new[draw(st.integers(0, len(node) - 1))] = draw(st.sampled_from([float("nan"), float("inf"), "x", None]))
        else:
            new = copy.deepcopy(draw(value))
        if path:
            _get(doc, path[:-1])[path[-1]] = new
        else:
            doc = new
    return doc


def corrupt_text(text: str, draw: Callable) -> str:
    for _ in range(draw(st.integers(1, 4))):
        i = draw(st.integers(0, max(0, len(text) - 1)))
        op = draw(st.sampled_from(["delete", "insert", "truncate", "indent"]))
        if op == "delete":
            text = text[:i] + text[i + draw(st.integers(1, 5)):]
        elif op == "insert":
            text = text[:i] + draw(st.sampled_from([":", "[", "]", "{", "}", "-", "\t", "'", '"', "&a", "*a", "!!python/object:os.system", "%", "\n", " ", "\x00", "é", "---\n", "? "])) + text[i:]
        elif op == "truncate":
            text = text[:i]
        else:
            text = text[:i] + "\n   " + text[i:]
    return text


# --------------------------------------------------------------------------------------------
# Targets: each returns normally or raises ManipplanError; anything else is an escape
# --------------------------------------------------------------------------------------------


@dataclass
class Context:
    """Shared state for the targets: a folder for files, cached robots, counters."""

    tmp: Path
    build_problems: bool = True
    robots: dict[str, Any] = field(default_factory=dict)
    panda: Any = None
    counts: Counter = field(default_factory=Counter)

    def __post_init__(self) -> None:
        (self.tmp / "tetra.obj").write_text(_MESH_OBJ)
        (self.tmp / "notmesh.stl").write_text("solid nothing here\n")


def _robot_for(ctx: Context, spec: Any) -> Any:
    from manipplan.errors import ManipplanError
    from manipplan.resolve import robot_for_spec

    key = repr(spec.robot)
    if key not in ctx.robots:
        try:
            ctx.robots[key] = robot_for_spec(spec)
        except ManipplanError as exc:
            ctx.robots[key] = exc
    r = ctx.robots[key]
    if isinstance(r, Exception):
        raise r
    return r


def check_scene(ctx: Context, doc: Any) -> None:
    from manipplan.resolve import problem_from_spec
    from manipplan.scene import parse_scene

    spec = parse_scene(doc, source=ctx.tmp / "scene.yaml")
    ctx.counts["scene_parsed"] += 1
    if ctx.build_problems:
        robot = _robot_for(ctx, spec)
        problem_from_spec(spec, robot=robot, time_limit=0.05, goal_ik_solutions=1)
        ctx.counts["scene_problem_built"] += 1


def check_scene_text(ctx: Context, text: str) -> None:
    from manipplan.scene import load_scene

    p = ctx.tmp / "text.yaml"
    p.write_text(text, encoding="utf-8", errors="surrogatepass")
    load_scene(p)
    ctx.counts["scene_text_parsed"] += 1


def check_moveit(ctx: Context, pair: tuple[Any, Any]) -> None:
    from manipplan.resolve import problem_from_moveit
    from manipplan.robot import Robot
    from manipplan.scene import (
        motion_plan_request_from_dict,
        moveit_problem,
        planning_scene_from_dict,
    )

    scene_doc, request_doc = pair
    errors: list[Exception] = []
    from manipplan.errors import ManipplanError

    try:
        sc = planning_scene_from_dict(scene_doc, source=ctx.tmp / "scene.yaml")
    except ManipplanError as exc:
        errors.append(exc)
        sc = None
    try:
        rq = motion_plan_request_from_dict(request_doc, source=ctx.tmp / "request.yaml")
    except ManipplanError as exc:
        errors.append(exc)
        rq = None
    if sc is None or rq is None:
        raise errors[0]
    mp = moveit_problem(sc, rq)
    ctx.counts["moveit_parsed"] += 1
    if ctx.build_problems:
        if ctx.panda is None:
            ctx.panda = Robot.load("panda")
        problem_from_moveit(mp, ctx.panda, time_limit=0.05, goal_ik_solutions=1)
        ctx.counts["moveit_problem_built"] += 1


def check_suite(ctx: Context, doc: Any) -> None:
    from manipplan.bench.options import BenchOptions
    from manipplan.bench.suite import parse_suite

    suite = parse_suite(doc, ctx.tmp / "suite.yaml")
    kw: dict[str, Any] = dict(suite.options)
    if suite.planners:
        kw["planners"] = suite.planners
    BenchOptions(**kw)
    ctx.counts["suite_parsed"] += 1


def check_robot(ctx: Context, doc: Any) -> None:
    from manipplan.registry import load_robot_spec
    from manipplan.robot import Robot

    p = ctx.tmp / "robot_cfg.yaml"
    try:
        text = yaml.safe_dump(doc, allow_unicode=True)
    except (yaml.YAMLError, TypeError, ValueError):  # not representable as YAML: nothing to test
        ctx.counts["robot_not_yaml_representable"] += 1
        return
    p.write_text(text, encoding="utf-8", errors="surrogatepass")
    spec = load_robot_spec(p)
    ctx.counts["robot_spec_loaded"] += 1
    Robot.from_spec(spec)
    ctx.counts["robot_built"] += 1


# --------------------------------------------------------------------------------------------
# Running
# --------------------------------------------------------------------------------------------


@dataclass
class Escape:
    target: str
    kind: str
    where: str
    message: str
    example: str
    count: int = 1


def _safe_repr(x: Any, limit: int) -> str:
    try:
        return repr(x)[:limit]
    except ValueError:  # an integer beyond str()'s digit limit
        return f"<unprintable {type(x).__name__}>"


def _place(exc: BaseException) -> str:
    tb = traceback.extract_tb(exc.__traceback__)
    own = [f for f in tb if "/manipplan/" in f.filename] or tb
    f = own[-1]
    return f"{Path(f.filename).name}:{f.lineno} ({f.name})"


class Recorder:
    """Runs a target on one example, counting outcomes and recording escapes."""

    def __init__(self) -> None:
        self.examples: Counter = Counter()
        self.rejected: Counter = Counter()
        self.escapes: dict[tuple[str, str, str], Escape] = {}

    def run(self, target: str, fn: Callable[[], None], example: Any) -> BaseException | None:
        from manipplan.errors import ManipplanError

        self.examples[target] += 1
        try:
            fn()
        except ManipplanError:
            self.rejected[target] += 1
            return None
        except Exception as exc:  # an escape
            key = (target, type(exc).__name__, _place(exc))
            if key in self.escapes:
                self.escapes[key].count += 1
            else:
                self.escapes[key] = Escape(target, type(exc).__name__, key[2], str(exc)[:300],
                                           _safe_repr(example, 600))
            return exc
        return None


TARGETS = ("scene", "scene_text", "moveit", "robot", "suite")


def strategies() -> dict[str, Any]:
    scenes = scene_seeds()

    @st.composite
    def scene_text(draw: Callable) -> str:
        doc = draw(st.one_of(mutated(scenes, 2), st.sampled_from(scenes)))
        try:
            text = yaml.safe_dump(doc, allow_unicode=True, default_flow_style=draw(st.booleans()))
        except (yaml.YAMLError, TypeError, ValueError):
            text = _safe_repr(doc, 10_000)
        return corrupt_text(text, draw)

    pairs = moveit_seeds()

    @st.composite
    def moveit_pair(draw: Callable) -> tuple[Any, Any]:
        sc, rq = copy.deepcopy(draw(st.sampled_from(pairs)))
        which = draw(st.sampled_from(["scene", "request", "both"]))
        if which in ("scene", "both"):
            sc = draw(mutated([sc]))
        if which in ("request", "both"):
            rq = draw(mutated([rq]))
        return sc, rq

    return {
        "scene": st.one_of(mutated(scenes), mutated(scenes), mutated(scenes), value),
        "scene_text": scene_text(),
        "moveit": moveit_pair(),
        "robot": st.one_of(mutated(robot_seeds()), mutated(robot_seeds()), value),
        "suite": st.one_of(mutated(suite_seeds()), mutated(suite_seeds()), value),
    }


def run_target(target: str, examples: int, ctx: Context, rec: Recorder, *, seed: int | None = None) -> None:
    fn = {"scene": check_scene, "scene_text": check_scene_text, "moveit": check_moveit,
          "robot": check_robot, "suite": check_suite}[target]
    strat = strategies()[target]

    @settings(max_examples=examples, deadline=None, database=None, phases=[Phase.generate],
              suppress_health_check=list(HealthCheck), derandomize=seed is None)
    @given(strat)
    def prop(example: Any) -> None:
        rec.run(target, lambda: fn(ctx, example), example)

    if seed is not None:
        import hypothesis

        prop = hypothesis.seed(seed)(prop)
    prop()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--examples", type=int, default=10000, help="examples in total, split over the targets")
    ap.add_argument("--target", choices=(*TARGETS, "all"), default="all")
    ap.add_argument("--seed", type=int, default=None, help="random seed (default: derandomized)")
    ap.add_argument("--no-problems", action="store_true", help="only parse; do not build planning problems")
    args = ap.parse_args(argv)
    if args.examples < 1:
        ap.error(f"--examples must be >= 1, got {args.examples}")
    targets = TARGETS if args.target == "all" else (args.target,)
    # weights: building problems is slower than parsing
    weights = {"scene": 4, "scene_text": 2, "moveit": 3, "robot": 1, "suite": 1}
    total_w = sum(weights[t] for t in targets)
    rec = Recorder()
    t0 = time.perf_counter()
    import logging

    logging.getLogger("manipplan").setLevel(logging.ERROR)
    with tempfile.TemporaryDirectory(prefix="manipplan-fuzz-") as tmp:
        ctx = Context(Path(tmp), build_problems=not args.no_problems)
        shares = {t: max(1, args.examples * weights[t] // total_w) for t in targets}
        shares[targets[0]] += max(0, args.examples - sum(shares.values()))  # the rounding remainder
        for t in targets:
            n = shares[t]
            t1 = time.perf_counter()
            run_target(t, n, ctx, rec, seed=args.seed)
            print(f"{t:>10}: {rec.examples[t]:6d} examples, {rec.rejected[t]:6d} rejected with ManipplanError, "
                  f"{rec.examples[t] - rec.rejected[t] - sum(e.count for e in rec.escapes.values() if e.target == t):6d} accepted "
                  f"({time.perf_counter() - t1:.0f} s)", flush=True)
    n_esc = sum(e.count for e in rec.escapes.values())
    print(f"examples run: {sum(rec.examples.values())}; escapes: {n_esc} ({len(rec.escapes)} distinct); "
          f"{time.perf_counter() - t0:.0f} s; " + ", ".join(f"{k} {v}" for k, v in sorted(ctx.counts.items())))
    for e in sorted(rec.escapes.values(), key=lambda e: -e.count):
        print(f"\nESCAPE [{e.target}] {e.kind} at {e.where} x{e.count}: {e.message}\n  example: {e.example}")
    return 1 if rec.escapes else 0


if __name__ == "__main__":
    sys.exit(main())
