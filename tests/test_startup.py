"""Start-up helpers: the on-disk caches (derived data, numba kernels), toppra imported without
matplotlib or scipy.interpolate, numba's BLAS check without scipy.linalg's package."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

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
    from manipplan.collision import (
        _kernels,  # noqa: F401 - kernels decorated with the real cache folder
        sphere_cover,
    )
    from manipplan.collision.broadphase import FastCoalChecker
    from manipplan.scene.model import Scene

    monkeypatch.setenv("MANIPPLAN_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(sphere_cover, "_BALL_CACHE", {})
    a = FastCoalChecker(panda, Scene()).model
    assert any((tmp_path / "balls").iterdir())
    monkeypatch.setattr(sphere_cover, "_BALL_CACHE", {})  # a new process: from disk
    b = FastCoalChecker(panda, Scene()).model
    assert np.array_equal(a.b_local, b.b_local) and np.array_equal(a.b_r, b.b_r)


def test_toppra_without_matplotlib():
    code = ("import sys; from manipplan._lazy import import_toppra; t = import_toppra(); "
            "assert 'matplotlib' not in sys.modules and 'matplotlib.pyplot' not in sys.modules; "
            "import toppra.algorithm.algorithm as a; import matplotlib.pyplot as plt; "
            "assert a.plt.plot is plt.plot; print('ok')")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and out.stdout.strip() == "ok", out.stderr


def test_numba_kernels_cached_in_the_user_cache_folder(tmp_path):
    """Kernels are cached under the manipplan cache folder (not next to the sources, which a fresh
    install does not have), in a folder keyed by the sources' contents; NUMBA_CACHE_DIR wins."""
    code = ("import sys; from manipplan.collision import _kernels as k; "
            "print(k.flag_one._cache._cache_path); print(k._fk._cache._cache_path)")
    env = {k: v for k, v in __import__("os").environ.items() if k != "NUMBA_CACHE_DIR"}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                         env={**env, "MANIPPLAN_CACHE_DIR": str(tmp_path)})
    assert out.returncode == 0, out.stderr
    paths = out.stdout.split()
    assert len(paths) == 2 and paths[0] == paths[1]
    folder = paths[0]
    assert folder.startswith(str(tmp_path / "numba" / "collision__kernels-")), folder
    from manipplan import _numba

    src = str(Path(_numba.__file__).parent / "collision" / "_kernels.py")
    assert folder.endswith(_numba._digest(src))
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                         env={**env, "MANIPPLAN_CACHE_DIR": str(tmp_path), "NUMBA_CACHE_DIR": str(tmp_path / "nb")})
    assert out.returncode == 0 and out.stdout.split()[0].startswith(str(tmp_path / "nb")), out.stdout + out.stderr


def test_numba_cache_key_follows_the_sources(tmp_path, monkeypatch):
    from manipplan import _numba

    a = tmp_path / "a.py"
    a.write_text("x = 1\n")
    d1 = _numba._digest(str(a))
    a.write_text("x = 2\n")
    _numba._digest.cache_clear()
    assert _numba._digest(str(a)) != d1
    assert _numba.numba_cache_folder(str(a)) is None  # not a manipplan source: numba's defaults
    loc = _numba._locator_class()
    assert loc is not None and loc.from_function(test_numba_cache_key_follows_the_sources, __file__) is None


