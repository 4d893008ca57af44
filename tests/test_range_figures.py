"""The range figures and table of the committed maps show what the map holds (results/paper/range_robust,
results/paper_nominal/range_weak_stage): nothing coloured beyond the boundary drawn, axes in plain words, each
robust point's Monte-Carlo verdict."""

from __future__ import annotations


import pytest

from optcycle.ranges import load_range

from helpers import ROOT

FIGURE_MAPS = [ROOT / "results" / "paper" / "range_robust", ROOT / "results" / "paper_nominal" / "range_weak_stage"]


def _cells(fig):
    from matplotlib.collections import PatchCollection

    ax = fig.axes[0]
    coll = [c for c in ax.collections if isinstance(c, PatchCollection)]
    assert len(coll) == 1
    return ax, [p.get_extents() for p in coll[0].get_paths()]


@pytest.mark.parametrize("folder", FIGURE_MAPS, ids=lambda f: f.name)
def test_range_map_colours_nothing_beyond_the_boundary_it_draws(folder):
    """Every reachable cell lies inside its column's drawn interval: the mid-bracket boundary, or the grid's
    end where the interval reaches it."""
    from optcycle.plots.range import map_figure

    rmap = load_range(folder)
    fig = map_figure(rmap)
    _, boxes = _cells(fig)
    assert len(boxes) == sum(p.verified for p in rmap.points)
    for k, (v, r) in enumerate(zip(rmap.limit_values(), rmap.reach)):
        drawn = [0.5 * (b.verified_deg + b.failed_deg) if b.failed_deg is not None else b.verified_deg
                 for b in (r.lower, r.upper)]
        column = [b for b in boxes if k - 0.5 < 0.5 * (b.x0 + b.x1) < k + 0.5]
        assert column
        inside = [b for b in column if r.interval[0] <= 0.5 * (b.y0 + b.y1) <= r.interval[1]]
        assert max(b.y1 for b in inside) <= drawn[1] + 1e-9 and min(b.y0 for b in inside) >= drawn[0] - 1e-9
        assert max(b.y1 for b in column) <= rmap.theta.stop + 1e-9 and min(b.y0 for b in column) >= \
            rmap.theta.start - 1e-9


@pytest.mark.parametrize("folder", FIGURE_MAPS, ids=lambda f: f.name)
def test_range_map_axes_read_in_plain_words_and_numbers(folder):
    from optcycle.plots.range import map_figure

    rmap = load_range(folder)
    fig = map_figure(rmap)
    fig.canvas.draw()
    ax, cbar = fig.axes[0], fig.axes[1]
    labels = [t.get_text() for t in cbar.yaxis.get_ticklabels() + cbar.yaxis.get_ticklabels(minor=True)]
    shown = [t for t in labels if t]
    assert len(shown) >= 2
    for t in shown:
        float(t)                                              # a plain number: no 10^k, no mathtext
    xlabel = ax.get_xlabel()
    if rmap.limit is None:
        ticks = " ".join(t.get_text() for t in ax.get_xticklabels())
        assert "problem's" not in ticks and f"accel {rmap.problem.limits.accel:g} m/s^2" in ticks
        assert "none swept" in xlabel
    else:
        assert "acceleration limit" in xlabel and f"({rmap.limit.unit})" in xlabel


def test_range_figures_and_table_show_each_robust_verdict():
    """The robust map's figures and terminal table carry every robust point's Monte-Carlo: the share that
    survives, the median error, its goals met or missed (not range.csv alone)."""
    from optcycle.plots.range import map_figure, radius_figure
    from optcycle.report import range_table

    rmap = load_range(ROOT / "results" / "paper" / "range_robust")
    robust = [p for p in rmap.points if p.survival is not None]
    assert robust and any(p.goals_met for p in robust) and any(not p.goals_met for p in robust)
    assert all(p.theta_err_deg is not None for p in robust)
    table = range_table(rmap)
    for fig in (map_figure(rmap), radius_figure(rmap)):
        texts = " | ".join(t.get_text() for ax in fig.axes for t in ax.texts)
        legend = " ".join(t.get_text() for ax in fig.axes if ax.get_legend() for t in ax.get_legend().get_texts())
        assert "goals met" in legend and "goals MISSED" in legend
        for p in robust:
            words = f"{100 * p.survival:.3g} %, {p.theta_err_deg:.2g}\u00b0, goals {'met' if p.goals_met else 'MISSED'}"
            assert words in texts, words
    rows = {line.split()[0]: line for line in table.splitlines() if line.strip().startswith(("+", "-"))
            and line.split()[0][1:2].isdigit()}
    for p in robust:
        row = rows[f"{p.theta_deg:+.2f}"]
        assert f"[{100 * p.survival:.3g} %, {p.theta_err_deg:.2g} deg, {'met' if p.goals_met else 'MISSED'}]" in row
