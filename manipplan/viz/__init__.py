"""Visualisation of planning results (e.g. :mod:`manipplan.viz.html`, a self-contained HTML viewer).

Submodules load their heavy dependencies on first use; importing this package costs nothing.
"""