def test_toppra_without_scipy_interpolate_and_blas_preloaded():
    """import_toppra loads neither scipy.interpolate nor scipy.sparse (toppra's spline classes still
    work, importing scipy on first use); preload_cython_blas satisfies numba's BLAS check without
    scipy.linalg's package, which a later import still loads completely."""
    code = (
        "import sys; from manipplan._lazy import import_toppra, preload_cython_blas; t = import_toppra(); "
        "assert not {'scipy', 'scipy.interpolate', 'scipy.sparse'} & set(sys.modules), sorted(sys.modules); "

        "assert preload_cython_blas(); import numba.np.arraymath as am; assert am._HAVE_BLAS; "
        "assert 'scipy.linalg' not in sys.modules; "
        "p = t.SplineInterpolator([0.0, 1.0, 2.0], [[0.0], [1.0], [0.0]]); assert abs(p(0.5)[0] - 0.75) < 1e-12; "
        "import scipy.linalg, scipy.linalg.cython_blas, numpy as np; "
        "assert scipy.linalg.cython_blas is sys.modules['scipy.linalg.cython_blas']; "
        "assert np.allclose(scipy.linalg.solve(np.eye(2) * 2, np.ones(2)), 0.5); print('ok')"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and out.stdout.strip() == "ok", out.stderr


def test_broadphase_imports_numba_only_for_the_fallback():
    """With the compiled checker, building and querying the sphere broadphase imports neither its
    numba kernels nor numba; with ``MANIPPLAN_NATIVE=off`` the kernels load and give the same
    answers on the same states."""
    code = (
        "import sys, numpy as np; from manipplan.robot import Robot; from manipplan.scene.model import "
        "Obstacle, Pose, Scene, Shape; from manipplan.collision.broadphase import SphereBroadphaseChecker; "
        "r = Robot.load('panda'); s = Scene(obstacles=[Obstacle('box', Shape('box', size=(0.4, 0.4, 0.4)), "
        "Pose((0.5, 0.0, 0.4)))]); c = SphereBroadphaseChecker(r, s); "
        "Q = np.random.default_rng(3).uniform(r.lower, r.upper, (200, r.dof)); v = c.is_valid_batch(Q); "
        "seg = c.segment_valid(Q[0], Q[1], 0.05); "
        "print(c.native is not None, 'manipplan.collision._kernels' in sys.modules, 'numba' in sys.modules, "
        "int(v.sum()), 0 < v.sum() < len(v), seg)"
    )
    import os

    env = {k: v for k, v in os.environ.items() if k != "MANIPPLAN_NATIVE"}
    on = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300,
                        env={**env, "MANIPPLAN_NATIVE": "build"})
    off = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300,
                         env={**env, "MANIPPLAN_NATIVE": "off"})
    assert on.returncode == 0 and off.returncode == 0, on.stderr + off.stderr
    n_on, k_on, nb_on, free_on, mixed, seg_on = on.stdout.split()
    n_off, k_off, nb_off, free_off, _, seg_off = off.stdout.split()
    assert mixed == "True"  # the box makes some states collide, not all
    assert (n_off, k_off, nb_off) == ("False", "True", "True")
    assert (free_on, seg_on) == (free_off, seg_off)
    if n_on == "True":  # the compiled checker could be built here
        assert (k_on, nb_on) == ("False", "False"), on.stdout


