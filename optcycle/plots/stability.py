"""Stability figures: phase portraits, the Poincare map with its slope, Floquet multipliers.

All sampled with the event-located simulator from the result's fixed point, plate and gain
(closed loop when the result has a feedback law); the slopes and multipliers drawn beside the
samples are the result's monodromy (the NLP's, verified against finite differences).
"""

from __future__ import annotations

import math

import numpy as np
from matplotlib.figure import Figure

from ..analysis import AnalysisError, fd_jacobian, find_fixed_point, multipliers as eigs
from ..simulator import PhaseError
from .common import RUN_COLOURS, PlotData, deg, fmt_state, new_figure

SIZE_PORTRAIT = (12.0, 5.6)
SIZE_POINCARE = (11.0, 5.2)
SIZE_MULTIPLIERS = (12.0, 7.2)
OFFSETS_THETA_DEG = (-2.0, -1.0, 1.0, 2.0)
OFFSETS_X_MM = (-4.0, -2.0, 2.0, 4.0)
PALETTE = ("#1f5fa8", "#6aa5e0", "#e08a6a", "#c2401f")


def _xdot(tr) -> np.ndarray:
    """Horizontal speed of the disk's centre (the contact point in contact), per phase, m/s."""
    v = np.empty_like(tr.t)
    for ph in np.unique(tr.phase):
        m = tr.phase == ph
        if m.sum() > 1:
            v[m] = np.gradient(tr.centre_x[m], tr.t[m])
    return v


def _portrait(ax, data: PlotData, offsets, index: int, cycles: int, to_xy, unit: str) -> None:
    for off, c in zip(offsets, PALETTE):
        s0 = data.s_star.copy()
        s0[index] += math.radians(off) if index == 0 else 1e-3 * off
        run = data.run(s0, cycles)
        for j, rec in enumerate(run.records):
            x, y = to_xy(rec.trace, rec)
            ax.plot(x, y, color=c, lw=1.1, label=f"start {off:+g} {unit}" + (f", stopped after {len(run.records)}"
                                                                             if run.stopped else "")
                    if j == 0 else None)
            (x1, y1), (x2, y2) = (x[-1], y[-1]), to_xy(None, rec)
            ax.plot([x1, x2], [y1, y2], color=c, lw=0.8, ls=":")          # the collision jump
        S = run.states
        pts = np.array([to_xy(None, None, s) for s in S])
        ax.plot(pts[:, 0], pts[:, 1], "o", color=c, ms=4, mec="k", mew=0.5, zorder=5)
    fp = to_xy(None, None, data.s_star)
    ax.plot(*fp, "*", color="gold", mec="k", ms=15, zorder=6, label="fixed point s*")
    ax.plot([], [], "o", color="0.6", mec="k", mew=0.5, label="section points s[k] (after landing)")
    ax.plot([], [], ":", color="0.3", label="landing collision (jump)")


def phase_portrait(data: PlotData, cycles: int = 4) -> Figure:
    """(theta, dtheta) and (X, dX/dt) trajectories from perturbed starts, continuous per cycle [Figs. 11, 12]."""
    n = min(cycles, data.cycles)
    fig = new_figure(SIZE_PORTRAIT)
    a_t, a_x = fig.subplots(1, 2)

    def theta_xy(tr, rec, s=None):
        if tr is not None:
            return deg(tr.theta), deg(tr.dtheta)
        s = rec.s1 if s is None else s
        return deg(s[0]), deg(s[1])

    def x_xy(tr, rec, s=None):
        if tr is not None:
            return 1e3 * (data.origin + tr.centre_x), _xdot(tr)
        s = rec.s1 + np.array([0.0, 0.0, data.origin]) if s is None else s
        r = data.problem.object.r
        return 1e3 * s[2], r * s[1]                       # contact point after landing: plate at rest

    _portrait(a_t, data, OFFSETS_THETA_DEG, 0, n, theta_xy, "deg")
    a_t.set_xlabel("\u03b8 (deg)")
    a_t.set_ylabel("d\u03b8/dt (deg/s)")
    a_t.set_title("inclination, starts \u03b8* \u00b1 1, 2 deg [cf. Fig. 11]")
    a_t.legend(loc="lower right", fontsize=7.5)
    _portrait(a_x, data, OFFSETS_X_MM, 2, n, x_xy, "mm")
    a_x.set_xlabel("X: disk centre (contact point in contact), world (mm)")
    a_x.set_ylabel("dX/dt (m/s)")
    a_x.set_title("position, starts X* \u00b1 2, 4 mm [cf. Fig. 12]")
    a_x.legend(loc="upper right", fontsize=7.5)
    if data.law is None:
        a_x.text(0.02, 0.02, "open loop: X is neutral, each start keeps its offset", transform=a_x.transAxes,
                 fontsize=8)
    fig.suptitle(f"Phase portraits from perturbed starts, {n} cycles each ({data.loop_name()}); "
                 f"s* = ({fmt_state(data.s_star)})")
    return fig


