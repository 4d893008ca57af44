"""``transition.png``: a transition or start-up over the cycles, from ``transition.json`` alone: ``theta[k]``
and ``X[k]`` (the plan, the simulator's noise-free run of it, the Monte-Carlo's runs), and the plate
parameters of every cycle (the start design's before the plan, the end design's after it)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..transitionfile import Transition
from .common import RUN_COLOURS, deg, new_figure, save

LEAD = 3
"""Cycles of the start design drawn before the plan."""


def write(tr: Transition, out_dir: str | Path, svg: bool = False) -> list[Path]:
    """Draw ``transition.png`` (and ``.svg``) into ``out_dir``; returns the paths."""
    fig = new_figure((9.0, 9.0))
    ax_th, ax_x, ax_t, ax_d = fig.subplots(4, 1, sharex=True)
    N, v, mc = tr.cycles, tr.verification, tr.monte_carlo
    plan = tr.plan_states()
    k_plan = np.arange(N + 1)
    if mc is not None:
        for th, X in zip(mc.theta, mc.X):
            k = np.arange(len(th)) - mc.pre
            ax_th.plot(k, deg(th), color="0.75", lw=0.6)
            ax_x.plot(k, 1e3 * np.asarray(X), color="0.75", lw=0.6)
    S = np.asarray(v.states)
    if S.size:
        k = np.arange(len(S)) - v.pre
        ax_th.plot(k, deg(S[:, 0]), color=RUN_COLOURS[0], lw=1.2, label="simulator, noise-free")
        ax_x.plot(k, 1e3 * S[:, 2], color=RUN_COLOURS[0], lw=1.2)
    ax_th.plot(k_plan, deg(plan[:, 0]), "o", ms=4, color=RUN_COLOURS[1], label="plan (multi-cycle NLP)")
    ax_x.plot(k_plan, 1e3 * plan[:, 2], "o", ms=4, color=RUN_COLOURS[1])
    for r, ls in ((tr.start, ":"), (tr.end, "--")):
        if r is not None:
            ax_th.axhline(r.theta_deg, color="k", ls=ls, lw=0.8)
            ax_x.axhline(1e3 * r.origin, color="k", ls=ls, lw=0.8)
    if mc is not None:
        ax_th.plot([], [], color="0.75", label=f"Monte-Carlo, {mc.runs} runs: {100 * mc.share:.3g} % reach the end cycle")
    ax_th.set_ylabel("theta [deg]")
    ax_x.set_ylabel("X [mm]")
    ax_th.legend(fontsize=7, loc="best")
    names = list(tr.plan[0].plate)
    before = [] if tr.start is None else [tr.start.plate_params()] * LEAD
    plates = before + tr.plates() + [tr.end.plate_params()] * (v.settle if S.size else LEAD)
    k = np.arange(len(plates)) - len(before)
    for ax, keys, scale, unit in ((ax_t, ("dt1", "dt2"), 1e3, "ms"), (ax_d, ("dx1", "dx2", "dy2", "xv"), 1e3, "mm")):
        for i, key in enumerate(n for n in keys if n in names):
            ax.step(k, [scale * p[key] for p in plates], where="post", color=RUN_COLOURS[i % len(RUN_COLOURS)],
                    label=key)
        ax.set_ylabel(f"plate [{unit}]")
        ax.legend(fontsize=7, ncol=4, loc="best")
    for ax in (ax_th, ax_x, ax_t, ax_d):
        ax.axvspan(0, N, color="#fbd9b0", alpha=0.35, lw=0)
        ax.grid(alpha=0.3)
    ax_d.set_xlabel("cycle k (the plan is shaded; before it the start design, after it the end design's law)")
    ax_d.set_xlim(-LEAD - 0.5 if tr.start is not None else -0.5, N + (v.settle if S.size else LEAD) + 0.5)
    what = ("from theta {:.3g} deg at rest".format(np.degrees(tr.start_state["theta"])) if tr.start is None
            else f"from {tr.start.theta_deg:.3g} deg, X {tr.start.origin:g} m")
    fig.suptitle(f"{tr.name} ({tr.model}): {tr.kind} {what} to {tr.end.theta_deg:.3g} deg, X {tr.end.origin:g} m "
                 f"in {N} cycles ({tr.solver['status']}; verification {'passed' if v.passed else 'FAILED'})", fontsize=9)
    return save(fig, Path(out_dir), "transition", svg)


__all__ = ["write"]