def test_scipy_preloaded_only_before_a_numba_kernel_in_a_one_shot_process():
    """``one_shot_process`` (the ``manipplan`` command) preloads the BLAS module just before numba
    loads for a manipplan kernel, not before: a process the compiled checker serves imports no scipy."""
    code = (
        "import sys; from manipplan import _lazy; _lazy.one_shot_process(); "
        "assert 'scipy' not in sys.modules; from manipplan.collision import _kernels; "
        "assert 'scipy.linalg.cython_blas' in sys.modules and 'scipy.linalg' not in sys.modules; "
        "import numba.np.arraymath as am; assert am._HAVE_BLAS; print('ok')"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and out.stdout.strip() == "ok", out.stderr


def test_one_shot_process_pauses_the_cyclic_gc_then_resumes_it_frozen():
    """A one-shot command runs its start-up without cyclic GC passes; a timer (and a forked child
    at once) turns the collector back on with the start-up's objects frozen."""
    code = (
        "import gc, os, threading; from manipplan import _lazy; assert gc.isenabled(); "
        "_lazy.one_shot_process(); assert not gc.isenabled(); "
        "timers = [t for t in threading.enumerate() if isinstance(t, threading.Timer)]; "
        "assert any(t.function is _lazy._resume_gc and t.daemon for t in timers), timers; "
        "pid = os.fork()\n"
        "if pid == 0: os._exit(0 if gc.isenabled() and gc.get_freeze_count() > 0 else 3)\n"
        "assert os.waitpid(pid, 0)[1] == 0, 'forked child without gc'; assert not gc.isenabled(); "
        "_lazy._resume_gc(); assert gc.isenabled() and gc.get_freeze_count() > 1000; "
        "_lazy.one_shot_process(); assert gc.isenabled()  # once per process\n"
        "print('ok')"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and out.stdout.strip() == "ok", out.stderr


def test_toppra_without_scipy_keeps_its_scipy_users_working():
    """import_toppra loads no scipy at all; toppra's scipy names (its ECOS wrapper's
    ``scipy.sparse``, its spline classes) import the real modules when used."""
    code = (
        "import sys, numpy as np; from manipplan._lazy import import_toppra; t = import_toppra(); "
        "assert not any(m == 'scipy' or m.startswith('scipy.') for m in sys.modules), sorted(sys.modules); "
        "import toppra.solverwrapper.ecos_solverwrapper as ew; m = ew.scipy.sparse.csc_matrix(np.eye(3)); "
        "import scipy.sparse; assert isinstance(m, scipy.sparse.csc_matrix) and m.nnz == 3; "
        "import scipy; assert scipy.__version__ and sys.modules['scipy'] is scipy; "
        "p = t.SplineInterpolator([0.0, 1.0], [[0.0], [2.0]]); assert abs(p(0.25)[0] - 0.5) < 1e-12; print('ok')"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and out.stdout.strip() == "ok", out.stderr


def test_collision_model_from_the_disk_cache_answers_as_the_built_one(tmp_path, monkeypatch):
    """A robot's collision model is read back from the cache (saved at the first build, keyed by
    the URDF text, the mesh files and the library versions) and gives the same distances; a
    changed mesh file or a corrupt entry builds it again."""
    import shutil

    import pinocchio as pin

    from manipplan import robot_files as rf
    from manipplan.robot import Robot

    urdf = str(Robot.load("panda").urdf_path)
    monkeypatch.setenv("MANIPPLAN_CACHE_DIR", str(tmp_path))
    rf._load_model_cached.cache_clear()
    text = rf._resolved_urdf_text(urdf, ())
    key = rf._geometry_key(text)
    entry = tmp_path / "geometry" / f"{key}.bin"
    model = pin.buildModelFromUrdf(urdf)
    assert rf._cached_geometry(key, model) is None and not entry.exists()
    built = pin.buildGeomFromUrdfString(model, text, pin.COLLISION)
    rf._load_model_cached(urdf, ())  # builds and saves
    assert entry.is_file()
    cached = rf._cached_geometry(key, model)
    assert cached is not None and cached.ngeoms == built.ngeoms
    for a, b in zip(built.geometryObjects, cached.geometryObjects, strict=True):
        assert (a.name, a.parentJoint, a.meshPath, type(a.geometry)) == (b.name, b.parentJoint, b.meshPath, type(b.geometry))
        assert np.array_equal(a.placement.homogeneous, b.placement.homogeneous)
    for gm in (built, cached):
        gm.addAllCollisionPairs()
    data = model.createData()
    gds = [pin.GeometryData(built), pin.GeometryData(cached)]
    rng = np.random.default_rng(5)
    for _ in range(20):
        q = rng.uniform(model.lowerPositionLimit, model.upperPositionLimit)
        d = []
        for gm, gd in zip((built, cached), gds, strict=True):
            pin.computeDistances(model, data, gm, gd, q)
            d.append(np.array([res.min_distance for res in gd.distanceResults]))
        assert np.array_equal(d[0], d[1])
    # a changed mesh gives another key (a copy of the robot's files with one mesh edited)
    mesh = next(go.meshPath for go in built.geometryObjects if go.meshPath.endswith(".stl"))
    copy = tmp_path / "copy.stl"
    shutil.copy(mesh, copy)
    k2 = rf._geometry_key(text.replace(mesh, str(copy)))
    assert k2 != key
    with open(copy, "ab") as f:
        f.write(b"\0")
    assert rf._geometry_key(text.replace(mesh, str(copy))) != k2
    entry.write_bytes(b"not a geometry model")  # corrupt: ignored
    assert rf._cached_geometry(key, model) is None
    rf._load_model_cached.cache_clear()


def test_one_shot_process_runs_openblas_on_one_thread_unless_told_otherwise():
    import os

    code = ("import os, sys; from manipplan import _lazy; _lazy.one_shot_process(); "
            "assert 'numpy' not in sys.modules; print(os.environ.get('OPENBLAS_NUM_THREADS'))")
    env = {k: v for k, v in os.environ.items() if k != "OPENBLAS_NUM_THREADS"}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, env=env)
    assert out.returncode == 0 and out.stdout.strip() == "1", out.stderr
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60,
                         env={**env, "OPENBLAS_NUM_THREADS": "2"})
    assert out.returncode == 0 and out.stdout.strip() == "2", out.stderr


def test_one_shot_process_turns_pydantic_plugins_off_unless_told_otherwise():
    """The ``manipplan`` command's pydantic looks for no plugins (no scan of every installed
    distribution's entry points), unless the user set PYDANTIC_DISABLE_PLUGINS; a scene file is
    still validated (a bad key is an error naming it)."""
    import os

    code = ("import os; from manipplan import _lazy; _lazy.one_shot_process(); "
            "from pydantic.plugin import _loader; from manipplan.scene import parse_scene; "
            "print(os.environ.get('PYDANTIC_DISABLE_PLUGINS'), list(_loader.get_plugins()))\n"
            "try:\n    parse_scene({'robot': 'panda', 'start': 'home', 'goal': 'home', 'planr': {}})\n"
            "except Exception as e:\n    print(type(e).__name__, 'planr' in str(e))")
    env = {k: v for k, v in os.environ.items() if k != "PYDANTIC_DISABLE_PLUGINS"}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, env=env)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split("\n")[:2] == ["__all__ []", "SceneError True"], out.stdout
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60,
                         env={**env, "PYDANTIC_DISABLE_PLUGINS": "some_plugin"})
    assert out.returncode == 0 and out.stdout.startswith("some_plugin "), out.stderr


