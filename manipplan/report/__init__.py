"""The planning report: one plain dict (:func:`build_report`, all the computation) rendered as
terminal tables (:func:`render_terminal`, formatting only) or written as JSON
(:func:`to_json_document`, :func:`write_json`) and CSV (:func:`write_csv`).

The fields follow the "Output" section of the planning seed notes: the problem, the algorithm
and why it suits, C-space dimension, the result, collision checking, simplification, time
parameterization against the trapezoidal baseline, singularity analysis and clearance.
JSON schema: docs/json-schema.md.

* :mod:`manipplan.report.build`: the report dict and the JSON document (reads the Outcome);
* :mod:`manipplan.report.terminal`: text from the dict (reads nothing else);
* :mod:`manipplan.report.files`: the --json / --csv writers.
"""

from manipplan.fileio import atomic_write
from manipplan.report.build import REFERENCES, SCHEMA_VERSION, build_report, to_json_document
from manipplan.report.files import write_csv, write_json
from manipplan.report.terminal import render_task, render_terminal

__all__ = [
    "REFERENCES",
    "SCHEMA_VERSION",
    "atomic_write",
    "build_report",
    "render_task",
    "render_terminal",
    "to_json_document",
    "write_csv",
    "write_json",
]
