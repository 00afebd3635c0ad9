"""The inline SVG plots of the HTML viewer (clearance, manipulability, joint position, velocity,
acceleration and torque against their limits), sharing the animation's time cursor."""

from __future__ import annotations

import math
from html import escape
from typing import Any

import numpy as np

MAX_PLOT_POINTS = 600  # samples per plotted curve


def _esc(x: Any) -> str:  # noqa: ANN401
    return escape(str(x), quote=True)


def nice_ticks(lo: float, hi: float, n: int = 4) -> list[float]:
    if not (math.isfinite(lo) and math.isfinite(hi)) or hi <= lo:
        return [lo] if math.isfinite(lo) else []
    raw = (hi - lo) / max(1, n)
    mag = 10 ** math.floor(math.log10(raw))
    step = next(m * mag for m in (1, 2, 2.5, 5, 10) if m * mag >= raw)
    start = math.ceil(lo / step - 1e-9) * step
    ticks: list[float] = []
    v = start
    while v <= hi + 1e-9 * step and len(ticks) < 20:
        ticks.append(0.0 if abs(v) < 1e-12 * step else v)
        v += step
    return ticks


def fmt_tick(v: float) -> str:
    if v == 0:
        return "0"
    a = abs(v)
    if a >= 1e4 or a < 1e-3:
        return f"{v:.0e}"
    return f"{v:.4g}"


class Plot:
    """One small line plot against time, as an SVG string."""

    W, H = 360, 150
    ML, MR, MT, MB = 48, 10, 20, 22

    def __init__(self, title: str, unit: str, duration: float) -> None:
        self.title, self.unit, self.T = title, unit, duration
        self.series: list[tuple[np.ndarray, np.ndarray, str, str]] = []
        self.hlines: list[tuple[float, str, str]] = []
        self.marks: list[tuple[float, float, str]] = []
        self.empty_note = ""

    def line(self, t: np.ndarray, y: np.ndarray, cls: str = "s0", label: str = "") -> None:
        self.series.append((np.asarray(t, float), np.asarray(y, float), cls, label))

    def hline(self, y: float, cls: str, label: str) -> None:
        if y is not None and math.isfinite(y):
            self.hlines.append((float(y), cls, label))

    def mark(self, t: float, y: float, label: str) -> None:
        if math.isfinite(t) and math.isfinite(y):
            self.marks.append((float(t), float(y), label))

    def svg(self) -> str:
        W, H, ML, MR, MT, MB = self.W, self.H, self.ML, self.MR, self.MT, self.MB
        T = self.T if self.T > 0 else 1.0
        ys = [y[np.isfinite(y)] for _, y, _, _ in self.series]
        vals = np.concatenate(ys + [np.array([h for h, _, _ in self.hlines])]) if ys or self.hlines else np.array([])
        vals = vals[np.isfinite(vals)]
        parts = [f'<svg class="plot" viewBox="0 0 {W} {H}" data-x0="{ML}" data-x1="{W - MR}" data-t1="{T:.9g}" '
                 f'role="img" aria-label="{_esc(self.title)}">',
                 f'<text class="ttl" x="{ML}" y="13">{_esc(self.title)}'
                 + (f' <tspan class="unit">[{_esc(self.unit)}]</tspan>' if self.unit else "") + "</text>"]
        if len(vals) == 0:
            parts.append(f'<text class="empty" x="{W / 2}" y="{H / 2}">{_esc(self.empty_note or "no data")}</text></svg>')
            return "".join(parts)
        lo, hi = float(vals.min()), float(vals.max())
        if hi - lo < 1e-12 * max(1.0, abs(hi)):
            lo, hi = lo - max(1.0, abs(lo)) * 0.1 - 1e-9, hi + max(1.0, abs(hi)) * 0.1 + 1e-9
        pad = 0.06 * (hi - lo)
        lo, hi = lo - pad, hi + pad
        x0, x1, y0, y1 = ML, W - MR, H - MB, MT  # y0 = bottom pixel

        def X(t: np.ndarray | float) -> Any:
            return x0 + (x1 - x0) * np.asarray(t) / T

        def Y(v: np.ndarray | float) -> Any:
            return y0 + (y1 - y0) * (np.asarray(v) - lo) / (hi - lo)

        parts.append(f'<rect class="frame" x="{x0}" y="{y1}" width="{x1 - x0}" height="{y0 - y1}"/>')
        for v in nice_ticks(lo, hi, 4):
            py = float(Y(v))
            parts.append(f'<line class="grid" x1="{x0}" x2="{x1}" y1="{py:.1f}" y2="{py:.1f}"/>'
                         f'<text class="yt" x="{x0 - 4}" y="{py + 3.5:.1f}">{fmt_tick(v)}</text>')
        for v in nice_ticks(0.0, T, 5):
            px = float(X(v))
            parts.append(f'<line class="grid" x1="{px:.1f}" x2="{px:.1f}" y1="{y1}" y2="{y0}"/>'
                         f'<text class="xt" x="{px:.1f}" y="{y0 + 13}">{fmt_tick(v)}</text>')
        parts.append(f'<text class="xl" x="{x1}" y="{H - 1}">t [s]</text>')
        if lo < 0 < hi:
            parts.append(f'<line class="zero" x1="{x0}" x2="{x1}" y1="{float(Y(0)):.1f}" y2="{float(Y(0)):.1f}"/>')
        for h, cls, label in self.hlines:
            py = float(Y(h))
            parts.append(f'<line class="{cls}" x1="{x0}" x2="{x1}" y1="{py:.1f}" y2="{py:.1f}"><title>{_esc(label)}</title></line>')
        for ts, y, cls, label in self.series:
            ok = np.isfinite(y)
            pts = np.column_stack([X(ts[ok]), Y(y[ok])])
            s = " ".join(f"{a:.1f},{b:.1f}" for a, b in pts)
            parts.append(f'<polyline class="{cls}" points="{s}">' + (f"<title>{_esc(label)}</title>" if label else "") + "</polyline>")
        for tm, ym, label in self.marks:
            px, py = float(X(tm)), float(Y(ym))
            anchor = "end" if px > x1 - 60 else "start"
            dx = -5 if anchor == "end" else 5
            ty = py - 5 if py > y1 + 12 else py + 12
            parts.append(f'<circle class="mk" cx="{px:.1f}" cy="{py:.1f}" r="3"/>'
                         f'<text class="mkl" x="{px + dx:.1f}" y="{ty:.1f}" text-anchor="{anchor}">{_esc(label)}</text>')
        parts.append(f'<line class="cur" x1="{x0}" x2="{x0}" y1="{y1}" y2="{y0}"/></svg>')
        return "".join(parts)


