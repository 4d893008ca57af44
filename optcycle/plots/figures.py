"""Figures in time and over cycles: convergence, snapshots, plate trajectory, one designed cycle.

Each function takes the :class:`~optcycle.plots.panels.Panels` of a result (or of a plain
simulation) and returns a figure; it draws and never simulates. Units on every axis; the article's
figure numbers in the titles.
"""

from __future__ import annotations

import math
import textwrap

import matplotlib
import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Rectangle
from matplotlib.ticker import MaxNLocator

from .common import RUN_COLOURS, deg, fmt_state, new_figure, plural, shade_phases, stop_note
from .panels import Panels, Run

SIZE_CONVERGENCE = (9.0, 9.0)
SIZE_SNAPSHOTS = (11.0, 2.6)            # height per row of three panels
SIZE_PLATE = (13.0, 7.0)
LIMITS_FONT = 8.5
"""Font size (pt) of plate.png's panel of the stage's peaks and limits."""
SIZE_CYCLE = (11.0, 8.0)


def _runs(data: Panels) -> list[tuple[str, Run]]:
    runs = []
    if data.perturbed is not None:
        d = np.asarray(data.perturbation)
        runs.append((f"perturbed start s* + ({math.degrees(d[0]):+g}\u00b0, {math.degrees(d[1]):+g}\u00b0/s, "
                     f"{1e3 * d[2]:+g} mm){stop_note(data.perturbed)}", data.perturbed))
    runs.append((f"problem's initial state (\u03b8 = {data.initial_theta_deg:g}\u00b0, X = {1e3 * data.initial_X:g} mm)"
                 f"{stop_note(data.initial)}", data.initial))
    return runs


def convergence(data: Panels) -> Figure:
    """theta[k] and X[k] over cycles from the perturbed start and the initial state [Figs. 7, 8]."""
    has_fp = data.is_design
    neutral = data.neutral                       # open loop: X is neutral, the distance is over (theta, dtheta)
    dims = slice(0, 2) if neutral else slice(0, 3)
    fig = new_figure(SIZE_CONVERGENCE)
    axes = fig.subplots(3 if has_fp else 2, 1, sharex=True)
    runs = _runs(data)
    handles = []
    for (label, run), c, m in zip(runs, RUN_COLOURS, ("o", "s")):
        S = run.states
        if not len(S):
            handles.append(axes[0].plot([], [], marker=m, color=c, label=f"{label}: no cycle completed")[0])
            continue
        k = np.arange(len(S))
        handles.append(axes[0].plot(k, deg(S[:, 0]), marker=m, ms=4, color=c, label=label)[0])
        axes[1].plot(k, 1e3 * S[:, 2], marker=m, ms=4, color=c)
        if run.stopped:
            for ax, y in ((axes[0], deg(S[-1, 0])), (axes[1], 1e3 * S[-1, 2])):
                ax.plot(k[-1], y, "x", color=c, ms=10, mew=2)
        if has_fp:
            err = np.linalg.norm(((S - data.s_star) / data.scales)[:, dims], axis=1)
            axes[2].semilogy(k, np.maximum(err, 1e-16), marker=m, ms=4, color=c)
    for label, run in runs:
        if run.stopped:
            handles.append(axes[0].plot([], [], "x", color="k", ms=8, mew=2,
                                        label="\n".join(textwrap.wrap(f"run stopped ({label.split(' (')[0]}): "
                                                                       f"{run.stopped}", 110)))[0])
    if has_fp:
        s = data.s_star
        refs = [axes[0].axhline(deg(s[0]), color="k", ls="--", lw=1,
                                label=f"fixed point \u03b8* = {deg(s[0]):.3f}\u00b0")]
        refs.append(axes[1].axhline(1e3 * s[2], color="k", ls="--", lw=1,
                        label=f"X* = {1e3 * s[2]:.3f} mm" + (" (neutral open loop: where the orbit sits)"
                                                             if neutral else " (fixed point)")))
        rho = data.rho
        S0 = data.perturbed.states
        e0 = np.linalg.norm(((S0[0] - s) / data.scales)[dims]) if len(S0) else 1.0
        kk = np.arange(data.cycles + 1)
        refs += axes[2].semilogy(kk, np.maximum(e0 * rho ** kk, 1e-16), "k:", lw=1.2,
                                 label=f"predicted rate \u03c1^k, \u03c1 = {rho:.4g}")
        lo = axes[2].get_ylim()[0]
        axes[2].set_ylim(max(lo, 1e-13), None)
        axes[2].text(0.99, 0.04, "a floor is the distance from the design's s* to the simulator's own fixed point\n"
                     f"(verified fixed-point residual {data.fixed_point_residual:.2g})",
                     transform=axes[2].transAxes, ha="right", va="bottom", fontsize=7.5, color="0.3")
        sc = data.scales
        axes[2].set_ylabel("scaled distance (\u2013)")
        what = "(\u03b8, d\u03b8/dt) (X is neutral open loop)" if neutral else "s"
        axes[2].set_title(f"distance of {what} to the fixed point, scaled by ({math.degrees(sc[0]):g}\u00b0, "
                          f"{math.degrees(sc[1]):g}\u00b0/s" + ("" if neutral else f", {sc[2] * 1e3:g} mm") + ")")
        for ax, ref in zip(axes, refs):
            ax.legend(handles=[ref], loc="upper right", fontsize=8)
    axes[0].set_ylabel("\u03b8[k] (deg)")
    axes[0].set_title("inclination just after the k-th landing [cf. Fig. 7]")
    axes[1].set_ylabel("X[k] (mm)")
    axes[1].set_title("contact-point position just after the k-th landing [cf. Fig. 8]")
    axes[-1].set_xlabel("cycle k")
    axes[-1].xaxis.set_major_locator(MaxNLocator(integer=True))
    fig.legend(handles=handles, loc="outside lower center", fontsize=8.5)
    fig.suptitle(f"Section states over cycles [cf. Figs. 7, 8]\n{data.name}, {data.model} model, {data.loop}")
    return fig


