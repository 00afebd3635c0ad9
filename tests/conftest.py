from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]


def _find_mbm() -> Path | None:
    for p in (REPO.parent / "shared" / "mbm", REPO / "shared" / "mbm"):
        if (p / "panda").is_dir():
            return p
    return None


MBM = _find_mbm()


@pytest.fixture(scope="session")
def panda():
    from manipplan.robot import Robot

    return Robot.load("panda")


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)


@pytest.fixture(scope="session")
def mbm_dir() -> Path:
    if MBM is None:
        pytest.skip("MotionBenchMaker problems (../shared/mbm) not present")
    return MBM
