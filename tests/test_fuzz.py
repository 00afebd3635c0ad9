"""Property-based fuzzing of the input readers (small, derandomized budgets for CI).

Documents derived from valid scenes, MoveIt pairs, robot configs and bench suites by random
mutations either load or raise :class:`manipplan.errors.ManipplanError` — never a KeyError,
TypeError, ValueError, AttributeError or pydantic error. The strategies and targets live in
``scripts/fuzz_inputs.py``; ``python scripts/fuzz_inputs.py --examples 10000`` is the long run.
"""

from __future__ import annotations

import importlib.util
import os
import sys
import tempfile
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
# hypothesis' caches (unicode tables, constants) go to the temp folder, not the working tree
os.environ.setdefault("HYPOTHESIS_STORAGE_DIRECTORY", str(Path(tempfile.gettempdir()) / "manipplan-hypothesis"))


def _load_fuzz_module():
    spec = importlib.util.spec_from_file_location("fuzz_inputs", REPO / "scripts" / "fuzz_inputs.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules["fuzz_inputs"] = mod
    spec.loader.exec_module(mod)
    return mod


F = _load_fuzz_module()

# examples per target: a few seconds each on the shared CI cores
BUDGET = {"scene": 150, "scene_text": 100, "moveit": 120, "robot": 60, "suite": 60}


@pytest.fixture(scope="module")
def ctx(tmp_path_factory: pytest.TempPathFactory):
    import logging

    logging.getLogger("manipplan").setLevel(logging.ERROR)
    return F.Context(tmp_path_factory.mktemp("fuzz"))


@pytest.mark.parametrize("target", list(BUDGET))
def test_bad_input_raises_only_manipplan_errors(target: str, ctx) -> None:
    rec = F.Recorder()
    F.run_target(target, BUDGET[target], ctx, rec)  # derandomized, deadline=None, no database
    assert rec.examples[target] == BUDGET[target]
    escapes = "\n".join(f"{e.kind} at {e.where} x{e.count}: {e.message}\n  example: {e.example}"
                        for e in rec.escapes.values())
    assert not rec.escapes, f"exceptions escaped as non-ManipplanError:\n{escapes}"
    # the mutations are not all rejections: some documents still load (and build problems)
    assert rec.rejected[target] < rec.examples[target]


def test_mutations_do_not_touch_shared_values() -> None:
    """Drawn values are deep-copied before they are mutated (mutating the shared pool of nasty
    values would make the strategies depend on earlier examples: flaky)."""
    before = repr(F.NASTY)
    rec, ctx = F.Recorder(), F.Context(Path(tempfile.mkdtemp()), build_problems=False)
    F.run_target("scene", 30, ctx, rec)
    assert repr(F.NASTY) == before
