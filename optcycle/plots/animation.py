"""A GIF of the plate rolling, tossing and catching the disk over a few cycles.

Frames are sampled uniformly in time from the traced cycles of the perturbed start (so the
first cycle shows the correction) and played at half speed: 512 x 384 px, 90 frames over 3
cycles, a few hundred kB. Each frame is rendered once (the artists move, nothing is laid out
again) and the GIF is written by Pillow with one palette for all frames.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from matplotlib.patches import Circle, Rectangle
from PIL import Image

from .common import new_figure
from .panels import Panels

SIZE_GIF = (3.2, 2.4)
DPI_GIF = 160
FRAMES = 90
CYCLES = 3
SLOW_MOTION = 2.0
COLOURS = 64
"""Palette size of the GIF (one palette for every frame; the drawing has a handful of colours and their
anti-aliased blends)."""


def scale_length(width_m: float) -> float:
    """A round scale-bar length (1, 2 or 5 x 10^k m) near a fifth of the view's width."""
    target = width_m / 5
    k = math.floor(math.log10(target))
    return max((m * 10.0 ** k for m in (1, 2, 5) if m * 10.0 ** k <= target), default=10.0 ** k)


def length_text(metres: float) -> str:
    return f"{100 * metres:g} cm" if metres >= 0.01 else f"{1e3 * metres:g} mm"


def animate(data: Panels, out: Path, cycles: int = CYCLES, frames: int = FRAMES) -> Path:
    """Write ``out`` (a GIF): plate (thick bar), disk outline, centre of mass and inclination line, a scale bar
    in metres and the time stamp."""
    fig, draw, fps = scene(data, cycles, frames)
    rgb = [draw(i) for i in range(frames)]
    palette = _palette(rgb)
    images = [im.quantize(palette=palette, dither=Image.Dither.NONE) for im in rgb]
    out.parent.mkdir(parents=True, exist_ok=True)
    images[0].save(out, format="GIF", save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0,
                   disposal=1)
    return out


def scene(data: Panels, cycles: int = CYCLES, frames: int = FRAMES):
    """The animation's figure, ``draw(i)`` (frame ``i`` as an RGB image) and the frame rate."""
    st = data.track.first(cycles) if data.track is not None else None
    if st is None or st.t.size == 0:
        raise ValueError("no traced cycle to animate")
    y1 = data.y1
    times = np.linspace(0.0, st.t[-1], frames)
    # np.interp needs non-decreasing abscissae: the traces repeat the junction instants, which is fine
    series = {name: np.interp(times, st.t, getattr(st, name))
              for name in ("theta", "plate_x", "plate_y", "centre_x", "centre_y")}
    kk = np.searchsorted(st.starts, times, side="right")
    fig = new_figure(SIZE_GIF)
    fig.set_dpi(DPI_GIF)
    fig.set_layout_engine(None)
    ax = fig.add_axes((0.0, 0.0, 1.0, 0.88))
    xc = float(np.mean(st.centre_x))
    top = float(st.centre_y.max()) + data.r + 0.02
    half_h = (top - (y1 - 0.03)) / 2
    ymid = y1 - 0.03 + half_h
    half_w = half_h * SIZE_GIF[0] / (SIZE_GIF[1] * 0.88)
    ax.set_xlim(xc - half_w, xc + half_w)
    ax.set_ylim(ymid - half_h, ymid + half_h)
    ax.set_aspect("equal")
    ax.set_axis_off()
    half = 2.5 * data.r
    thick = 0.012
    bar = Rectangle((0, 0), 2 * half, thick, fc="0.3", ec="none")         # top surface = plate height
    ax.add_patch(bar)
    trail, = ax.plot([], [], color="#6aa5e0", lw=0.8)
    disk = Circle((0, 0), data.r, fc="#dbe8f6", ec="#1f5fa8", lw=1.5)
    ax.add_patch(disk)
    line, = ax.plot([], [], color="#1f5fa8", lw=1.5)
    com, = ax.plot([], [], "o", color="#c2401f", ms=3.5)
    dt = st.t[-1] / max(frames - 1, 1)
    fps = max(1, round(1.0 / (dt * SLOW_MOTION)))
    speed = dt * fps                      # real seconds per played second
    title = fig.text(0.5, 0.94, "", ha="center", va="center", fontsize=7)
    if data.s_star is not None:
        ax.axvline(data.s_star[2], color="0.6", lw=0.6, ls="--")
    bar_m = scale_length(2 * half_w)
    x0, y0 = xc - 0.94 * half_w, ymid + 0.80 * half_h
    ax.plot([x0, x0 + bar_m], [y0, y0], color="k", lw=2.0, solid_capstyle="butt")
    for x in (x0, x0 + bar_m):
        ax.plot([x, x], [y0 - 0.025 * half_h, y0 + 0.025 * half_h], color="k", lw=1.0)
    ax.text(x0 + 0.5 * bar_m, y0 - 0.05 * half_h, length_text(bar_m), ha="center", va="top", fontsize=6.5)

    def draw(i: int) -> Image.Image:
        th, cx, cy = series["theta"][i], series["centre_x"][i], series["centre_y"][i]
        px, py = series["plate_x"][i], series["plate_y"][i]
        bar.set_xy((px - half, py - thick))
        disk.center = (cx, cy)
        gx, gy = cx - data.rc * math.sin(th), cy - data.rc * math.cos(th)
        line.set_data([cx, gx], [cy, gy])
        com.set_data([gx], [gy])
        j = max(0, i - 12)
        trail.set_data(series["centre_x"][j:i + 1], series["centre_y"][j:i + 1])
        title.set_text(f"cycle {min(kk[i], st.n_cycles)}   t = {times[i]:.2f} s   "
                       f"\u03b8 = {math.degrees(th):5.1f}\u00b0   (x{speed:.2g} speed)")
        fig.canvas.draw()
        return Image.fromarray(np.asarray(fig.canvas.buffer_rgba())[..., :3])

    return fig, draw, fps


def _palette(frames: list[Image.Image]) -> Image.Image:
    """One palette for all frames, from a few frames spread over the animation."""
    picks = frames[:: max(1, len(frames) // 6)]          # 6 frames: every colour of the drawing appears
    w, h = picks[0].size
    sheet = Image.new("RGB", (w, h * len(picks)))
    for i, im in enumerate(picks):
        sheet.paste(im, (0, i * h))
    # maximum coverage keeps the most frequent colours exact (the white background stays white)
    return sheet.quantize(colors=COLOURS, method=Image.Quantize.MAXCOVERAGE, dither=Image.Dither.NONE)


__all__ = ["animate", "SIZE_GIF", "DPI_GIF", "FRAMES", "CYCLES"]
