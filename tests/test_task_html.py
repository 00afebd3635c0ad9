"""The HTML viewer of a task: the carried object's animated pose follows the hand, placed and
static objects stay put, every stage boundary is an event on the timeline."""

from __future__ import annotations

import base64
import json
import re
from pathlib import Path

import numpy as np
import pytest

from manipplan.task import plan_task
from manipplan.task.report import task_report
from manipplan.viz.task_html import build_task_html

ROOT = Path(__file__).resolve().parents[1]


def _data(text: str) -> dict:
    m = re.search(r'<script type="application/json" id="mp-data">(.*?)</script>', text, re.S)
    assert m, "no embedded scene data"
    return json.loads(m.group(1))


@pytest.fixture(scope="module")
def page():
    res = plan_task(ROOT / "scenes" / "tasks" / "ur5_pick_place.yaml")
    assert res.ok, res.message
    return res, build_task_html(res, task_report(res), fps=20)


def test_stage_boundaries_are_events(page):
    res, text = page
    D = _data(text)
    assert [e["t"] for e in D["events"]] == pytest.approx([s.t_start for s in res.stages])
    assert all(f"{s.index} {s.name}" in e["label"] for s, e in zip(res.stages, D["events"], strict=True))
    assert D["duration"] == pytest.approx(res.duration)
    assert "Stages" in text and "release" in text


def test_carried_object_moves_with_the_hand(page):
    res, text = page
    D = _data(text)
    X = np.frombuffer(base64.b64decode(D["frames"]), dtype="<f4").reshape(D["nframes"], D["nslots"], 7)
    box = next(g for g in D["geoms"] if g["name"] == "box")
    assert box["slot"] >= 0 and not any(g["name"] == "box" and g["group"] == "obstacle" for g in D["geoms"])
    ts = np.linspace(0.0, res.duration, D["nframes"])
    want = res.object_poses(ts)["box"][:, :3, 3]
    got = X[:, box["slot"], :3]
    assert np.abs(got - want).max() < 1e-4  # float32
    pick = next(s for s in res.stages if s.kind == "attach")
    drop = next(s for s in res.stages if s.kind == "detach")
    before, during, after = ts < pick.t_start, (ts > pick.t_end + 0.3) & (ts < drop.t_start), ts > drop.t_end
    assert np.ptp(got[before], axis=0).max() < 1e-6  # on the table until picked
    assert np.ptp(got[during], axis=0).max() > 0.1  # carried
    assert np.ptp(got[after], axis=0).max() < 1e-6  # stays where it was left
    # the suction cup (attached in the scene from the start) is animated with its link
    assert any(g["name"] == "suction_cup" and g["slot"] >= 0 for g in D["geoms"])
    # static obstacles are not animated
    assert all(g["slot"] == -1 for g in D["geoms"] if g["name"] in ("table", "wall"))


def test_task_page_renders_in_chromium(page, tmp_path):
    """The viewer script runs on the task page: the 3D view renders every geometry entry."""
    import shutil
    import subprocess

    exe = next((shutil.which(n) for n in ("chromium", "chromium-browser", "google-chrome") if shutil.which(n)), None)
    if exe is None:
        pytest.skip("no Chromium binary on PATH; cannot check that the 3D view renders")
    _res, text = page
    f = tmp_path / "task.html"
    f.write_text(text, encoding="utf-8")
    flags = ["--headless", "--no-sandbox", "--disable-gpu", "--no-first-run", "--use-angle=swiftshader",
             "--enable-unsafe-swiftshader", "--window-size=1200,900", "--virtual-time-budget=5000",
             f"--user-data-dir={tmp_path / 'profile'}"]
    dom = subprocess.run([exe, *flags, "--dump-dom", f.as_uri() + "#t=3.0"], capture_output=True, text=True,
                         timeout=90)
    m = re.search(r"<html([^>]*)>", dom.stdout)
    assert m, f"chromium printed no DOM (exit {dom.returncode}): {dom.stderr[-2000:]}"
    attrs = dict(re.findall(r'(data-mp-[a-z-]+)="([^"]*)"', m.group(1)))
    assert attrs.get("data-mp-state") == "rendered", attrs
    assert int(attrs["data-mp-meshes"]) == len(_data(text)["geoms"])
    assert float(attrs["data-mp-fg"]) > 0.05, attrs
