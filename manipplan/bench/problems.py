"""Deprecated module path: :mod:`manipplan.bench.problem_sets` (the problem sets a batch plans on)
is the module now; every name is still importable from here, with a warning."""

from .._moved import moved

__getattr__, __dir__, __all__ = moved(__name__, "manipplan.bench.problem_sets")
