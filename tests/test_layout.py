"""Moved modules: the old import paths still work, warn, and give the very same objects."""

from __future__ import annotations

import importlib
import sys
import warnings

import pytest


@pytest.mark.parametrize("old,new,names", [
    ("manipplan.problems", "manipplan.resolve", ["problem_from_moveit", "problem_from_spec", "robot_for_spec",
                                                  "check_planner_params", "mbm_pairs"]),
    ("manipplan.bench.problems", "manipplan.bench.problem_sets", ["ProblemRef", "expand_path", "expand_problems",
                                                                  "dedupe", "token"]),
])
def test_old_module_path_warns_and_reexports(old, new, names):
    sys.modules.pop(old, None)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        mod = importlib.import_module(old)
    assert any(issubclass(w.category, DeprecationWarning) and new in str(w.message) for w in caught)
    target = importlib.import_module(new)
    for name in names:
        assert getattr(mod, name) is getattr(target, name)
    with pytest.raises(AttributeError):
        mod.no_such_name  # noqa: B018
    star: dict = {}
    exec(f"from {old} import *", star)  # noqa: S102 - the star import of the old path, as user code does it
    assert all(star[name] is getattr(target, name) for name in names if not name.startswith("_"))
