"""The ``--json`` and ``--csv`` writers (whole files or nothing)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from manipplan.fileio import atomic_write
from manipplan.pipeline import Outcome
from manipplan.report.build import to_json_document


def write_json(out: Outcome, report: dict[str, Any], path: str | Path, *, rate_hz: float = 100.0) -> Path:
    return atomic_write(path, json.dumps(to_json_document(out, report, rate_hz=rate_hz), indent=1))


def write_csv(out: Outcome, path: str | Path, *, rate_hz: float = 100.0) -> Path:
    """CSV: ``t, q_<joint>..., qd_<joint>..., qdd_<joint>...`` at ``rate_hz``."""
    traj = out.trajectory
    names = traj.joint_names
    t, q, qd, qdd = traj.sample_uniform(rate_hz)
    header = ["t"] + [f"q_{n}" for n in names] + [f"qd_{n}" for n in names] + [f"qdd_{n}" for n in names]
    rows = np.column_stack([t, q, qd, qdd])
    lines = [",".join(header)] + [",".join(f"{v:.9g}" for v in r) for r in rows]
    return atomic_write(path, "\n".join(lines) + "\n")
