"""Stability figures: phase portraits, the Poincare map with its slope, Floquet multipliers.

All sampled with the event-located simulator from the result's fixed point, plate and gain
(closed loop when the result has a feedback law; :mod:`.compute` runs them); the slopes and
multipliers drawn beside the samples are the result's monodromy (the NLP's, verified against
finite differences). These functions only draw.
"""

from __future__ import annotations

import math

import numpy as np
from matplotlib.figure import Figure

from .common import RUN_COLOURS, deg, fmt_state, new_figure
from .panels import Panels, Portrait

SIZE_PORTRAIT = (12.0, 5.6)
SIZE_POINCARE = (11.0, 5.2)
SIZE_MULTIPLIERS = (12.0, 7.2)
PALETTE = ("#1f5fa8", "#6aa5e0", "#e08a6a", "#c2401f")


def _portrait(ax, portrait: Portrait, unit: str) -> None:
    for start, c in zip(portrait.starts, PALETTE):
        n = len(start.points) - 1
        for j in range(n):
            x, y = start.xy[start.cycle == j].T
            ax.plot(x, y, color=c, lw=1.1, label=f"start {start.offset:+g} {unit}" + (f", stopped after {n}"
                                                                                     if start.stopped else "")
                    if j == 0 else None)
            ax.plot([x[-1], start.points[j + 1, 0]], [y[-1], start.points[j + 1, 1]], color=c, lw=0.8,
                    ls=":")                                                    # the collision jump
        ax.plot(start.points[:, 0], start.points[:, 1], "o", color=c, ms=4, mec="k", mew=0.5, zorder=5)
    ax.plot(*portrait.fixed, "*", color="gold", mec="k", ms=15, zorder=6, label="fixed point s*")
    ax.plot([], [], "o", color="0.6", mec="k", mew=0.5, label="section points s[k] (after landing)")
    ax.plot([], [], ":", color="0.3", label="landing collision (jump)")


def phase_portrait(data: Panels) -> Figure:
    """(theta, dtheta) and (X, dX/dt) trajectories from perturbed starts, continuous per cycle [Figs. 11, 12]."""
    n = data.portrait_cycles
    fig = new_figure(SIZE_PORTRAIT)
    a_t, a_x = fig.subplots(1, 2)
    _portrait(a_t, data.portrait_theta, "deg")
    a_t.set_xlabel("\u03b8 (deg)")
    a_t.set_ylabel("d\u03b8/dt (deg/s)")
    a_t.set_title("inclination, starts \u03b8* \u00b1 1, 2 deg [cf. Fig. 11]")
    a_t.legend(loc="lower right", fontsize=7.5)
    _portrait(a_x, data.portrait_x, "mm")
    a_x.set_xlabel("X: disk centre (contact point in contact), world (mm)")
    a_x.set_ylabel("dX/dt (m/s)")
    a_x.set_title("position, starts X* \u00b1 2, 4 mm [cf. Fig. 12]")
    a_x.legend(loc="upper right", fontsize=7.5)
    if data.neutral:
        a_x.text(0.02, 0.02, "open loop: X is neutral, each start keeps its offset", transform=a_x.transAxes,
                 fontsize=8)
    fig.suptitle(f"Phase portraits from perturbed starts, {n} cycles each ({data.loop}); "
                 f"s* = ({fmt_state(data.s_star)})")
    return fig


