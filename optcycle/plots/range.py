"""Figures of a controllable-range map (``range.json``): they read the map only, never the NLP.

- ``range.png``: the spectral radius against the target inclination, one curve per limit value, with the
  open-loop floor ``|cos theta|`` (docs/model.md section 5: no open-loop design of the paper model can go below
  it; event feedback can) and the design's ``rho_floor``; below, every point's status, failures marked by
  reason.
- ``range_map.png``: target inclination against the limit's value, each point coloured by its radius,
  failures marked by reason, the boundary of the reachable interval drawn.
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib
import numpy as np
from matplotlib.colors import LogNorm

from ..ranges import RangeMap
from .common import RUN_COLOURS, STYLE, new_figure, save

MARKS = {"verified": ("o", None), "verification_failed": ("x", "#c2401f"), "limit_active": ("^", "#e08a00"),
         "no_cycle": ("v", "#222222"), "unreachable": ("s", "#9a9a9a"), "error": ("*", "#c0147d")}
"""Marker and colour of each status (None: the limit value's own colour)."""
LABELS = {"verified": "verified", "verification_failed": "verification failed", "limit_active": "limit active",
          "no_cycle": "no cycle", "unreachable": "unreachable (beyond max landing)", "error": "internal error"}


def _colour(i: int) -> str:
    return RUN_COLOURS[i % len(RUN_COLOURS)]


def radius_figure(rmap: RangeMap):
    """Spectral radius against target inclination, a curve per limit value; statuses below."""
    values = rmap.limit_values()
    fig = new_figure((9.0 + (3.6 if any(p.survival is not None for p in rmap.points) else 0.0), 6.2))
    ax, ax_s = fig.subplots(2, 1, sharex=True, gridspec_kw={"height_ratios": [3.2, 0.5 + 0.35 * len(values)]})
    grid = np.linspace(rmap.theta.start, rmap.theta.stop, 400)
    floor = np.abs(np.cos(np.radians(grid)))
    ax.plot(grid, floor, "--", color="0.45", lw=1.2, label="open-loop floor |cos \u03b8*| (paper model)")
    ax.axhline(rmap.problem.design.rho_floor, color="0.6", lw=0.9, ls=":",
               label=f"design.rho_floor = {rmap.problem.design.rho_floor:g} (not pushed below)")
    radii = []
    for i, v in enumerate(values):
        pts = rmap.points_at(v)
        th = np.array([p.theta_deg for p in pts])
        rho = np.array([p.spectral_radius if p.verified else np.nan for p in pts], float)
        ax.plot(th, rho, "-o", color=_colour(i), ms=2.6, lw=1.2, label=rmap.label(v) + " (verified)")
        bad = [p for p in pts if p.status == "verification_failed" and p.spectral_radius]
        if bad:
            ax.plot([p.theta_deg for p in bad], [p.spectral_radius for p in bad], "x", color=_colour(i), ms=5,
                    mew=1.1, label=rmap.label(v) + ": designed, verification failed")
        radii += [p.spectral_radius for p in pts if p.spectral_radius]
    robust = [p for p in rmap.points if p.verified and p.survival is not None]
    for met, m, c, lab in ((True, "o", "#2b8a3e", "Monte-Carlo goals met"),
                           (False, "X", "#c2401f", "Monte-Carlo goals MISSED")):
        pts = [p for p in robust if bool(p.goals_met) == met]
        if pts:
            ax.plot([p.theta_deg for p in pts], [p.spectral_radius for p in pts], m, color=c, mec="k", mew=0.6,
                    ms=6.5, ls="none", label=lab, zorder=5)
    if robust:
        rows = sorted(robust, key=lambda p: (p.limit_value is None, p.limit_value or 0.0, p.theta_deg))
        lines = ["Monte-Carlo of each robust point", "(survive, median |\u03b8 err|, goals)"] + [
            (f"{rmap.label(p.limit_value)}, " if rmap.limit else "") + f"\u03b8* {p.theta_deg:g}\u00b0: "
            + verdict_text(p) for p in rows[:VERDICT_TEXT_MAX]] + (
            [f"... and {len(rows) - VERDICT_TEXT_MAX} more (range.csv)"] if len(rows) > VERDICT_TEXT_MAX else [])
        ax.text(1.01, 1.0, "\n".join(lines), transform=ax.transAxes, va="top", ha="left", fontsize=8,
                family="monospace")
    ax.set_yscale("log")
    from matplotlib.ticker import FuncFormatter
    ax.yaxis.set_major_formatter(FuncFormatter(plain))
    ax.yaxis.set_minor_formatter(FuncFormatter(lambda v, pos: plain(v) if str(plain(v))[-1] in "25" else ""))
    lo = min(radii + [rmap.problem.design.rho_floor]) if radii else 0.01
    ax.set_ylim(max(lo / 1.6, 1e-4), 1.3)
    ax.set_ylabel("spectral radius (designed modes)")
    loop = "event feedback on " + ", ".join(rmap.problem.feedback.parameters) if rmap.problem.feedback else \
        "open loop"
    ax.set_title(f"{rmap.name}: controllable range, model {rmap.problem.model}, {loop}")
    ax.legend(loc="lower center", ncol=2, fontsize=7.5)

    seen = set()
    for i, v in enumerate(values):
        for p in rmap.points_at(v):
            m, c = MARKS[p.status]
            label = LABELS[p.status] if p.status not in seen else None
            seen.add(p.status)
            ax_s.plot(p.theta_deg, i, m, color=c or _colour(i), ms=3.2 if p.verified else 5, mew=1.0,
                      label=label, ls="none")
        r = rmap.reach[i]
        for b in (r.lower, r.upper):
            if b is not None and b.failed_deg is not None:
                ax_s.axvspan(min(b.verified_deg, b.failed_deg), max(b.verified_deg, b.failed_deg),
                             ymin=(i + 0.1) / len(values), ymax=(i + 0.9) / len(values), color="0.5", alpha=0.35, lw=0)
    ax_s.set_yticks(range(len(values)), [rmap.label(v) for v in values])
    ax_s.set_ylim(-0.6, len(values) - 0.4)
    ax_s.set_xlabel("target inclination \u03b8* (deg)")
    ax_s.grid(False)
    ax_s.legend(loc="center left", bbox_to_anchor=(1.005, 0.5), fontsize=7.5, frameon=False, numpoints=1)
    ax_s.set_title("status of every point (grey: boundary bracket)", fontsize=8.5)
    return fig


LIMIT_WORDS = {"accel": "plate acceleration limit", "speed": "plate speed limit", "stroke": "plate stroke limit",
               "apex": "flight apex limit"}
"""What each sweepable limit is, for axis labels."""
VERDICT_TEXT_MAX = 24
"""A column of a map names each robust point's Monte-Carlo verdict in words up to this many verified points
(beyond, the markers alone)."""


def plain(v: float, _pos=None) -> str:
    """A tick label in plain numbers (no powers of ten)."""
    return f"{v:.3g}"


def cell_extents(rmap: RangeMap, value: float | None) -> dict[float, tuple[float, float]]:
    """Each point's true extent along theta for one limit value: halfway to its neighbours (so a verified cell
    beside a failed point ends at the mid-bracket boundary), the grid's ends at the end points."""
    pts = rmap.points_at(value)
    th = [p.theta_deg for p in pts]
    out = {}
    for k, t in enumerate(th):
        lo = t if k == 0 else 0.5 * (th[k - 1] + t)
        hi = t if k == len(th) - 1 else 0.5 * (t + th[k + 1])
        out[t] = (lo, hi)
    return out


def verdict_text(p) -> str:
    """A robust point's Monte-Carlo verdict in a few words ('' for a point without one)."""
    if p.survival is None:
        return ""
    err = "" if p.theta_err_deg is None else f", {p.theta_err_deg:.2g}\u00b0"
    return f"{100 * p.survival:.3g} %{err}, goals {'met' if p.goals_met else 'MISSED'}"


def _limits_text(rmap: RangeMap) -> str:
    lim = rmap.problem.limits
    return "\n".join(f"{n} {getattr(lim, n):g} {u}" for n, u in (("accel", "m/s^2"), ("speed", "m/s"),
                                                                   ("stroke", "m"), ("apex", "m")))


def map_figure(rmap: RangeMap):
    """Target inclination against the limit value, coloured by the radius, with the reachable interval; each
    point's cell spans its true extent (halfway to its neighbours), never beyond the boundary drawn."""
    from matplotlib.cm import ScalarMappable
    from matplotlib.collections import PatchCollection
    from matplotlib.colors import Normalize
    from matplotlib.patches import Rectangle
    from matplotlib.ticker import FuncFormatter

    values = rmap.limit_values()
    robust = any(p.survival is not None for p in rmap.points)
    fig = new_figure((max(5.6, 2.6 + 1.3 * len(values)) + (2.2 if robust else 0.0), 6.4))
    ax = fig.subplots()
    ver = [p for p in rmap.points if p.verified]
    rho = [p.spectral_radius for p in ver]
    x_of = {v: k for k, v in enumerate(values)}
    step = rmap.theta.step
    if ver:
        lo, hi = min(rho), max(max(rho), min(rho) * 1.01)
        norm = LogNorm(vmin=lo, vmax=hi) if hi / lo > 3 else Normalize(vmin=lo, vmax=hi)
        cmap = matplotlib.colormaps["viridis"]
        extents = {v: cell_extents(rmap, v) for v in values}
        cells = [Rectangle((x_of[p.limit_value] - 0.3, a), 0.6, b - a)
                 for p in ver for a, b in [extents[p.limit_value][p.theta_deg]]]
        ax.add_collection(PatchCollection(cells, facecolors=[cmap(norm(r)) for r in rho], edgecolors="none",
                                          zorder=2))
        cb = fig.colorbar(ScalarMappable(norm=norm, cmap=cmap), ax=ax, label="spectral radius (verified points)")
        cb.ax.yaxis.set_major_formatter(FuncFormatter(plain))
        cb.ax.yaxis.set_minor_formatter(FuncFormatter(plain))
    for status in ("verification_failed", "limit_active", "no_cycle", "unreachable", "error"):
        pts = [p for p in rmap.points if p.status == status]
        if pts:
            m, c = MARKS[status]
            ax.plot([x_of[p.limit_value] for p in pts], [p.theta_deg for p in pts], m, color=c, ms=3.5,
                    ls="none", label=LABELS[status], zorder=3)
    if robust:
        for met, m, c, lab in ((True, "o", "#2b8a3e", "Monte-Carlo goals met"),
                               (False, "X", "#c2401f", "Monte-Carlo goals MISSED")):
            pts = [p for p in ver if p.survival is not None and bool(p.goals_met) == met]
            if pts:
                ax.plot([x_of[p.limit_value] for p in pts], [p.theta_deg for p in pts], m, color=c, mec="k",
                        mew=0.6, ms=6, ls="none", label=lab, zorder=5)
        for v in values:
            pts = [p for p in ver if p.limit_value == v and p.survival is not None]
            if len(pts) <= VERDICT_TEXT_MAX:
                gap = 0.045 * (rmap.theta.stop - rmap.theta.start + 2 * step)      # one line of text, deg
                y = -math.inf
                for p in sorted(pts, key=lambda q: q.theta_deg):
                    y = max(p.theta_deg, y + gap)                                   # lines never overlap
                    ax.annotate(verdict_text(p), (x_of[v] + 0.05, p.theta_deg), xytext=(x_of[v] + 0.42, y),
                                textcoords="data", va="center", fontsize=7.5, zorder=6,
                                arrowprops={"arrowstyle": "-", "color": "0.45", "lw": 0.6, "shrinkA": 0,
                                            "shrinkB": 3})
    labelled = set()
    for v, r in zip(values, rmap.reach):
        if r.interval is None:
            continue
        for b in (r.lower, r.upper):
            x = x_of[v]
            if b.failed_deg is not None:
                y, kw, lab = 0.5 * (b.verified_deg + b.failed_deg), {"color": "k", "lw": 2.0}, \
                    f"boundary (mid-bracket, {rmap.resolution_deg:g} deg)"
            else:
                y, kw, lab = b.verified_deg, {"color": "0.35", "lw": 1.0, "ls": "--"}, "grid's end (no boundary inside)"
            ax.plot([x - 0.38, x + 0.38], [y, y], zorder=4, label=None if lab in labelled else lab, **kw)
            labelled.add(lab)
    for side in (0, 1):
        pts = [(x_of[v], r.interval[side]) for v, r in zip(values, rmap.reach) if r.interval is not None]
        if len(pts) > 1:
            ax.plot(*zip(*pts), "-", color="k", lw=0.7, alpha=0.5, zorder=4)
    ax.axhline(rmap.seed_deg, color="0.5", lw=0.7, ls=":", label=f"seed target {rmap.seed_deg:g} deg")
    if rmap.limit:
        ax.set_xticks(range(len(values)), [f"{v:g}" for v in values])
        ax.set_xlabel(f"{LIMIT_WORDS[rmap.limit.name]}, {rmap.limit.key} ({rmap.limit.unit})")
    else:
        ax.set_xticks([0], [_limits_text(rmap)], fontsize=8)
        ax.set_xlabel(f"hardware limits: none swept, those of the problem file ({rmap.problem.name})")
    ax.set_xlim(-0.6, len(values) - 0.4 + (1.1 if robust else 0.0))
    ax.set_ylabel("target inclination \u03b8* (deg)")
    ax.set_ylim(rmap.theta.start - step, rmap.theta.stop + step)
    ax.set_title(f"{rmap.name}: reachable target inclinations"
                 + ("\n(robust designs: survive %, median |\u03b8 err|, goals of each point's Monte-Carlo)"
                    if robust else ""))
    ax.grid(True, axis="y")
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.1 if rmap.limit else -0.2), ncol=2, fontsize=7.5,
              frameon=False)
    return fig


def write_range_figures(rmap: RangeMap, out_dir: str | Path, svg: bool = False) -> list[Path]:
    """``range.png`` and ``range_map.png`` of a map into ``out_dir``."""
    out = Path(out_dir)
    with matplotlib.rc_context(STYLE):
        return save(radius_figure(rmap), out, "range", svg) + save(map_figure(rmap), out, "range_map", svg)


__all__ = ["map_figure", "radius_figure", "write_range_figures"]
