"""C-space pictures (manipplan.viz.cspace) and the ``manipplan cspace`` command."""

from __future__ import annotations

import math
import zlib
from pathlib import Path

import numpy as np
import pytest

from manipplan.cli import main
from manipplan.viz.cspace import (
    FREE_RGB,
    OBSTACLE_RGB,
    cspace_slice,
    render_png,
    write_png_rgb,
)

REPO = Path(__file__).resolve().parents[1]
POSTS = REPO / "scenes" / "planar_2r_posts.yaml"
BLOCKED = REPO / "scenes" / "planar_2r_blocked.yaml"
SHELF3 = REPO / "scenes" / "planar_3r_shelf.yaml"


def _read_png(path: Path) -> np.ndarray:
    """(h, w, 3) floats in [0, 1]."""
    try:
        from matplotlib import image
    except ImportError:  # pragma: no cover
        from PIL import Image

        return np.asarray(Image.open(path).convert("RGB"), dtype=float) / 255
    return np.asarray(image.imread(str(path)), dtype=float)[..., :3]


def _share(img: np.ndarray, rgb: tuple[float, float, float], tol: float = 0.03) -> float:
    return float((np.abs(img - np.array(rgb)).max(axis=2) < tol).mean())


@pytest.fixture(scope="module")
def posts():
    from manipplan.resolve import problem_from_spec
    from manipplan.scene import load_scene

    prob = problem_from_spec(load_scene(POSTS))
    return prob, cspace_slice(prob.robot, prob.scene, ["joint1", "joint2"], prob.q_start, cells_per_joint=96)


def test_slice_labels_each_obstacle(posts):
    prob, sl = posts
    assert sl.labels.shape == (96, 96) and sl.label_names == ["post", "wall", "pillar", "self"]
    assert set(sl.counts) == {"post", "wall", "pillar"}  # a 2R arm cannot hit itself
    assert 0.05 < sl.occupied_fraction < 0.4
    # labels agree with the exact checker: free cells valid, labelled cells touch that obstacle
    rng = np.random.default_rng(1)
    flat = sl.labels.reshape(-1)
    for k, name in enumerate(sl.label_names[:3]):
        for c in rng.choice(np.flatnonzero(flat == k), size=5, replace=False):
            q = sl.grid.to_full(sl.grid.centres(c))[0]
            assert name in {x for ct in prob.checker.contacts(q) for x in (ct.a, ct.b)}
    for c in rng.choice(np.flatnonzero(flat < 0), size=20, replace=False):
        assert prob.checker.is_valid(sl.grid.to_full(sl.grid.centres(c))[0])


def test_self_collision_label_planar_3r():
    from manipplan.resolve import problem_from_spec
    from manipplan.scene import load_scene

    prob = problem_from_spec(load_scene(SHELF3))
    sl = cspace_slice(prob.robot, prob.scene, ["joint2", "joint3"], prob.q_start, cells_per_joint=64)
    assert "self" in sl.counts  # link3 folds onto link1
    with pytest.raises(Exception, match="2 joints"):
        cspace_slice(prob.robot, prob.scene, ["joint1"], prob.q_start)


def test_cli_writes_png_with_free_and_occupied_regions(tmp_path, capsys):
    out = tmp_path / "c.png"
    assert main(["cspace", str(POSTS), "--png", str(out), "--resolution", "96"]) == 0
    text = capsys.readouterr().out
    assert "wrote" in text and "GridAstar" in text and "cells expanded" in text
    assert out.stat().st_size > 10_000
    img = _read_png(out)
    assert img.shape[0] > 400 and img.shape[1] > 600
    assert _share(img, FREE_RGB) > 0.1  # free space (light)
    for rgb in OBSTACLE_RGB[:3]:  # post, wall, pillar C-obstacles (dark)
        assert _share(img, rgb) > 0.001
    assert max(OBSTACLE_RGB[0]) < 0.6 and min(FREE_RGB) > 0.85


