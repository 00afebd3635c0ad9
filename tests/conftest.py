from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]


def _find_mbm() -> Path | None:
    env = os.environ.get("MANIPPLAN_MBM")  # e.g. a worktree outside the main checkout's folder
    for p in ([Path(env)] if env else []) + [REPO.parent / "shared" / "mbm", REPO / "shared" / "mbm",
                                             REPO.parent.parent / "shared" / "mbm"]:
        if (p / "panda").is_dir():
            return p
    return None


MBM = _find_mbm()

# The compiled exact checker (manipplan.collision.native): built at the first checker if missing
# (instead of in the background), so every test in the run takes the same path; where it cannot
# be built, every test runs the numba + Python fallback and tests/test_native.py says why.
os.environ.setdefault("MANIPPLAN_NATIVE", "build")


@pytest.fixture(scope="session")
def panda():
    from manipplan.robot import Robot

    return Robot.load("panda")


@pytest.fixture(scope="module")
def lib():
    """The compiled checker's library (built now if it is missing); skips the test if it cannot be
    had (tests/test_native.py's build tests say why)."""
    from manipplan.collision import native

    got = native.library()
    if got is None and native.status().reason.startswith("not built"):
        try:
            native.build()
        except native.NativeUnavailable as exc:
            pytest.skip(f"the compiled checker cannot be built here: {exc}")
        native._STATE.clear()
        got = native.library()
    if got is None:
        pytest.skip(f"the compiled checker is unavailable: {native.status().reason}")
    return got


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)


@pytest.fixture(scope="session")
def mbm_dir() -> Path:
    if MBM is None:
        pytest.skip("MotionBenchMaker problems (../shared/mbm) not present")
    return MBM


@pytest.fixture(scope="session")
def mbm_ur5_problem(mbm_dir: Path):
    """``(set name, index) -> PlanningProblem`` of the MBM UR5 with its own URDF (1 s budget)."""
    from manipplan.resolve import mbm_pairs, problem_from_moveit
    from manipplan.robot import Robot
    from manipplan.scene import load_moveit

    urdf = mbm_dir / "ur5" / "robot" / "ur5.urdf"
    if not urdf.exists():
        pytest.skip("the MBM UR5 robot is not here")
    robot = Robot.load(str(urdf))

    def make(set_name: str, k: int = 0):  # noqa: ANN202
        sc, rq = mbm_pairs(mbm_dir / "ur5" / set_name)[k]
        return problem_from_moveit(load_moveit(sc, rq), robot, time_limit=1.0)

    return make


# OMPL's nanobind bindings report "leaked instances" at interpreter exit for OMPL objects kept in
# Python<->C++ reference cycles (a Python MotionValidator held by the SpaceInformation it
# references). They are harmless but would print after pytest's summary line; exit right after
# pytest is done instead of running the interpreter's finalizers.
_EXIT_STATUS = {"code": 0}


def pytest_sessionfinish(session, exitstatus):
    _EXIT_STATUS["code"] = int(exitstatus)


@pytest.hookimpl(trylast=True)
def pytest_unconfigure(config):
    import os
    import sys

    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(_EXIT_STATUS["code"])
