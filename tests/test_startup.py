"""Start-up helpers: the on-disk cache of derived data, and toppra imported without matplotlib."""

from __future__ import annotations

import subprocess
import sys

import numpy as np

from manipplan import _cache


def test_cache_roundtrip_and_off(tmp_path, monkeypatch):
    monkeypatch.setenv("MANIPPLAN_CACHE_DIR", str(tmp_path))
    k = _cache.key("balls", b"digest", (1.0, 1.0, 1.0))
    assert k != _cache.key("balls", b"digest", (1.0, 1.0, 2.0))
    assert _cache.load_arrays("balls", k) is None
    _cache.save_arrays("balls", k, C=np.eye(3), R=np.ones(3))
    got = _cache.load_arrays("balls", k)
    assert got is not None and np.array_equal(got["C"], np.eye(3)) and np.array_equal(got["R"], np.ones(3))
    (tmp_path / "balls" / f"{k}.npz").write_bytes(b"not an npz")  # corrupt: ignored, recomputed
    assert _cache.load_arrays("balls", k) is None
    monkeypatch.setenv("MANIPPLAN_CACHE_DIR", "off")
    assert _cache.cache_dir() is None and _cache.load_arrays("balls", k) is None
    _cache.save_arrays("balls", k, C=np.eye(3))  # no-op


def test_cached_balls_are_the_computed_ones(tmp_path, monkeypatch, panda):
    from manipplan.collision import broadphase as fast
    from manipplan.collision.broadphase import FastCoalChecker
    from manipplan.scene.model import Scene

    monkeypatch.setenv("MANIPPLAN_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(fast, "_BALL_CACHE", {})
    a = FastCoalChecker(panda, Scene()).model
    assert any((tmp_path / "balls").iterdir())
    monkeypatch.setattr(fast, "_BALL_CACHE", {})  # a new process: from disk
    b = FastCoalChecker(panda, Scene()).model
    assert np.array_equal(a.b_local, b.b_local) and np.array_equal(a.b_r, b.b_r)


def test_toppra_without_matplotlib():
    code = ("import sys; from manipplan._lazy import import_toppra; t = import_toppra(); "
            "assert 'matplotlib' not in sys.modules and 'matplotlib.pyplot' not in sys.modules; "
            "import toppra.algorithm.algorithm as a; import matplotlib.pyplot as plt; "
            "assert a.plt.plot is plt.plot; print('ok')")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and out.stdout.strip() == "ok", out.stderr
