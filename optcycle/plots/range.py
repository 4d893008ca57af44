"""Figures of a controllable-range map (``range.json``): they read the map only, never the NLP.

- ``range.png``: the spectral radius against the target inclination, one curve per limit value, with the
  open-loop floor ``|cos theta|`` (MODEL.md section 5: no open-loop design of the paper model can go below
  it; event feedback can) and the design's ``rho_floor``; below, every point's status, failures marked by
  reason.
- ``range_map.png``: target inclination against the limit's value, each point coloured by its radius,
  failures marked by reason, the boundary of the reachable interval drawn.
"""

from __future__ import annotations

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
    fig = new_figure((9.0, 6.2))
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
    ax.set_yscale("log")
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
    ax_s.legend(loc="upper center", bbox_to_anchor=(0.5, -0.9 / (0.5 + 0.35 * len(values))), ncol=len(seen),
                fontsize=7.5, frameon=False)
    ax_s.set_title("status of every point (grey: boundary bracket)", fontsize=8.5)
    return fig


def map_figure(rmap: RangeMap):
    """Target inclination against the limit value, coloured by the radius, with the reachable interval."""
    values = rmap.limit_values()
    fig = new_figure((max(5.0, 2.2 + 1.3 * len(values)), 6.2))
    ax = fig.subplots()
    rho = [p.spectral_radius for p in rmap.points if p.verified]
    norm = LogNorm(vmin=min(rho), vmax=max(max(rho), min(rho) * 1.01)) if rho else None
    x_of = {v: k for k, v in enumerate(values)}
    step = rmap.theta.step
    ver = [p for p in rmap.points if p.verified]
    sc = None
    if ver:
        sc = ax.scatter([x_of[p.limit_value] for p in ver], [p.theta_deg for p in ver],
                        c=[p.spectral_radius for p in ver], cmap="viridis", norm=norm, marker="s",
                        s=max(4.0, min(60.0, 900.0 / max(1.0, (rmap.theta.stop - rmap.theta.start) / step))),
                        linewidths=0, zorder=2)
    for status in ("verification_failed", "limit_active", "no_cycle", "unreachable", "error"):
        pts = [p for p in rmap.points if p.status == status]
        if pts:
            m, c = MARKS[status]
            ax.plot([x_of[p.limit_value] + 0.18 for p in pts], [p.theta_deg for p in pts], m, color=c, ms=4,
                    ls="none", label=LABELS[status], zorder=3)
    for lo_hi, name in ((0, "lower"), (1, "upper")):
        xs, ys = [], []
        for v, r in zip(values, rmap.reach):
            b = getattr(r, name)
            if r.interval is not None:
                xs.append(x_of[v])
                ys.append(r.interval[lo_hi])
                if b is not None and b.failed_deg is not None:
                    ax.plot([x_of[v] - 0.32, x_of[v] + 0.32], [0.5 * (b.verified_deg + b.failed_deg)] * 2, color="k",
                            lw=1.6, zorder=4)
        if xs:
            ax.plot(xs, ys, "-", color="k", lw=0.9, alpha=0.6, zorder=4,
                    label="boundary of the reachable interval" if lo_hi == 0 else None)
    ax.axhline(rmap.seed_deg, color="0.5", lw=0.7, ls=":", label=f"seed target {rmap.seed_deg:g} deg")
    ax.set_xticks(range(len(values)), [f"{v:g}" if v is not None else "problem's" for v in values])
    ax.set_xlim(-0.6, len(values) - 0.4)
    ax.set_xlabel(f"{rmap.limit.key} ({rmap.limit.unit})" if rmap.limit else "limits: the problem's own")
    ax.set_ylabel("target inclination \u03b8* (deg)")
    ax.set_ylim(rmap.theta.start - step, rmap.theta.stop + step)
    ax.set_title(f"{rmap.name}: reachable inclinations (boundary to {rmap.resolution_deg:g} deg)")
    ax.grid(True, axis="y")
    if sc is not None:
        fig.colorbar(sc, ax=ax, label="spectral radius (verified points)")
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.09), ncol=2, fontsize=7.5, frameon=False)
    return fig


def write_range_figures(rmap: RangeMap, out_dir: str | Path, svg: bool = False) -> list[Path]:
    """``range.png`` and ``range_map.png`` of a map into ``out_dir``."""
    out = Path(out_dir)
    with matplotlib.rc_context(STYLE):
        return save(radius_figure(rmap), out, "range", svg) + save(map_figure(rmap), out, "range_map", svg)


__all__ = ["map_figure", "radius_figure", "write_range_figures"]
