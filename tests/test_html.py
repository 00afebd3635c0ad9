"""The self-contained HTML viewer (manipplan.viz.html): content, self-containment, and that its
3D view really renders in headless Chromium (software WebGL, no GPU)."""

from __future__ import annotations

import base64
import json
import os
import re
import shutil
import subprocess
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]
SCENE = REPO / "scenes" / "panda_table.yaml"
BACKGROUND = (0xF3, 0xF4, 0xF6)  # viewer.js clear colour
CHROMIUM_NAMES = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")
CHROMIUM_FLAGS = [
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
    # software WebGL: SwiftShader through ANGLE (Chromium no longer falls back to it silently)
    "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
    "--hide-scrollbars", "--window-size=1200,900", "--virtual-time-budget=5000",
]


@pytest.fixture(scope="module")
def planned():
    from manipplan.api import plan
    from manipplan.report import build_report

    out = plan(SCENE)
    assert out.ok, out.message
    return out, build_report(out, source=str(SCENE))


@pytest.fixture(scope="module")
def page(planned, tmp_path_factory) -> Path:
    from manipplan.viz.html import write_html

    out, rep = planned
    d = tmp_path_factory.mktemp("html")
    path = write_html(out, rep, d / "viewer.html")
    assert path == d / "viewer.html"
    return path


class _Tags(HTMLParser):
    def __init__(self) -> None:
        super().__init__()
        self.tags: list[tuple[str, dict[str, str | None]]] = []
        self.scripts: list[str] = []
        self._in: str | None = None

    def handle_starttag(self, tag, attrs):
        self.tags.append((tag, dict(attrs)))
        self._in = tag if tag == "script" else None

    def handle_data(self, data):
        if self._in == "script":
            self.scripts.append(data)

    def handle_endtag(self, tag):
        self._in = None


def _parse(text: str) -> _Tags:
    p = _Tags()
    p.feed(text)
    return p


def _data(text: str) -> dict:
    m = re.search(r'<script type="application/json" id="mp-data">(.*?)</script>', text, re.S)
    assert m, "no embedded scene data"
    return json.loads(m.group(1))


# ------------------------------------------------------------------------------------ content


def test_self_contained(page):
    text = page.read_text(encoding="utf-8")
    tags = _parse(text).tags
    for tag, attrs in tags:
        for key in ("src", "href", "data", "srcset", "poster"):
            v = (attrs.get(key) or "").strip().lower()
            assert not v.startswith(("http://", "https://", "//")), f"<{tag} {key}={v!r}> loads from the network"
        if tag == "script":
            assert "src" not in attrs, f"external script {attrs}"
        if tag == "link":
            assert (attrs.get("rel") or "") != "stylesheet", f"external stylesheet {attrs}"
    assert "@import" not in text and "url(http" not in text
    scripts = [a for t, a in tags if t == "script"]
    assert len(scripts) == 3  # data, three.js, viewer
    assert "THREE" in text and "REVISION" in text  # three.js is inlined
    assert page.stat().st_size < 5_000_000
    # no temp files left behind by the atomic write
    assert [p.name for p in page.parent.iterdir()] == [page.name]


def test_scene_data_and_plots(planned, page):
    out, rep = planned
    text = page.read_text(encoding="utf-8")
    D = _data(text)
    robot = out.problem.robot
    n_robot = len(robot.collision_model.geometryObjects)
    groups = [g["group"] for g in D["geoms"]]
    assert groups.count("robot") == n_robot
    assert sorted(g["name"] for g in D["geoms"] if g["group"] == "obstacle") == sorted(
        o.name for o in out.problem.scene.obstacles)
    assert D["duration"] == pytest.approx(out.trajectory.duration)
    frames = np.frombuffer(base64.b64decode(D["frames"]), dtype="<f4")
    assert frames.size == D["nframes"] * D["nslots"] * 7 and D["nframes"] >= 30
    # last frame: every robot geometry where Pinocchio puts it at the end of the trajectory
    import pinocchio as pin

    q_end = out.trajectory.sample(out.trajectory.duration)[0]
    data = robot.model.createData()
    gdata = pin.GeometryData(robot.collision_model)
    pin.forwardKinematics(robot.model, data, robot.to_pin(q_end))
    pin.updateGeometryPlacements(robot.model, data, robot.collision_model, gdata)
    last = frames.reshape(D["nframes"], D["nslots"], 7)[-1]
    for g in D["geoms"]:
        if g["group"] == "robot":
            gi = [o.name for o in robot.collision_model.geometryObjects].index(g["name"])
            assert np.allclose(last[g["slot"], :3], gdata.oMg[gi].translation, atol=1e-5)
    # the closest pair is highlighted
    assert D["between"] == rep["clearance"]["between"]
    # plots: clearance, manipulability, sigma_min, then position/velocity/acceleration per joint,
    # and torque per joint (the Panda has effort limits: torque is checked by default)
    assert text.count('<svg class="plot"') == 3 + 4 * robot.dof
    assert all(f"{name} torque" in text for name in robot.joint_names)
    for name in robot.joint_names:
        for q in ("position", "velocity", "acceleration"):
            assert f"{name} {q}" in text
    assert text.count('class="cur"') == text.count('<svg class="plot"')  # every plot has a time cursor
    # summary table from the report
    assert "TOPP-RA" in text and rep["algorithm"]["planner"] in text
    assert f"{1000 * rep['clearance']['min_m']:.1f} mm" in text


