"""Deprecated module path: :mod:`manipplan.resolve` (resolving a scene file or MoveIt pair against
its robot) is the module now; every name is still importable from here, with a warning."""

from ._moved import moved

__getattr__, __dir__, __all__ = moved(__name__, "manipplan.resolve")
