"""MotionBenchMaker-style problem folders: ``sceneNNNN.yaml`` + ``requestNNNN.yaml`` pairs.

Pure pathlib (no heavy imports), shared by the loaders, the benchmark runner and the scripts.
"""

from __future__ import annotations

from pathlib import Path


def mbm_pairs(directory: str | Path) -> list[tuple[Path, Path]]:
    """(scene, request) file pairs of one problem set folder, sorted by request name."""
    d = Path(directory)
    out = []
    for req in sorted(d.glob("request*.yaml")):
        sc = d / req.name.replace("request", "scene", 1)
        if sc.is_file():
            out.append((sc, req))
    return out