def draw_disk(ax, centre_x: float, centre_y: float, theta: float, r: float, rc: float, colour="#1f5fa8",
              lw: float = 1.8):
    """Disk outline, centre, centre of mass G = C + rc (-sin theta, -cos theta) and the line C-G."""
    circ = Circle((centre_x, centre_y), r, fill=True, fc="#dbe8f6", ec=colour, lw=lw, zorder=3)
    ax.add_patch(circ)
    gx, gy = centre_x - rc * math.sin(theta), centre_y - rc * math.cos(theta)
    line, = ax.plot([centre_x, gx], [centre_y, gy], color=colour, lw=lw, zorder=4)
    cen, = ax.plot([centre_x], [centre_y], "o", color=colour, ms=2.5, zorder=4)
    com, = ax.plot([gx], [gy], "o", color="#c2401f", ms=5, zorder=5)
    return circ, line, cen, com


def draw_plate(ax, x: float, y: float, half: float, thickness: float = 0.008, colour: str = "0.3"):
    """The plate as a bar whose top surface is at height ``y`` (the contact surface)."""
    bar = Rectangle((x - half, y - thickness), 2 * half, thickness, fc=colour, ec="none", zorder=2)
    ax.add_patch(bar)
    return bar


def _mm(x: float) -> str:
    return f"{round(1e3 * x, 3) + 0.0:+.3f} mm"