def poincare(data: Panels) -> Figure:
    """theta[k+1] vs theta[k] and X[k+1] vs X[k] around s*, the identity and the slope at s* [Figs. 13, 14]."""
    M = data.monodromy
    fig = new_figure(SIZE_POINCARE)
    axes = fig.subplots(1, 2)
    run = data.perturbed
    specs = {0: (deg, "\u03b8", "deg", "[cf. Fig. 13]"), 2: (lambda x: 1e3 * np.asarray(x), "X", "mm", "[cf. Fig. 14]")}
    for ax, sl in zip(axes, data.poincare):
        i, c, span = sl.index, sl.centre, sl.span
        conv, name, unit, ref = specs[i]
        lim = (conv(c - span), conv(c + span))
        ax.plot(lim, lim, color="0.5", lw=1, ls="--", label=f"identity {name}[k+1] = {name}[k]")
        ax.plot(conv(sl.values), conv(sl.next), "o-", color=RUN_COLOURS[0], ms=4,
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
    if data.neutral:
        axes[1].text(0.98, 0.03, "open loop: X is neutral (slope 1, translation invariance)",
                     transform=axes[1].transAxes, ha="right", fontsize=8)
    fig.suptitle(f"Poincar\u00e9 map around the fixed point, sampled with the simulator [cf. Figs. 13, 14]\n"
                 f"{data.loop}, spectral radius {data.rho:.4g}")
    return fig


def _zlist(z) -> str:
    return ", ".join(f"{w.real:.3g}" if abs(w.imag) < 1e-12 else f"{w.real:.3g}{w.imag:+.3g}j" for w in z)


def _plane(ax, sets, reach: float, circles, annotate: bool = True, centre: complex = 0j) -> None:
    """Multiplier sets on the complex plane within |Re|, |Im| <= reach of ``centre``; larger ones clipped to
    the edge (annotated when ``annotate``)."""
    phi = np.linspace(0, 2 * np.pi, 721)
    for rad, style, label in circles:
        ax.plot(rad * np.cos(phi), rad * np.sin(phi), label=label, **style)
    for z, style, label in sets:
        z = np.asarray(z, complex)
        inside = (np.abs(z.real - centre.real) <= reach) & (np.abs(z.imag - centre.imag) <= reach)
        ax.plot(z.real[inside], z.imag[inside], style["m"], color=style["c"], ms=style["ms"], mew=1.6,
                mfc=style.get("mfc", style["c"]), label=label, zorder=style.get("z", 4))
        for w in (z[~inside] if annotate else ()):
            u = w / max(abs(w.real), abs(w.imag)) * reach * 0.97
            ax.annotate(f"{_zlist([w])} (off scale)", xy=(u.real, u.imag), xytext=(u.real * 0.6, u.imag * 0.6 + 0.15 * reach),
                        color=style["c"], fontsize=8.5, ha="center", arrowprops={"arrowstyle": "->", "color": style["c"]})
    ax.axhline(0, color="0.6", lw=0.6)
    ax.axvline(0, color="0.6", lw=0.6)
    ax.set_xlim(centre.real - reach, centre.real + reach)
    ax.set_ylim(centre.imag - reach, centre.imag + reach)
    ax.set_aspect("equal")
    ax.set_xlabel("Re z")
    ax.set_ylabel("Im z")


def zoom_window(z, neutral: bool = False, near: float = 0.25) -> tuple[complex, float]:
    """Centre and half-width of the zoom on the designed multipliers ``z``: the largest one (the neutral 1 of
    an open loop aside) and those within ``near`` of it, with a margin."""
    z = np.asarray(z, complex)
    if neutral:
        z = z[np.abs(z - 1) > 1e-6] if np.any(np.abs(z - 1) > 1e-6) else z
    if not z.size:
        return 0j, 0.1
    z0 = z[np.argmax(np.abs(z))]
    group = z[np.abs(z - z0) <= near]
    lo, hi = complex(group.real.min(), group.imag.min()), complex(group.real.max(), group.imag.max())
    centre = 0.5 * (lo + hi)
    half = 0.5 * max(hi.real - lo.real, hi.imag - lo.imag)
    return complex(centre), float(max(1.4 * half, 0.08 * max(abs(z0), 0.1)))


def multipliers(data: Panels, reach: float = 1.6) -> Figure:
    """Floquet multipliers in the complex plane with the unit circle; the hand-tuned plate for comparison."""
    fig = new_figure(SIZE_MULTIPLIERS)
    a_full, a_zoom = fig.subplots(1, 2)
    circles = [(1.0, {"color": "k", "lw": 1.2}, "unit circle |z| = 1")]
    if data.neutral:
        b = data.bound
        circles.append((b, {"color": "0.4", "ls": "--", "lw": 1},
                        f"open-loop bound |z| = |cos \u03b8*| = {b:.4f} (\u03c1 cannot be smaller)"))
    z_nlp, z_fd = data.z_nlp, data.z_fd
    sets = [(z_nlp, {"m": "o", "c": RUN_COLOURS[0], "ms": 8, "z": 5},
             f"designed ({data.loop}), NLP: {_zlist(z_nlp)}"),
            (z_fd, {"m": "+", "c": "#4db8ff", "ms": 13, "z": 6}, "designed, simulator finite differences")]
    hand = data.hand
    if hand.z is None:
        a_full.plot([], [], "x", color=RUN_COLOURS[1], label="problem's hand-tuned plate: no open-loop fixed point "
                    f"found near \u03b8 = {data.target_theta_deg:g}\u00b0")
    else:
        z = hand.z
        others = [abs(w) for w in z if abs(w - 1) > 1e-6]
        rho = max(others) if others else 1.0
        sets.append((z, {"m": "x", "c": RUN_COLOURS[1], "ms": 10},
                     f"problem's hand-tuned plate, open loop (\u03b8* = {math.degrees(hand.theta_star):.3g}\u00b0): "
                     f"{_zlist(z)}; \u03c1 = {rho:.3g}{' (unstable)' if rho > 1 else ''}"))
    centre, zoom = zoom_window(z_nlp, neutral=data.neutral)
    _plane(a_full, sets, reach, circles)
    rho_circle = [] if data.rho is None else [(data.rho, {"color": RUN_COLOURS[0], "ls": ":", "lw": 1},
                                                f"|z| = \u03c1 = {data.rho:.4g}")]
    _plane(a_zoom, sets, zoom, circles + rho_circle, annotate=False, centre=centre)
    if rho_circle:
        a_zoom.legend(handles=a_zoom.get_lines()[len(circles):len(circles) + 1], loc="upper left", fontsize=8)
    a_full.set_title("the whole unit disk")
    a_zoom.set_title("zoom on the largest designed multipliers (they set \u03c1)")
    handles, labels = a_full.get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", fontsize=8.5, ncols=1)
    fig.suptitle(f"Floquet multipliers of the cycle map, {data.name} ({data.model} model); "
                 "open loop the position multiplier is exactly 1 (translation invariance)")
    return fig


__all__ = ["phase_portrait", "poincare", "multipliers", "zoom_window", "SIZE_PORTRAIT", "SIZE_POINCARE", "SIZE_MULTIPLIERS"]
