"""Problem sets: what a batch plans on, expanded from files and folders.

* ``scene.yaml`` — a manipplan scene file;
* ``scene.yaml:request.yaml`` — a MoveIt ``PlanningScene`` / ``MotionPlanRequest`` pair;
* a folder of ``sceneNNNN.yaml`` + ``requestNNNN.yaml`` pairs (MotionBenchMaker, e.g.
  ``mbm/panda/box``) — one problem set named after the folder;
* a folder whose sub-folders are such sets (``mbm/panda``) — every set;
* any other folder of ``*.yaml`` files — manipplan scene files, one set named after the folder.

Each problem is one *experiment* in the OMPL sense, named ``<set>/<file stem>``.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

from ..mbm import mbm_pairs
from .errors import BenchError

_TOKEN_RE = re.compile(r"[^A-Za-z0-9_.+\-]+")


@dataclass(frozen=True, kw_only=True)
class ProblemRef:
    """One benchmark problem, by file path (workers load it themselves)."""

    name: str  # experiment name, unique in a batch: "<set>/<stem>"
    problem_set: str
    kind: str  # "scene" (manipplan scene.yaml) | "moveit" (scene + request pair)
    scene: str  # absolute path
    request: str | None = None  # absolute path (moveit)
    robot: str = "panda"  # robot of a MoveIt pair (scene files name their own)

    def __post_init__(self) -> None:
        if self.kind not in ("scene", "moveit"):
            raise BenchError(f"problem kind must be scene or moveit, got {self.kind!r}")
        if (self.kind == "moveit") != (self.request is not None):
            raise BenchError(f"problem {self.name}: a MoveIt problem needs exactly a scene and a request")

    @property
    def files(self) -> tuple[str, ...]:
        return (self.scene,) if self.request is None else (self.scene, self.request)


def token(text: str) -> str:
    """A whitespace-free name usable in OMPL logs (and file names)."""
    return _TOKEN_RE.sub("_", text).strip("_") or "problem"


def _moveit(sc: Path, rq: Path, set_name: str | None, robot: str, name: str | None = None) -> ProblemRef:
    for p, what in ((sc, "PlanningScene"), (rq, "MotionPlanRequest")):
        if not p.is_file():
            raise BenchError(f"{what} file not found: {p}")
    s = token(set_name or sc.resolve().parent.name)
    return ProblemRef(name=f"{s}/{token(name or sc.stem)}", problem_set=s, kind="moveit",
                      scene=str(sc.resolve()), request=str(rq.resolve()), robot=robot)


def _scene(p: Path, set_name: str | None, name: str | None = None) -> ProblemRef:
    if not p.is_file():
        raise BenchError(f"scene file not found: {p}")
    s = token(set_name or p.resolve().parent.name)
    return ProblemRef(name=f"{s}/{token(name or p.stem)}", problem_set=s, kind="scene", scene=str(p.resolve()))


def expand_path(spec: str | Path, *, robot: str = "panda", set_name: str | None = None,
                limit: int = 0, name: str | None = None) -> list[ProblemRef]:
    """Problems of one CLI argument (file, ``scene:request`` pair, or folder); see the module doc.
    ``limit`` keeps the first N problems of each set (0: all)."""
    text = str(spec)
    p = Path(text)
    if not p.exists() and ":" in text:
        a, _, b = text.rpartition(":")
        return [_moveit(Path(a), Path(b), set_name, robot, name)]
    if p.is_file():
        return [_scene(p, set_name, name)]
    if not p.is_dir():
        raise BenchError(f"problem {text!r}: no such file or folder (a MoveIt pair is written scene.yaml:request.yaml)")
    pairs = mbm_pairs(p)
    if pairs:
        pairs = pairs[:limit] if limit else pairs
        return [_moveit(sc, rq, set_name or p.resolve().name, robot) for sc, rq in pairs]
    sets = [d for d in sorted(p.iterdir()) if d.is_dir() and mbm_pairs(d)]
    if sets:
        out: list[ProblemRef] = []
        for d in sets:
            ps = mbm_pairs(d)
            ps = ps[:limit] if limit else ps
            out.extend(_moveit(sc, rq, d.name, robot) for sc, rq in ps)
        return out
    scenes = sorted(p.glob("*.yaml")) + sorted(p.glob("*.yml"))
    if not scenes:
        raise BenchError(f"folder {p} holds no scene files, no sceneNNNN/requestNNNN pairs and no such sets")
    scenes = scenes[:limit] if limit else scenes
    return [_scene(s, set_name or p.resolve().name) for s in scenes]


def expand_problems(specs: Sequence[str | Path], *, robot: str = "panda", moveit_pairs: bool = False,
                    limit: int = 0) -> list[ProblemRef]:
    """All problems of the CLI's PROBLEMS arguments. With ``moveit_pairs`` the arguments are
    taken two at a time as (scene, request) files."""
    out: list[ProblemRef] = []
    if moveit_pairs:
        if len(specs) % 2:
            raise BenchError(f"--moveit-pairs takes scene/request files two at a time; got {len(specs)} files")
        for a, b in zip(specs[::2], specs[1::2], strict=True):
            out.append(_moveit(Path(a), Path(b), None, robot))
    else:
        for s in specs:
            out.extend(expand_path(s, robot=robot, limit=limit))
    return dedupe(out)


def dedupe(problems: Iterable[ProblemRef]) -> list[ProblemRef]:
    """Drop repeats of the same files; refuse two different problems with one experiment name."""
    by_name: dict[str, ProblemRef] = {}
    for p in problems:
        old = by_name.get(p.name)
        if old is None:
            by_name[p.name] = p
        elif old.files != p.files:
            raise BenchError(
                f"two problems have the experiment name {p.name!r}: {' + '.join(old.files)} and "
                f"{' + '.join(p.files)}; give one a different set name (suite key 'set')"
            )
    return list(by_name.values())