def _sample(data: PlotData, index: int, values: np.ndarray) -> np.ndarray:
    out = np.full(values.size, np.nan)
    for i, v in enumerate(values):
        s = data.s_star.copy()
        s[index] = v
        try:
            out[i] = data.step(s)[index]
        except PhaseError:
            pass
    return out


def poincare(data: PlotData, samples: int = 21, span_deg: float = 3.0, span_mm: float = 5.0) -> Figure:
    """theta[k+1] vs theta[k] and X[k+1] vs X[k] around s*, the identity and the slope at s* [Figs. 13, 14]."""
    M = np.asarray(data.result.monodromy)
    fig = new_figure(SIZE_POINCARE)
    axes = fig.subplots(1, 2)
    run = data.perturbed
    specs = ((0, math.radians(span_deg), deg, "\u03b8", "deg", "[cf. Fig. 13]"),
             (2, 1e-3 * span_mm, lambda x: 1e3 * np.asarray(x), "X", "mm", "[cf. Fig. 14]"))
    for ax, (i, span, conv, name, unit, ref) in zip(axes, specs):
        c = data.s_star[i]
        v = np.linspace(c - span, c + span, samples)
        nxt = _sample(data, i, v)
        lim = (conv(c - span), conv(c + span))
        ax.plot(lim, lim, color="0.5", lw=1, ls="--", label=f"identity {name}[k+1] = {name}[k]")
        ax.plot(conv(v), conv(nxt), "o-", color=RUN_COLOURS[0], ms=4,
                label="simulated map (other states at s*)")
        slope = M[i, i]
        ax.plot(lim, conv(c) + slope * (np.array(lim) - conv(c)), color=RUN_COLOURS[1], lw=1.6,
                label=f"slope at s* (monodromy M[{name},{name}]) = {slope:.4g}")
        if run is not None and len(run.states) > 1:
            S = run.states
            ax.plot(conv(S[:-1, i]), conv(S[1:, i]), "s", color=RUN_COLOURS[2], ms=5, mfc="none", mew=1.3,
                    label="perturbed run (s[k], s[k+1]), all states free")
        ax.plot(conv(c), conv(c), "*", color="gold", mec="k", ms=15, zorder=6,
                label=f"fixed point {name}* = {float(conv(c)):.4g} {unit}")
        ax.set_xlabel(f"{name}[k] ({unit})")
        ax.set_ylabel(f"{name}[k+1] ({unit})")
        ax.set_title(f"Poincar\u00e9 map of {name} {ref}")
        ax.set_xlim(*lim)
        ax.legend(loc="upper left", fontsize=7.5)
    axes[0].text(0.98, 0.03, "the slope is the diagonal entry of M; the multipliers\nare the eigenvalues of the whole "
                 "3 x 3 map", transform=axes[0].transAxes, ha="right", fontsize=8)
    if data.law is None:
        axes[1].text(0.98, 0.03, "open loop: X is neutral (slope 1, translation invariance)",
                     transform=axes[1].transAxes, ha="right", fontsize=8)
    fig.suptitle(f"Poincar\u00e9 map around the fixed point, sampled with the simulator [cf. Figs. 13, 14]\n"
                 f"{data.loop_name()}, spectral radius {data.result.spectral_radius:.4g}")
    return fig


def hand_tuned(data: PlotData):
    """Open-loop fixed point and FD multipliers of the problem's own (hand-tuned) plate; None if none."""
    pb = data.problem
    own = data.sim.cycle.plate(pb.plate.values())
    try:
        fp = find_fixed_point(data.sim, own, (pb.target.theta, 0.0, 0.0))
        return fp, eigs(fd_jacobian(data.sim, fp.s, own))
    except (AnalysisError, PhaseError) as exc:
        return str(exc), None


def _zlist(z) -> str:
    return ", ".join(f"{w.real:.3g}" if abs(w.imag) < 1e-12 else f"{w.real:.3g}{w.imag:+.3g}j" for w in z)