def _threshold_plot(title: str, T: float, t: Any, y: Any, cls: str, name: str, threshold: float) -> str:  # noqa: ANN401
    """A profile against its threshold, its minimum marked."""
    y = np.asarray(y, float)
    p = Plot(title, "", T)
    p.line(t, y, cls, name)
    p.hline(threshold, "lim", f"threshold {threshold:g}")
    if len(y):
        k = int(np.argmin(y))
        p.mark(float(t[k]), float(y[k]), f"min {y[k]:.4g}")
    return p.svg()


def _top_plots(out: Any, rep: dict[str, Any], T: float) -> list[str]:  # noqa: ANN401
    """Clearance, manipulability and σ_min over time."""
    opts = out.options
    top: list[str] = []
    p = Plot("Clearance (robot – world)", "mm", T)
    if out.clearance is not None and out.clearance_t is not None and np.isfinite(out.clearance).any():
        p.line(out.clearance_t, 1000.0 * np.asarray(out.clearance, float), "s0", "minimum distance")
        p.hline(0.0, "lim", "contact")
        pad = (rep.get("algorithm") or {}).get("planning_padding_m")
        if pad:
            p.hline(1000.0 * pad, "phys", f"planning padding {1000 * pad:g} mm")
        if math.isfinite(out.min_clearance):
            p.mark(out.min_clearance_time, 1000.0 * out.min_clearance, f"min {1000 * out.min_clearance:.1f} mm")
    else:
        p.empty_note = "no robot–world pairs to measure"
    top.append(p.svg())
    prof = getattr(out.singularity, "profile", None)
    if prof is not None and prof.t is not None:
        top.append(_threshold_plot("Manipulability w = √det(J Jᵀ)", T, prof.t, prof.manipulability, "s0",
                                   "manipulability", float(opts.min_manipulability)))
        top.append(_threshold_plot("Smallest singular value σ_min of J", T, prof.t, prof.sigma_min, "s1",
                                   "sigma_min", float(opts.min_sigma)))
    return top


def _peak_mark(p: Plot, pk: Any) -> None:  # noqa: ANN401 - timing.limits peak
    if pk is not None and pk.limit > 0:
        p.mark(pk.time, pk.value, f"{100 * abs(pk.value) / pk.limit:.0f} %")


