"""Shared pieces of the figures: the Agg canvas, style, saving, phase shading, labels.

No pyplot: every figure is a :class:`matplotlib.figure.Figure` drawn on its own Agg canvas
(non-interactive, nothing global is switched, safe inside a user's notebook or a server).
The figures draw :class:`~optcycle.plots.panels.Panels` (computed once by :mod:`.compute`, by
re-simulating a result with the event-located simulator, never the NLP). This module, like the
drawing modules, imports only numpy and matplotlib.
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from PIL import Image

from ..phases import SPAN_LABELS
from .panels import Run

DPI = 100
"""Resolution of every PNG: a figure of ``figsize`` inches is ``figsize * DPI`` pixels."""

STYLE = {"font.size": 9.5, "axes.titlesize": 10.5, "axes.labelsize": 9.5, "legend.fontsize": 8.5,
         "figure.titlesize": 11, "axes.grid": True, "grid.alpha": 0.3, "lines.linewidth": 1.4}

PHASE_COLOURS = ("#cfe3f7", "#fbd9b0", "#e3f1dc")
RUN_COLOURS = ("#1f5fa8", "#c2401f", "#2b8a3e", "#7d3c98", "#b8860b")


def new_figure(figsize: tuple[float, float]) -> Figure:
    fig = Figure(figsize=figsize, dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def save(fig: Figure, out_dir: Path, stem: str, svg: bool = False) -> list[Path]:
    """Write ``stem.png`` (and ``stem.svg``) of one figure; the PNG is exactly ``figsize * DPI`` pixels.

    The layout is computed once and the raster drawn once: one draw lays the figure out and renders
    it, the PNG is that buffer, and the layout is then frozen, so the SVG (one more render, vector) has
    the same positions without laying out again. (``savefig`` would lay out twice per file.)"""
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = [out_dir / f"{stem}.png"]
    fig.set_dpi(DPI)
    fig.canvas.draw()
    fig.set_layout_engine(None)
    Image.fromarray(np.asarray(fig.canvas.buffer_rgba())).save(
        paths[0], format="png", dpi=(DPI, DPI), pnginfo=_png_info())
    if svg:
        paths.append(out_dir / f"{stem}.svg")
        fig.savefig(paths[1], format="svg")
    return paths


def _png_info():
    from PIL.PngImagePlugin import PngInfo

    info = PngInfo()
    info.add_text("Software", f"Matplotlib version{matplotlib.__version__}, https://matplotlib.org/")
    return info


def deg(x) -> np.ndarray:
    return np.degrees(np.asarray(x, float))


def plural(n: int, word: str) -> str:
    return f"{n} {word}{'' if n == 1 else 's'}"


def stop_note(run: Run) -> str:
    return f", stopped after {plural(run.n_cycles, 'cycle')}" if run.stopped else ""


def shade_phases(ax, spans: list[tuple[float, float, float, float]], labels: bool = True) -> None:
    """Shade roll / hop / flight of each cycle; ``spans`` = (t_start, t_roll_end, t_liftoff, t_end)."""
    for i, (t0, t1, t2, t3) in enumerate(spans):
        for j, (a, b) in enumerate(((t0, t1), (t1, t2), (t2, t3))):
            ax.axvspan(a, b, color=PHASE_COLOURS[j], lw=0, zorder=0,
                       label=SPAN_LABELS[j] if labels and i == 0 else None)


def fmt_state(s) -> str:
    return (f"\u03b8 = {math.degrees(s[0]):.3f}\u00b0, d\u03b8/dt = {math.degrees(s[1]):.2f}\u00b0/s, "
            f"X = {1e3 * s[2]:.3f} mm")