def _plane(ax, sets, reach: float, circles, annotate: bool = True) -> None:
    """Multiplier sets on the complex plane within |Re|, |Im| <= reach; larger ones clipped to the edge."""
    phi = np.linspace(0, 2 * np.pi, 721)
    for rad, style, label in circles:
        ax.plot(rad * np.cos(phi), rad * np.sin(phi), label=label, **style)
    for z, style, label in sets:
        z = np.asarray(z, complex)
        inside = (np.abs(z.real) <= reach) & (np.abs(z.imag) <= reach)
        ax.plot(z.real[inside], z.imag[inside], style["m"], color=style["c"], ms=style["ms"], mew=1.6,
                mfc=style.get("mfc", style["c"]), label=label, zorder=style.get("z", 4))
        for w in (z[~inside] if annotate else ()):
            u = w / max(abs(w.real), abs(w.imag)) * reach * 0.97
            ax.annotate(f"{_zlist([w])} (off scale)", xy=(u.real, u.imag), xytext=(u.real * 0.6, u.imag * 0.6 + 0.15 * reach),
                        color=style["c"], fontsize=8.5, ha="center", arrowprops={"arrowstyle": "->", "color": style["c"]})
    ax.axhline(0, color="0.6", lw=0.6)
    ax.axvline(0, color="0.6", lw=0.6)
    ax.set_xlim(-reach, reach)
    ax.set_ylim(-reach, reach)
    ax.set_aspect("equal")
    ax.set_xlabel("Re z")
    ax.set_ylabel("Im z")


def multipliers(data: PlotData, reach: float = 1.6) -> Figure:
    """Floquet multipliers in the complex plane with the unit circle; the hand-tuned plate for comparison."""
    res = data.result
    fig = new_figure(SIZE_MULTIPLIERS)
    a_full, a_zoom = fig.subplots(1, 2)
    circles = [(1.0, {"color": "k", "lw": 1.2}, "unit circle |z| = 1")]
    if data.law is None:
        b = res.bound.get("abs_cos_theta", res.bound.get("sqrt_abs_det"))
        circles.append((b, {"color": "0.4", "ls": "--", "lw": 1},
                        f"open-loop bound |z| = |cos \u03b8*| = {b:.4f} (\u03c1 cannot be smaller)"))
    z_nlp = res.multiplier_array()
    z_fd = np.array([z.value() for z in res.verification.fd_multipliers])
    sets = [(z_nlp, {"m": "o", "c": RUN_COLOURS[0], "ms": 8, "z": 5},
             f"designed ({data.loop_name()}), NLP: {_zlist(z_nlp)}"),
            (z_fd, {"m": "+", "c": "#4db8ff", "ms": 13, "z": 6}, "designed, simulator finite differences")]
    fp, z = hand_tuned(data)
    if z is None:
        a_full.plot([], [], "x", color=RUN_COLOURS[1], label="problem's hand-tuned plate: no open-loop fixed point "
                    f"found near \u03b8 = {data.problem.target.theta_deg:g}\u00b0")
    else:
        others = [abs(w) for w in z if abs(w - 1) > 1e-6]
        rho = max(others) if others else 1.0
        sets.append((z, {"m": "x", "c": RUN_COLOURS[1], "ms": 10},
                     f"problem's hand-tuned plate, open loop (\u03b8* = {math.degrees(fp.s[0]):.3g}\u00b0): "
                     f"{_zlist(z)}; \u03c1 = {rho:.3g}{' (unstable)' if rho > 1 else ''}"))
    small = [abs(w) for zs, _, _ in sets for w in zs if abs(w) < 0.5]
    zoom = float(np.clip(1.4 * max(small, default=0.1), 0.02, 0.5))
    _plane(a_full, sets, reach, circles)
    _plane(a_zoom, sets, zoom, [c for c in circles if c[0] <= zoom], annotate=False)
    a_full.set_title("the whole unit disk")
    a_zoom.set_title(f"zoom on |z| \u2264 {zoom:.2g} (larger multipliers: left)")
    handles, labels = a_full.get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", fontsize=8.5, ncols=1)
    fig.suptitle(f"Floquet multipliers of the cycle map, {data.problem.name} ({data.sim.cycle.model} model); "
                 "open loop the position multiplier is exactly 1 (translation invariance)")
    return fig


__all__ = ["phase_portrait", "poincare", "multipliers", "hand_tuned"]