def test_raw_png_without_matplotlib(tmp_path, posts):
    prob, sl = posts
    out = tmp_path / "raw.png"
    assert main(["cspace", str(POSTS), "--png", str(out), "--resolution", "64", "--raw", "--planner", "none"]) == 0
    data = out.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and data[12:16] == b"IHDR"
    w, h = int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")
    assert (w, h) == (512, 512)  # 8 pixels per cell
    img = _read_png(out)
    # the raster is the grid: free and occupied shares match the occupancy (markers aside)
    occ = sum(_share(img, c) for c in OBSTACLE_RGB[:3])
    assert _share(img, FREE_RGB) > 0.5 and 0.05 < occ < 0.4
    # the same renderer with a path on it
    res_path = np.array([prob.q_start, prob.q_goals[0]])
    p2 = render_png(sl, tmp_path / "raw2.png", q_start=prob.q_start, q_goals=prob.q_goals, paths=[res_path],
                    engine="raw")
    assert _share(_read_png(p2), (1.0, 0.55, 0.0), 0.02) > 0.0005


def test_png_writer_roundtrip(tmp_path):
    rgb = (np.random.default_rng(0).random((7, 5, 3)) * 255).astype(np.uint8)
    p = write_png_rgb(tmp_path / "x.png", rgb)
    raw = p.read_bytes()
    assert zlib.crc32(raw[12:29]) & 0xFFFFFFFF == int.from_bytes(raw[29:33], "big")  # IHDR CRC
    np.testing.assert_allclose(_read_png(p) * 255, rgb, atol=0.51)


def test_cli_no_path_exit_1_and_picture_still_written(tmp_path, capsys):
    out = tmp_path / "b.png"
    assert main(["cspace", str(BLOCKED), "--png", str(out), "--resolution", "64", "--no-workspace"]) == 1
    assert "no path in the C-space grid" in capsys.readouterr().err
    img = _read_png(out)
    assert _share(img, FREE_RGB) > 0.05 and _share(img, OBSTACLE_RGB[0]) > 0.01


def test_cli_bad_input_exit_2(tmp_path, capsys):
    out = str(tmp_path / "x.png")
    assert main(["cspace", str(POSTS), "--png", out, "--joints", "joint1,joint7"]) == 2
    assert "did you mean" in capsys.readouterr().err
    assert main(["cspace", str(POSTS), "--png", out, "--joints", "joint1"]) == 2
    assert main(["cspace", str(SHELF3), "--png", out]) == 2  # 3 joints: which two?
    assert "--joints" in capsys.readouterr().err
    assert main(["cspace", str(POSTS), "--png", out, "--resolution", "2"]) == 2
    assert main(["cspace", str(POSTS), "--png", out, "--planner", "RRTConect"]) == 2
    assert main(["cspace", str(tmp_path / "missing.yaml"), "--png", out]) == 2
    assert not Path(out).exists()


def test_any_planner_path_is_projected(tmp_path, capsys):
    """A 3R problem planned with RRTConnect, drawn on two of its joints."""
    out = tmp_path / "p.png"
    code = main(["cspace", str(SHELF3), "--joints", "joint1,joint2", "--png", str(out), "--resolution", "64",
                 "--planner", "RRTConnect"])
    text = capsys.readouterr().out
    assert code == 0, text
    assert "RRTConnect" in text and "projected" in text  # the path moves joint3 too
    assert _share(_read_png(out), (1.0, 0.55, 0.0), 0.05) > 0.0005  # the path is drawn


def test_wrapping_path_is_split_at_the_seam(posts):
    from manipplan.viz.cspace import _polylines

    _, sl = posts
    p = np.array([[3.0, 0.0], [-3.0, 0.1]])
    lines = _polylines(sl, p)
    assert len(lines) == 2
    assert lines[0][-1][0] == pytest.approx(3.0 + (2 * math.pi - 6.0))  # runs out past +pi
    assert lines[1][0][0] == pytest.approx(-3.0 - (2 * math.pi - 6.0))
