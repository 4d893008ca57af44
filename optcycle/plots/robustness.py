"""Figures of the Monte-Carlo verification: ``robustness.png`` (bands of theta[k] and X[k] over the runs,
survival against cycles) and ``basin.png`` (where starts offset from the fixed point go, nominal model)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Sequence

import numpy as np
from matplotlib.colors import ListedColormap
from matplotlib.figure import Figure
from matplotlib.patches import Patch

from ..basin import BASIN_CLASSES, BASIN_SETTLE
from ..result import Result
from .common import RUN_COLOURS, new_figure, save

SIZE_ROBUSTNESS = (11.0, 8.0)
SIZE_BASIN = (7.5, 6.0)
BASIN_COLOURS = ("#2b8a3e", "#f2c94c", "#8fd19e", "#9aa5b1", "#c2401f")
"""Colours of the basin's outcomes (``basin.BASIN_CLASSES``)."""


def _bands(ax, series: list[np.ndarray], scale: float, colour: str, label: str) -> None:
    n = max((s.size for s in series), default=0)
    if n == 0:
        return
    M = np.full((len(series), n), np.nan)
    for i, s in enumerate(series):
        M[i, :s.size] = s * scale
    k = np.arange(n)
    alive = np.sum(np.isfinite(M), axis=0) > 0
    lo, med, hi = (np.nanpercentile(M[:, alive], q, axis=0) for q in (5, 50, 95))
    ax.fill_between(k[alive], lo, hi, color=colour, alpha=0.25, lw=0, label=f"{label}: 5-95 % of runs")
    ax.plot(k[alive], med, color=colour, lw=1.6, label=f"{label}: median")


def robustness(result: Result, mc: dict[str, Any]) -> Figure:
    """theta[k] and X[k] over the runs (median and 5-95 % bands per model), and survival against cycles."""
    fig = new_figure(SIZE_ROBUSTNESS)
    a_th, a_x, a_s = fig.subplots(3, 1, sharex=True)
    target = result.target
    for (model, st), colour in zip(mc["models"].items(), RUN_COLOURS):
        runs = [r for r in mc["samples"] if r["model"] == model]
        _bands(a_th, [np.asarray(r["theta"]) for r in runs], 180 / math.pi, colour, model)
        _bands(a_x, [np.asarray(r["X"]) for r in runs], 1e3, colour, model)
        k = np.arange(mc["cycles"] + 1)
        alive = [np.mean([r["cycles"] >= kk for r in runs]) for kk in k]
        a_s.step(k, 100 * np.asarray(alive), where="post", color=colour,
                 label=f"{model}: {100 * st['survival']:.3g} % survive {mc['cycles']} cycles, "
                       f"{100 * st['slip_share']:.3g} % of cycles slip")
    a_th.axhline(math.degrees(target["theta"]), color="k", ls="--", lw=1, label="target")
    a_x.axhline(1e3 * target["X"], color="k", ls="--", lw=1, label="target")
    for ax in (a_th, a_x):
        ax.axvline(mc["transient"], color="0.4", ls=":", lw=1, label=f"transient ({mc['transient']} cycles)")
        ax.legend(loc="upper right", fontsize=7.5)
    a_th.set_ylabel("\u03b8[k] (deg)")
    a_x.set_ylabel("X[k] (mm)")
    a_s.set_ylabel("runs alive (%)")
    a_s.set_ylim(-3, 103)
    a_s.set_xlabel("cycle k")
    a_s.legend(loc="lower left", fontsize=8)
    unc = result.problem.uncertainty
    what = "" if unc is None else (f"rc \u00b1{100 * unc.rc:g} %, I \u00b1{100 * unc.I:g} %, noise "
                                   f"{unc.noise.theta_deg:g}\u00b0, {unc.noise.dtheta_degps:g}\u00b0/s, "
                                   f"{1e3 * unc.noise.X:g} mm, jitter {1e3 * unc.jitter.dt1:g} / "
                                   f"{1e3 * unc.jitter.dt2:g} ms")
    fig.suptitle(f"Monte-Carlo: {mc['runs']} runs of {mc['cycles']} cycles from the fixed point (seed {mc['seed']})"
                 f"\n{result.name}, {what}")
    return fig


def basin(result: Result, grid: np.ndarray, offsets_deg: Sequence[float], offsets_degps: Sequence[float],
          cycles: int, settle: float = BASIN_SETTLE) -> Figure:
    """Starting offsets in (theta, dtheta) from the fixed point, coloured by where they go."""
    fig = new_figure(SIZE_BASIN)
    ax = fig.subplots()
    th = np.asarray(offsets_deg) + math.degrees(result.fixed_point["theta"])
    w = np.asarray(offsets_degps) + math.degrees(result.fixed_point["dtheta"])
    k = len(BASIN_CLASSES)
    ax.pcolormesh(th, w, grid, cmap=ListedColormap(BASIN_COLOURS), vmin=-0.5, vmax=k - 0.5, shading="nearest")
    ax.plot(math.degrees(result.fixed_point["theta"]), math.degrees(result.fixed_point["dtheta"]), "*",
            color="gold", mec="k", ms=16, label="designed cycle s*")
    counts = [int(np.sum(grid == c)) for c in range(k)]
    handles = [Patch(color=c, label=f"{name} ({n})") for c, name, n in zip(BASIN_COLOURS, BASIN_CLASSES, counts)]
    ax.legend(handles=handles + ax.get_legend_handles_labels()[0], loc="upper center", bbox_to_anchor=(0.5, -0.1),
              ncol=2, fontsize=8.5, frameon=False)
    ax.set_xlabel("\u03b8 at the start (deg)")
    ax.set_ylabel("d\u03b8/dt at the start (deg/s)")
    sc = result.problem.design.scales
    ax.set_title(f"Basin of attraction: {grid.size} starts, nominal {result.model} model, no noise, {cycles} cycles "
                 f"each\n(1.25 x what the designed loop, \u03c1 = {float(result.spectral_radius):.3g}, needs to settle "
                 f"every start by its linearisation);\nconverged: error below {settle:g} of design.scales "
                 f"({settle * sc.theta_deg:g} deg, {settle * sc.dtheta_degps:g} deg/s, {1e3 * settle * sc.X:g} mm)",
                 fontsize=9)
    return fig


BASIN_DEG = np.linspace(-6.0, 6.0, 9)          # starting offsets of theta from the fixed point, deg
BASIN_DEGPS = np.linspace(-60.0, 60.0, 9)      # and of dtheta, deg/s


def write(result: Result, mc: dict[str, Any], out_dir: str | Path, svg: bool = False) -> list[Path]:
    """``robustness.png`` of the Monte-Carlo ``mc`` and ``basin.png`` (the standard grid, simulated here) into
    ``out_dir``: what ``optcycle robustness`` and the gallery write."""
    from ..basin import basin as simulate_basin, basin_cycles

    out = Path(out_dir)
    cycles = basin_cycles(result, BASIN_DEG, BASIN_DEGPS)
    grid = simulate_basin(result, BASIN_DEG, BASIN_DEGPS, cycles=cycles)
    return (save(robustness(result, mc), out, "robustness", svg)
            + save(basin(result, grid, BASIN_DEG, BASIN_DEGPS, cycles), out, "basin", svg))


__all__ = ["basin", "robustness", "write"]