def snapshots_size(panels: int) -> tuple[float, float]:
    """Figure size of ``snapshots`` for a number of panels (rows of three)."""
    rows = -(-max(panels, 1) // 3)
    return (SIZE_SNAPSHOTS[0], SIZE_SNAPSHOTS[1] * rows + 0.7)


def snapshots(data: Panels, count: int = 6) -> Figure:
    """Disk and plate just after each landing, one panel per cycle, same world X axis [Fig. 9]."""
    run = data.main_run
    y1, half = data.y1, 2.0 * data.r
    S, xs = run.states[:count], run.plate_x0[:count]
    fig = new_figure(snapshots_size(len(S)))
    cols = min(max(len(S), 1), 3)
    rows = -(-max(len(S), 1) // cols)
    axes = np.atleast_1d(fig.subplots(rows, cols, sharex=True, sharey=True, squeeze=False).ravel())
    xc = data.s_star[2] if data.s_star is not None else (S[0, 2] if len(S) else 0.0)
    for k, (ax, s, x_plate) in enumerate(zip(axes, S, xs)):
        draw_plate(ax, x_plate, y1, half)
        ax.plot([x_plate], [y1 - 0.014], "^", color="0.25", ms=6, clip_on=False)
        if data.s_star is not None:
            ax.axvline(data.s_star[2], color="k", ls="--", lw=0.8, zorder=1)
            th = data.s_star[0]
            ax.plot([s[2], s[2] - data.r * math.sin(th)], [y1 + data.r, y1 + data.r - data.r * math.cos(th)],
                    color="k", ls=":", lw=1.2, zorder=6)
        draw_disk(ax, s[2], y1 + data.r, s[0], data.r, data.rc)
        ax.set_title(f"k = {k}{' (perturbed start)' if k == 0 and data.perturbed is not None else ''}:  "
                     f"\u03b8 = {math.degrees(s[0]):.3f}\u00b0,  X = {_mm(s[2])}", fontsize=9.5)
        ax.set_aspect("equal")
    for ax in axes[len(S):]:
        ax.set_visible(False)
    for ax in axes[-cols:]:
        ax.set_xlabel("world X (m)")
    for ax in axes[::cols]:
        ax.set_ylabel("height (m)")
    axes[0].set_xlim(xc - 2.2 * data.r, xc + 2.2 * data.r)
    axes[0].set_ylim(y1 - 0.02, y1 + 2 * data.r + 0.01)
    fig.suptitle("Just after each landing [cf. Fig. 9]: disk (red dot = centre of mass, blue line = inclination),\n"
                 "plate (grey bar, \u25b2 = stage position Xs); dashed: X*, dotted: the inclination \u03b8*")
    return fig


def plate(data: Panels, count: int = 8) -> Figure:
    """Plate trajectory Xs(t), Ys(t) over cycles and its path per cycle settling to one [Fig. 10]."""
    run = data.main_run
    st = data.track.first(count)
    fig = new_figure(SIZE_PLATE)
    boxed = bool(data.limits)
    gs = fig.add_gridspec(2, 3 if boxed else 2, width_ratios=(1.7, 1, 0.95) if boxed else (1.7, 1))
    ax_x, ax_y = fig.add_subplot(gs[0, 0]), fig.add_subplot(gs[1, 0])
    ax_p = fig.add_subplot(gs[:, 1])
    ax_y.sharex(ax_x)
    for ax in (ax_x, ax_y):
        shade_phases(ax, st.spans, labels=ax is ax_x)
        for t0 in st.starts[1:-1]:
            ax.axvline(t0, color="k", lw=0.6, ls=":")
    ax_x.plot(st.t, 1e3 * st.plate_x, color=RUN_COLOURS[0], label="plate Xs(t)")
    ax_y.plot(st.t, st.plate_y, color=RUN_COLOURS[0], label="plate Ys(t)")
    ax_y.plot(st.t, st.centre_y - data.r, color=RUN_COLOURS[1], lw=1, alpha=0.7,
              label="disk's lowest point")
    ax_x.set_ylabel("Xs (mm, world)")
    ax_y.set_ylabel("height (m, world)")
    ax_y.set_xlabel("time t (s); dotted lines: landings (cycle starts)")
    ax_x.set_title(f"plate horizontal position, {plural(len(st.spans), 'cycle')}")
    ax_y.set_title("plate height (and the disk in flight)")
    ax_x.legend(loc="lower right", ncols=2)
    ax_y.legend(loc="upper right")
    cmap = matplotlib.colormaps["viridis"]
    n = max(len(st.spans), 1)
    for k in range(len(st.spans)):
        m = st.k == k
        ax_p.plot(1e3 * (st.plate_x[m] - st.plate_x[m][0]), 1e3 * (st.plate_y[m] - data.y1),
                  color=cmap(k / max(n - 1, 1)), lw=2.2 if k == n - 1 else 1.2, label=f"cycle {k + 1}")
    ax_p.set_xlabel("Xs \u2212 Xs(cycle start) (mm)")
    ax_p.set_ylabel("Ys \u2212 y1 (mm)")
    ax_p.set_title("plate path of each cycle, in its own frame\n(one curve once the state has converged)")
    ax_p.legend(loc="best", ncols=2)
    if boxed:
        ax_t = fig.add_subplot(gs[:, 2])
        ax_t.set_axis_off()
        _limits_box(ax_t, data)
    label = "perturbed start" if data.perturbed is not None else "problem's initial state"
    fig.suptitle(f"Plate (stage) trajectory over {plural(len(st.spans), 'cycle')} from the {label} [cf. Fig. 10]\n"
                 f"{data.loop}{stop_note(run)}")
    return fig


def _limits_box(ax, data: Panels):
    """The stage's peaks beside their limits (the active ones in red) and what binds at the optimum, as the text
    of its own panel ``ax`` (beside the curves, never over them)."""
    lines = ["stage peaks / limits"] + [f" {ln}" for ln in data.limits]
    if data.binding:
        lines += ["", "active at the optimum"]
        for b in data.binding[:6]:
            lines += textwrap.wrap(b, 34, initial_indent=" ", subsequent_indent="   ")
    colour = "#c2401f" if any("ACTIVE" in ln for ln in data.limits) else "0.15"
    return ax.text(0.0, 1.0, "\n".join(lines), transform=ax.transAxes, fontsize=LIMITS_FONT, va="top", ha="left",
                   color=colour, family="monospace", linespacing=1.35)


def cycle(data: Panels) -> Figure:
    """One designed cycle in time: plate, theta, normal force and friction ratio with their limits."""
    tr = rec = data.orbit
    n_min = data.n_min * data.m * data.g
    t_roll = rec.t_roll
    t_lo, t_hop, t_end = t_roll + rec.t_liftoff, t_roll + rec.t_hop, float(tr.t[-1])
    spans = [(0.0, t_roll, t_lo, t_end)]
    fig = new_figure(SIZE_CYCLE)
    gs = fig.add_gridspec(6, 2, width_ratios=(1.35, 1))
    a_pl, a_th = fig.add_subplot(gs[0:3, 0]), fig.add_subplot(gs[3:6, 0])
    a_N, a_f, a_z = fig.add_subplot(gs[0:2, 1]), fig.add_subplot(gs[2:4, 1]), fig.add_subplot(gs[4:6, 1])
    a_th.sharex(a_pl)
    a_f.sharex(a_N)
    events = ((t_roll, "roll ends / hop starts", "-."), (t_lo, "lift-off", "-"), (t_hop, "plate's hop ends", "--"),
              (t_end, "landing", ":"))
    for ax in (a_pl, a_th, a_N, a_f):
        shade_phases(ax, spans, labels=ax is a_pl)
        for t, lab, ls in events:
            ax.axvline(t, color="k", lw=0.9, ls=ls, label=lab if ax is a_th else None)
    a_pl.plot(tr.t, 1e3 * tr.plate_x, color=RUN_COLOURS[0], label="plate Xs \u2212 Xs(0)")
    a_pl.plot(tr.t, 1e3 * tr.plate_y, color=RUN_COLOURS[1], label="plate Ys \u2212 y1")
    a_pl.set_ylabel("plate displacement (mm)")
    a_pl.set_title("plate motion over the cycle")
    a_pl.legend(loc="upper right", ncols=2)
    a_th.plot(tr.t, deg(tr.theta), color=RUN_COLOURS[2], label="\u03b8(t)")
    a_th.axhline(deg(data.s_star[0]), color="0.4", lw=0.8, ls="--", label=f"\u03b8* = {deg(data.s_star[0]):.3g}\u00b0")
    a_th.set_ylabel("\u03b8 (deg)")
    a_th.set_xlabel("time from the landing (s)")
    a_th.set_title("object inclination")
    a_th.legend(loc="lower right", fontsize=7.5, ncols=2)
    contact = tr.contact
    tc, N, f = tr.t[contact], tr.normal[contact], tr.friction[contact]
    a_N.plot(tc, N, color=RUN_COLOURS[0], label="normal force N")
    a_N.axhline(n_min, color="#c2401f", ls="--", lw=1,
                label=f"n_min = {data.n_min:g} m g = {n_min:.3g} N")
    a_N.axhline(0, color="k", lw=0.8)
    a_N.set_ylabel("N (N)")
    a_N.set_title(f"contact: normal force (min {rec.min_normal_force:.3g} N)")
    a_N.legend(loc="upper left")
    ok = N >= n_min
    ratio = np.abs(f) / np.where(N > 0, N, np.nan)
    mu = data.mu
    a_f.plot(tc, np.where(ok, ratio, np.nan), color=RUN_COLOURS[0], label="|f|/N where N \u2265 n_min (checked)")
    a_f.plot(tc, np.where(~ok, ratio, np.nan), color="0.45", ls=":", lw=1.8, label="|f|/N where N < n_min (not checked)")
    a_f.axhline(mu, color="#c2401f", ls="--", lw=1, label=f"\u03bc = {mu:g}")
    if data.mu_design is not None and data.mu_design < mu:
        active = any("friction" in b for b in data.binding)
        a_f.axhline(data.mu_design, color="#c2401f", ls=":", lw=1.4 if active else 1,
                    label=f"(1 \u2212 friction margin) \u03bc = {data.mu_design:.3g}" + (": ACTIVE" if active else ""))
    a_f.set_ylim(0, 1.6 * mu)
    a_f.set_ylabel("|f| / N (\u2013)")
    a_f.set_xlim(-0.004, t_lo + 0.012)
    a_f.set_title(f"contact: friction ratio, max {rec.max_friction_ratio:.3g} where checked")
    a_f.legend(loc="upper left", fontsize=7.5)
    _liftoff_zoom(a_z, data, rec, n_min)
    fig.suptitle(f"One designed cycle from s* ({fmt_state(data.s_star)})\nlift-off {1e3 * rec.t_liftoff:.2f} ms "
                 f"into the hop, flight {rec.t_flight:.3f} s, plate return dt3 {rec.dt3:.3f} s")
    return fig


def _liftoff_zoom(ax, data: Panels, rec, n_min: float) -> None:
    """|f|/N in the hop against the time left before lift-off (log scale): where the cone is checked,
    where it is not (N < n_min) and the slip window."""
    mu = data.mu
    left, N, f = rec.zoom_left, rec.zoom_normal, rec.zoom_friction
    ratio = np.abs(f) / np.where(N > 0, N, np.nan)
    ok = N >= n_min
    if rec.slip_window_s > 0:
        ax.axvspan(1e-9, rec.slip_window_s, color="#f4b6b6", lw=0, label=f"slip window {1e6 * rec.slip_window_s:.3g} \u00b5s")
    ax.plot(left, np.where(ok, ratio, np.nan), color=RUN_COLOURS[0], label="checked (N \u2265 n_min)")
    ax.plot(left, np.where(~ok, ratio, np.nan), color="0.45", ls=":", lw=1.8, label="not checked (N < n_min)")
    ax.axvline(rec.t_liftoff - rec.t_nmin, color="0.3", lw=0.9, ls="--",
               label=f"N = n_min, {1e6 * (rec.t_liftoff - rec.t_nmin):.3g} \u00b5s before lift-off")
    ax.axhline(mu, color="#c2401f", ls="--", lw=1, label=f"\u03bc = {mu:g}")
    ax.set_xscale("log")
    ax.set_xlim(rec.t_liftoff, 1e-9)
    ax.set_yscale("log")
    ax.set_ylim(1e-3, 1e2)
    ax.set_ylabel("|f| / N (\u2013)")
    ax.set_xlabel("hop: time left before lift-off (s, log scale)")
    ax.set_title("end of the hop, approaching lift-off (N \u2192 0)")
    ax.legend(loc="upper left", fontsize=7)


__all__ = ["convergence", "snapshots", "snapshots_size", "plate", "cycle", "draw_disk", "draw_plate"]