def test_mesh_scene_reads_its_meshes_from_the_cache_without_trimesh(tmp_path):
    """A scene with a mesh obstacle and an attached mesh: the second process finds the mesh arrays
    and the attached mesh's balls in the cache (keyed by content), imports no trimesh, and builds
    the same sphere model."""
    import os

    import trimesh

    trimesh.creation.icosphere(subdivisions=2, radius=0.08).export(tmp_path / "ball.stl")
    trimesh.creation.cylinder(radius=0.03, height=0.12).export(tmp_path / "cup.stl")
    (tmp_path / "s.yaml").write_text(
        "robot: panda\nstart: ready\ngoal: ready\n"
        "attached:\n  - {name: cup, link: panda_hand, type: mesh, path: cup.stl, pose: {position: [0, 0, 0.2]},"
        " touch_links: [panda_leftfinger, panda_rightfinger]}\n"
        "obstacles:\n  - {name: ball, type: mesh, path: ball.stl, pose: {position: [0.5, 0.3, 0.6]}}\n")
    out = tmp_path / "model"
    code = (
        "import sys, numpy as np; from manipplan.loader import load; "
        f"c = load({str(tmp_path / 's.yaml')!r}).problem.checker; m = c.model; "
        f"np.savez({str(out)!r} + sys.argv[1] + '.npz', b=m.b_local, r=m.b_r, o=m.oinv, p=m.oparam); "
        "print('trimesh' in sys.modules)"
    )
    env = {**os.environ, "MANIPPLAN_CACHE_DIR": str(tmp_path / "cache")}
    runs = [subprocess.run([sys.executable, "-c", code, str(i)], capture_output=True, text=True, timeout=300, env=env)
            for i in (1, 2)]
    assert all(r.returncode == 0 for r in runs), runs[0].stderr + runs[1].stderr
    assert [r.stdout.strip() for r in runs] == ["True", "False"]
    a, b = np.load(f"{out}1.npz"), np.load(f"{out}2.npz")
    assert all(np.array_equal(a[k], b[k]) for k in ("b", "r", "o", "p"))


def test_plan_command_with_the_compiled_checker_loads_no_numba_scipy_or_trimesh(tmp_path):
    """The start-up guard: a ``manipplan plan`` of the demo scene, with the compiled library there,
    imports neither numba, scipy, trimesh nor matplotlib, nor numpy.ma (which numpy 2's np.unique
    and np.median import on first use: manipplan._arrays stands in), a second run: the caches
    are warm."""
    import pytest

    from manipplan.collision import native

    if not native.status().available:
        pytest.skip(f"the compiled library is not available here: {native.status().reason}")
    if _cache.cache_dir() is None:
        pytest.skip("the cache is off (MANIPPLAN_CACHE_DIR=off): every run computes the robot's balls")
    scene = Path(__file__).resolve().parents[1] / "scenes" / "panda_table.yaml"
    code = (
        "import sys; from manipplan import _lazy; _lazy.one_shot_process(); from manipplan.cli import main; "
        f"rc = main(['plan', {str(scene)!r}, '--quiet', '--json', {str(tmp_path / 'o.json')!r}]); "
        "heavy = sorted({m.split('.')[0] for m in sys.modules} & {'numba', 'scipy', 'trimesh', 'matplotlib', 'llvmlite'}"
        " | ({'numpy.ma'} & set(sys.modules))); "
        "print(rc, heavy)"
    )
    for _ in range(2):
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0 and out.stdout.strip().splitlines()[-1] == "0 []", out.stdout + out.stderr
    import json

    rep = json.loads((tmp_path / "o.json").read_text())
    assert rep["status"] == "solved"
    assert rep.get("report", rep)["collision_checking"]["narrowphase"].startswith("compiled")