def test_text_is_escaped(planned):
    from manipplan.viz.html import build_html

    out, rep = planned
    bad = "</script><script>alert(1)</script><b>x</b> & 'q'"
    rep2 = json.loads(json.dumps(rep))
    rep2["result"]["message"] = bad
    rep2["warnings"] = [bad]
    rep2["clearance"]["between"] = [bad, "divider"]
    text = build_html(out, rep2)
    assert "alert(1)</script>" not in text
    assert len(re.findall(r"<script\b", text)) == 3
    assert _data(text)["between"][0] == bad  # the JSON still carries the exact string


def test_decimate_keeps_budget_and_shape():
    import trimesh

    from manipplan.viz.html import decimate

    m = trimesh.creation.icosphere(subdivisions=5, radius=0.3)  # 20480 triangles
    V, F = decimate(m.vertices, m.faces, 2000)
    assert 100 < len(F) <= 2000
    assert F.min() >= 0 and F.max() < len(V) and len(np.unique(F)) == len(V)
    r = np.linalg.norm(V, axis=1)
    assert np.all(r > 0.25) and np.all(r < 0.301)
    V2, F2 = decimate(m.vertices, m.faces, 10**6)  # under budget: untouched
    assert len(F2) == len(m.faces)


def test_write_html_without_trajectory(planned, tmp_path):
    """A failed outcome still gives a page: the start configuration and the report."""
    import dataclasses

    from manipplan.viz.html import write_html

    out, rep = planned
    failed = dataclasses.replace(out, trajectory=None)
    p = write_html(failed, rep, tmp_path / "f.html")
    D = _data(p.read_text(encoding="utf-8"))
    assert D["nframes"] == 1 and D["duration"] == 0.0
    assert "nothing to plot" in p.read_text(encoding="utf-8")
    umask = os.umask(0)
    os.umask(umask)
    assert p.stat().st_mode & 0o777 == 0o666 & ~umask  # not mkstemp's 0600


# ------------------------------------------------------------------------------- rendering


def _chromium() -> str:
    for n in CHROMIUM_NAMES:
        exe = shutil.which(n)
        if exe:
            return exe
    pytest.skip("no Chromium binary on PATH (apt-get install chromium); cannot check that the 3D view renders")


def _run_chromium(exe: str, tmp: Path, *args: str) -> subprocess.CompletedProcess:
    profile = tmp / "profile"
    profile.mkdir(exist_ok=True)
    cmd = [exe, *CHROMIUM_FLAGS, f"--user-data-dir={profile}", *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=90)


@pytest.fixture(scope="module")
def rendered(page, planned, tmp_path_factory):
    """Open the page at the time of the minimum clearance (paused there), dump the DOM and take
    a screenshot. Returns (html attributes set by viewer.js, screenshot path)."""
    exe = _chromium()
    _out, rep = planned
    tmp = tmp_path_factory.mktemp("chromium")
    url = page.as_uri() + f"#t={rep['clearance']['at_time_s']:.4f}"
    dom = _run_chromium(exe, tmp, "--dump-dom", url)
    m = re.search(r"<html([^>]*)>", dom.stdout)
    assert m, f"chromium printed no DOM (exit {dom.returncode}): {dom.stderr[-2000:]}"
    attrs = dict(re.findall(r'(data-mp-[a-z-]+)="([^"]*)"', m.group(1)))
    shot = tmp / "viewer.png"
    res = _run_chromium(exe, tmp, f"--screenshot={shot}", url)
    assert shot.is_file(), f"no screenshot (exit {res.returncode}): {res.stderr[-2000:]}"
    return attrs, shot


def test_3d_view_renders(rendered, page):
    attrs, _ = rendered
    assert attrs.get("data-mp-state") == "rendered", f"viewer state {attrs}"
    n = sum(1 for g in _data(page.read_text(encoding="utf-8"))["geoms"])
    assert int(attrs["data-mp-meshes"]) == n
    # the first frame read back from WebGL is not just the background
    assert float(attrs["data-mp-fg"]) > 0.05, attrs


def test_screenshot_shows_robot_and_obstacles(rendered):
    Image = pytest.importorskip("PIL.Image", reason="Pillow is needed to read the screenshot")
    attrs, shot = rendered
    x, y, w, h = (int(v) for v in attrs["data-mp-canvas"].split(","))
    img = np.asarray(Image.open(shot).convert("RGB")).astype(int)
    assert w > 300 and h > 300 and y + h <= img.shape[0] and x + w <= img.shape[1]
    c = img[y : y + h, x : x + w]
    r, g, b = c[..., 0], c[..., 1], c[..., 2]
    fg = (np.abs(c - np.array(BACKGROUND)).sum(axis=-1) > 24).mean()
    robot = ((r > b + 50) & (g > b + 25) & (r > 150)).mean()  # the orange links (not the red highlight)
    obstacles = ((b > r + 25) & (b > 120)).mean()  # the slate-blue boxes
    assert fg > 0.05, f"canvas is (almost) blank: {fg:.3f} of pixels differ from the background"
    assert robot > 0.005, f"no robot in the view ({robot:.4f} of pixels orange)"
    assert obstacles > 0.02, f"no obstacles in the view ({obstacles:.4f} of pixels blue)"
    assert c.reshape(-1, 3).std(axis=0).mean() > 10  # shading, not a flat fill