def _joint_cells(robot: Any, j: int, T: float, t: Any, q: Any, qd: Any, qdd: Any, tau: Any,  # noqa: ANN401, PLR0913
                 scales: tuple[float, float], peaks: dict) -> list[str]:
    """Joint j's position, velocity, acceleration (and torque when ``tau`` is given) plots, each
    against the limits it was timed and checked against."""
    name, info = robot.joint_names[j], robot.joints[j]
    lin = info.kind == "prismatic"
    u = ("m", "m/s", "m/s²") if lin else ("rad", "rad/s", "rad/s²")
    vmax, amax = np.asarray(robot.velocity_limits, float), np.asarray(robot.acceleration_limits, float)
    cells = []
    p = Plot(f"{name} position", u[0], T)
    p.line(t, q[:, j], "s0")
    if not info.continuous:
        p.hline(float(robot.lower[j]), "lim", f"lower limit {robot.lower[j]:.4g} {u[0]}")
        p.hline(float(robot.upper[j]), "lim", f"upper limit {robot.upper[j]:.4g} {u[0]}")
    cells.append(p.svg())
    for col, y, lim, scale, unit in (("velocity", qd[:, j], vmax[j], scales[0], u[1]),
                                      ("acceleration", qdd[:, j], amax[j], scales[1], u[2])):
        p = Plot(f"{name} {col}", unit, T)
        p.line(t, y, "s0" if col == "velocity" else "s2")
        p.hline(lim * scale, "lim", f"limit {lim * scale:.4g} {unit}" + (f" ({100 * scale:g} % of {lim:.4g})" if scale < 1 else ""))
        p.hline(-lim * scale, "lim", f"limit −{lim * scale:.4g} {unit}")
        if scale < 1:
            p.hline(lim, "phys", f"robot limit {lim:.4g} {unit}")
            p.hline(-lim, "phys", f"robot limit −{lim:.4g} {unit}")
        _peak_mark(p, peaks.get((col, j)))
        cells.append(p.svg())
    if tau is not None:
        eff = float(robot.effort_limits[j])
        p = Plot(f"{name} torque", "N" if lin else "N m", T)
        p.line(t, tau[:, j], "s1")
        p.hline(eff, "lim", f"effort limit {eff:.4g}")
        p.hline(-eff, "lim", f"effort limit −{eff:.4g}")
        _peak_mark(p, peaks.get(("torque", j)))
        cells.append(p.svg())
    return cells


def plots_html(out: Any, rep: dict[str, Any]) -> str:  # noqa: ANN401 - pipeline.Outcome
    """The page's plots section: clearance and manipulability over time, then per joint its
    position, velocity, acceleration and torque against the limits."""
    traj = out.trajectory
    if traj is None or not traj.duration > 0:
        return '<section class="plots"><p class="note">No timed trajectory: nothing to plot.</p></section>'
    robot = out.problem.robot
    T = float(traj.duration)
    rate = min(200.0, MAX_PLOT_POINTS / T)
    t, q, qd, qdd = traj.sample_uniform(rate)
    vs, as_ = float(out.options.velocity_scaling), float(out.options.acceleration_scaling)
    peaks = {(p.quantity, p.joint_index): p for p in (getattr(out.limit_report, "peaks", None) or ())}
    top = _top_plots(out, rep, T)
    # torque whenever it was checked (every robot with effort limits: the pipeline checks it at
    # 1 kHz and re-times when it is exceeded)
    from ..timing.checked import has_effort_limits

    with_torque = has_effort_limits(robot)
    tau = robot.inverse_dynamics_batch(q, qd, qdd) if with_torque else None
    cols = ["position", "velocity", "acceleration"] + (["torque"] if with_torque else [])
    rows = ["".join(f'<div class="cell">{c}</div>' for c in _joint_cells(robot, j, T, t, q, qd, qdd, tau, (vs, as_), peaks))
            for j in range(robot.dof)]
    scale_note = (f"Limits drawn solid red are the ones the trajectory was timed and checked against "
                  f"(velocity × {vs:g}, acceleration × {as_:g} of the robot's limits); dotted grey lines are the robot's own limits. "
                  "Markers show each joint's peak from the 1 kHz limit check, in % of its limit.")
    return (
        '<section class="plots"><h2>Clearance and manipulability</h2><div class="row">'
        + "".join(f'<div class="cell">{s}</div>' for s in top) + "</div>"
        + f'<h2>Joints</h2><p class="note">{_esc(scale_note)}</p>'
        + f'<div class="jgrid" style="grid-template-columns: repeat({len(cols)}, minmax(0, 1fr))">'
        + "".join(f'<div class="jhead">{c}</div>' for c in cols)
        + "".join(rows) + "</div></section>"
    )
