"""Figures of the committed paper design (results/paper/cycle.json) and of a plain simulation.

Each figure is written once on a short run (4 cycles) and checked to be a valid, non-empty PNG
of exactly ``figsize * DPI`` pixels; the GIF has several frames; ``optcycle plot`` writes them
all and rejects bad input with exit 2 and one line. The simulations behind the figures run once
(each distinct cycle simulated once) and the figures can be drawn from saved panels alone.
"""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from optcycle.cli import main
from optcycle.plots import DPI, FIGURES, NAMES, write_all, write_simulation
from optcycle.plots import Panels, animation, compute_panels, draw_all, figures, stability
from optcycle.plots.common import new_figure
from optcycle.result import load_result

RESULT = Path(__file__).resolve().parents[1] / "results" / "paper" / "cycle.json"
CYCLES = 4

SIZES = {
    "convergence": figures.SIZE_CONVERGENCE,
    "snapshots": figures.snapshots_size(CYCLES + 1),        # one panel per section state s_0 .. s_4
    "plate": figures.SIZE_PLATE,
    "cycle": figures.SIZE_CYCLE,
    "phase_portrait": stability.SIZE_PORTRAIT,
    "poincare": stability.SIZE_POINCARE,
    "multipliers": stability.SIZE_MULTIPLIERS,
}


@pytest.fixture(scope="module")
def result():
    assert RESULT.exists(), f"{RESULT} missing: run `optcycle gallery` (the gallery is committed)"
    return load_result(RESULT)


@pytest.fixture(scope="module")
def written(result, tmp_path_factory):
    out = tmp_path_factory.mktemp("figures")
    return out, write_all(result, out, svg=True, cycles=CYCLES)


def _png_ok(path: Path, figsize) -> None:
    assert path.stat().st_size > 10_000, f"{path.name} is suspiciously small"
    with Image.open(path) as im:
        assert im.format == "PNG"
        assert im.size == (round(figsize[0] * DPI), round(figsize[1] * DPI))
        colours = im.convert("RGB").getcolors(maxcolors=1 << 20)
        assert colours is not None and len(colours) > 50, f"{path.name} looks blank"


def test_write_all_lists_every_file(written):
    out, files = written
    names = {f.name for f in files}
    assert names == {f"{s}.png" for s in FIGURES} | {f"{s}.svg" for s in FIGURES} | {"cycle.gif"}
    assert all(f.parent == out and f.exists() for f in files)


@pytest.mark.parametrize("stem", FIGURES)
def test_figure_is_a_png_of_the_expected_size(written, stem):
    out, _ = written
    _png_ok(out / f"{stem}.png", SIZES[stem])


@pytest.mark.parametrize("stem", FIGURES)
def test_svg_written_on_request(written, stem):
    out, _ = written
    text = (out / f"{stem}.svg").read_text()
    assert "<svg" in text[:2000] and text.rstrip().endswith("</svg>")


def test_gif_is_an_animation_at_least_480_px_wide(written):
    out, _ = written
    gif = out / "cycle.gif"
    assert 0 < gif.stat().st_size < 1_000_000
    with Image.open(gif) as im:
        assert im.format == "GIF"
        assert im.n_frames == animation.FRAMES == 90
        assert im.size == (round(animation.SIZE_GIF[0] * animation.DPI_GIF),
                           round(animation.SIZE_GIF[1] * animation.DPI_GIF))
        assert im.size[0] >= 480


@pytest.fixture(scope="module")
def panels(result):
    return compute_panels(result, cycles=3)


def test_shared_simulations_start_where_the_result_says(result, panels):
    """The perturbed run starts at s* + perturbation and follows the designed (augmented) map's prediction
    M^k (delta, z = 0): a slow robust loop does not converge in 3 cycles, but it goes where the linearisation
    says, to within the nonlinearity of a 2 deg start."""
    S = panels.perturbed.states
    delta = np.array(result.verification.perturbation)
    np.testing.assert_allclose(S[0], result.s_star() + delta)
    M = np.array(result.monodromy)
    d0 = np.r_[delta, np.zeros(len(M) - 3)]

    def size(v):
        return np.linalg.norm(v / panels.scales)
    for k in range(1, 4):
        predicted = (np.linalg.matrix_power(M, k) @ d0)[:3]
        assert size(S[k] - result.s_star() - predicted) < 0.25 * size(delta), k
    assert panels.perturbed.n_cycles == 3
    np.testing.assert_array_equal(panels.initial.states[0], result.problem.initial.vector())
    assert panels.initial.n_cycles == 3


def test_the_orbit_is_the_fixed_point(result, panels):
    """The designed cycle re-simulated from s* lands on s* (the Poincare map's centre sample is that cycle)."""
    for sl in panels.poincare:
        c = list(sl.values).index(sl.centre)
        assert sl.next[c] == pytest.approx(result.s_star()[sl.index], abs=1e-8)
    assert panels.orbit.t_liftoff == pytest.approx(result.events["t_liftoff"], rel=1e-6)


def test_every_cycle_is_simulated_once(result, panels):
    """Figures share their cycles: no (start, plate) pair is simulated twice.

    Distinct cycles: perturbed 3 + initial 3 + orbit 1 + portraits 8 starts x 3 cycles + the Poincare
    samples not shared with them (+-3 deg, +-5 mm) 4 + the hand-tuned fixed point and its finite
    differences; the orbit (twice, as both maps' centre) and the portraits' first cycles (8) are reused."""
    assert panels.portrait_cycles == 3
    assert panels.reused >= 2 + 8
    hand = panels.simulated - (3 + 3 + 1 + 8 * 3 + 4)
    # Newton from the design's s* to the hand-tuned fixed point, then its FD multipliers: 22 cycles at the
    # committed design (2026-12-17); the portraits' 8 shared first cycles simulated again would add 8
    assert 6 < hand <= 24, f"{panels.simulated} cycles simulated, {panels.reused} reused"


def test_poincare_samples_contain_the_portrait_starts(panels):
    th, x = panels.poincare
    starts = {round(math.degrees(v - th.centre), 9) for v in th.values}
    assert {-2.0, -1.0, 0.0, 1.0, 2.0} <= starts
    assert {-4.0, -2.0, 0.0, 2.0, 4.0} <= {round(1e3 * (v - x.centre), 9) for v in x.values}
    assert math.degrees(th.span) == pytest.approx(3.0) and 1e3 * x.span == pytest.approx(5.0)
    assert np.all(np.isfinite(th.next)) and np.all(np.isfinite(x.next))


def test_only_the_requested_figures_are_simulated(result):
    """``cycle`` alone needs one cycle, the animation three; nothing else is simulated."""
    alone = compute_panels(result, only=["cycle"])
    assert alone.simulated == 1 and alone.perturbed is None and alone.hand is None
    gif = compute_panels(result, only=["animation"])
    assert gif.perturbed.n_cycles == animation.CYCLES and gif.track.n_cycles == animation.CYCLES
    assert gif.simulated == animation.CYCLES


def test_panels_round_trip_and_draw_without_the_simulator(panels, tmp_path):
    """Saved panels load back equal, and drawing them imports neither the simulator nor CasADi nor scipy."""
    import subprocess
    import sys

    path = panels.save(tmp_path / "panels.npz")
    back = Panels.load(path)
    assert back.name == panels.name and back.cycles == panels.cycles
    np.testing.assert_array_equal(back.perturbed.states, panels.perturbed.states)
    np.testing.assert_array_equal(back.portrait_x.starts[1].xy, panels.portrait_x.starts[1].xy)
    np.testing.assert_array_equal(back.hand.z, panels.hand.z)
    assert back.poincare[1].index == 2 and back.orbit.slip_window_s == panels.orbit.slip_window_s
    code = ("import sys; from optcycle.plots import Panels, draw_all; "
            f"files = draw_all(Panels.load({str(path)!r}), {str(tmp_path / 'figs')!r}); "
            "heavy = [m for m in ('casadi', 'scipy', 'optcycle.simulator', 'optcycle.result') if m in sys.modules]; "
            "print(len(files), heavy)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         cwd=Path(__file__).resolve().parents[1]).stdout.split(maxsplit=1)
    assert out == [str(len(FIGURES) + 1), "[]\n"]
    with pytest.raises(ValueError, match="computed for .*not for multipliers"):
        draw_all(compute_panels(RESULT, only=["cycle"]), tmp_path / "none", only=["cycle", "multipliers"])
    assert not (tmp_path / "none").exists()


def test_hand_tuned_comparison_is_the_articles_unstable_point(panels):
    """The multipliers figure compares with the article's plate: theta* 4.89 deg, -14.4 (docs/model.md section 7)."""
    z = panels.hand.z
    assert z is not None
    assert math.degrees(panels.hand.theta_star) == pytest.approx(4.89, abs=0.01)
    assert z[0].real == pytest.approx(-14.4, abs=0.1)
    assert min(abs(z - 1)) < 1e-6                           # open loop: the neutral position mode


def test_disk_centre_of_mass_convention():
    """G = C + rc (-sin theta, -cos theta): a disk rolled towards +X (theta > 0) has G behind C."""
    fig = new_figure((2, 2))
    ax = fig.subplots()
    _, line, _, com = figures.draw_disk(ax, 0.0, 0.05, math.radians(30), 0.05, 0.03)
    gx, gy = com.get_data()
    assert gx[0] == pytest.approx(-0.03 * 0.5) and gy[0] == pytest.approx(0.05 - 0.03 * math.cos(math.radians(30)))


def test_write_simulation_of_a_run_that_stops(tmp_path, paper_sim, paper_problem, paper_plate):
    """The article's start diverges (multiplier -14.4) and stops after one cycle: still two figures."""
    run = paper_sim.run(np.array(paper_problem.initial.vector()), paper_plate, 2, trace=True)
    assert run.stopped
    files = write_simulation(paper_problem, run, tmp_path)
    assert [f.name for f in files] == ["convergence.png", "plate.png"]
    _png_ok(files[0], figures.SIZE_CONVERGENCE)
    _png_ok(files[1], figures.SIZE_PLATE)


def test_cli_simulate_writes_figures_unless_told_not_to(tmp_path, capsys):
    assert main(["simulate", "--cycles", "2", "--out", str(tmp_path / "a")]) == 0
    assert "wrote 2 figures" in capsys.readouterr().out
    assert sorted(p.name for p in (tmp_path / "a").iterdir()) == ["convergence.png", "plate.png"]
    assert main(["simulate", "--cycles", "2", "--no-plots", "--out", str(tmp_path / "b"), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["files"] == []
    assert not (tmp_path / "b").exists()


def test_cli_plot_writes_next_to_the_result(tmp_path, capsys, result):
    """``optcycle plot RESULT.json``: default folder is the result's; it prints every file written."""
    copy = tmp_path / "cycle.json"
    shutil.copy(RESULT, copy)
    assert main(["plot", str(copy)]) == 0
    out, err = capsys.readouterr()
    assert err == ""
    for stem in FIGURES:
        assert str(tmp_path / f"{stem}.png") in out
        _png_ok(tmp_path / f"{stem}.png", SIZES[stem] if stem != "snapshots" else figures.snapshots_size(6))
    assert str(tmp_path / "cycle.gif") in out


@pytest.mark.parametrize("content", [None, "not json at all", "[1, 2, 3]", '{"name": "x"}'],
                         ids=["missing", "not-json", "a-list", "missing-keys"])
def test_cli_plot_bad_input_exits_2(tmp_path, capsys, content):
    path = tmp_path / "cycle.json"
    if content is not None:
        path.write_text(content)
    assert main(["plot", str(path), "--out", str(tmp_path / "figs")]) == 2
    out, err = capsys.readouterr()
    assert out == "" and err.startswith("optcycle: error: plot:") and err.count("\n") == 1
    assert "Traceback" not in err
    assert not (tmp_path / "figs").exists()


def test_cli_plot_writes_only_the_named_figures(tmp_path, capsys):
    """``--figures cycle,animation``: those files and no others (and only their cycles are simulated)."""
    assert main(["plot", str(RESULT), "--out", str(tmp_path), "--figures", "cycle, animation", "--json"]) == 0
    files = json.loads(capsys.readouterr().out)["files"]
    assert sorted(Path(f).name for f in files) == ["cycle.gif", "cycle.png"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cycle.gif", "cycle.png"]
    _png_ok(tmp_path / "cycle.png", SIZES["cycle"])


@pytest.mark.parametrize("verb", ["plot", "solve"])
@pytest.mark.parametrize("value", ["cycle,bogus", "", "Cycle"])
def test_cli_unknown_figure_name_exits_2_listing_the_names(tmp_path, capsys, monkeypatch, verb, value):
    """One line on stderr naming the bad name and every allowed one; nothing written, nothing designed (a
    simulator built would raise here)."""
    from optcycle.simulator import Simulator

    def no_simulator(*_args, **_kw):
        raise AssertionError("a simulator was built for a rejected --figures")

    monkeypatch.setattr(Simulator, "__init__", no_simulator)
    args = [verb] + ([str(RESULT)] if verb == "plot" else []) + ["--figures", value, "--out", str(tmp_path / "o")]
    assert main(args) == 2
    out, err = capsys.readouterr()
    assert out == "" and err.count("\n") == 1
    assert err.startswith(f"optcycle: error: {verb}: --figures: unknown figure ")
    assert err.rstrip().endswith("choose from " + ", ".join(NAMES))
    assert not (tmp_path / "o").exists()


def test_cli_solve_writes_only_the_named_figures(tmp_path, capsys):
    assert main(["solve", "--nominal", "--out", str(tmp_path), "--figures", "multipliers", "--json"]) == 0
    files = json.loads(capsys.readouterr().out)["files"]
    assert sorted(Path(f).name for f in files) == ["cycle.json", "multipliers.png"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cycle.json", "multipliers.png"]


def test_each_figure_is_laid_out_once_and_rendered_once_per_format(panels, tmp_path, monkeypatch):
    """PNG and SVG come from the same figure: one layout, one raster render, one vector render."""
    from matplotlib.figure import Figure
    from matplotlib.layout_engine import ConstrainedLayoutEngine

    from optcycle.plots.common import save

    counts = {"layout": 0, "draw": 0}
    execute, draw = ConstrainedLayoutEngine.execute, Figure.draw

    def counted_execute(self, fig):
        counts["layout"] += 1
        return execute(self, fig)

    def counted_draw(self, renderer):
        counts["draw"] += 1
        return draw(self, renderer)
    monkeypatch.setattr(ConstrainedLayoutEngine, "execute", counted_execute)
    monkeypatch.setattr(Figure, "draw", counted_draw)
    files = save(stability.poincare(panels), tmp_path, "poincare", svg=True)
    assert [f.name for f in files] == ["poincare.png", "poincare.svg"]
    assert counts == {"layout": 1, "draw": 2}
    _png_ok(files[0], SIZES["poincare"])


def test_plate_and_cycle_figures_mark_the_limits_and_what_binds(result, panels):
    """plate.png lists the stage's peaks beside their limits (ACTIVE where binding) and the constraints active
    at the optimum by problem-file key; cycle.png draws the friction coefficient the NLP kept the cone with."""
    stage = [c for c in result.verification.checks if c.key in ("limits.speed", "limits.accel", "limits.stroke")]
    assert len(panels.limits) == len(stage) == 9                  # roll, hop, return x speed, accel, stroke
    assert sum("ACTIVE" in line for line in panels.limits) == sum(c.binding for c in stage)
    for c in stage:
        assert any(f"{c.limit:.3g} {c.unit}" in line for line in panels.limits)
    keys = {b.key for b in result.active if b.key}
    assert keys and all(any(f"[{k}]" in line for line in panels.binding) for k in keys)
    # cycle.png's friction panel: a line at the problem's mu = 0.8, above the designed cycle's ratio where
    # checked; the joint NLP's cones hold mu - 3 sd per copy, so no (1 - friction margin) mu line for its design
    # (the committed one: 0.707 > 0.75 mu = 0.6), and the line at 0.6 for a sequential design's
    def levels(p):
        fig = figures.cycle(p)
        ax = next(a for a in fig.axes if a.get_ylabel().startswith("|f| / N"))
        return sorted(ln.get_ydata()[0] for ln in ax.get_lines() if len(set(ln.get_ydata())) == 1)

    assert result.joint_design and levels(panels) == [pytest.approx(0.8, abs=1e-12)]
    assert result.verification.max_friction_ratio <= 0.8
    sequential = result.model_copy(update={"solver": {**result.solver, "start": "the plate NLP, then the gains"}})
    assert levels(compute_panels(sequential, cycles=1, only=["cycle"])) == [pytest.approx(0.6, abs=1e-12),
                                                                          pytest.approx(0.8, abs=1e-12)]


# --- figures that can be read ---------------------------------------------------------------------

def test_plate_limits_panel_is_beside_the_curves_and_readable(panels):
    """plate.png's peaks-and-limits text sits in its own panel, overlapping no curve's axes, in a readable font."""
    fig = figures.plate(panels)
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    boxes = [t for ax in fig.axes for t in ax.texts if "stage peaks" in t.get_text()]
    assert len(boxes) == 1
    text = boxes[0]
    assert text.get_fontsize() >= 8
    bb = text.get_window_extent(renderer)
    for ax in fig.axes:
        if ax.axison:
            assert not bb.overlaps(ax.get_window_extent(renderer)), ax.get_title()
    assert bb.x1 <= fig.bbox.x1 + 1 and bb.y0 >= fig.bbox.y0 - 1          # inside the figure


def test_multipliers_zoom_holds_the_designed_multipliers(panels):
    """The zoom panel's window contains the largest designed multiplier (NLP and finite differences), which
    sets the spectral radius."""
    fig = stability.multipliers(panels)
    zoom = fig.axes[1]
    (x0, x1), (y0, y1) = zoom.get_xlim(), zoom.get_ylim()
    z = np.asarray(panels.z_nlp, complex)
    top = z[np.argmax(np.abs(z))]
    assert x0 < top.real < x1 and y0 < top.imag < y1
    inside = [w for w in z if x0 <= w.real <= x1 and y0 <= w.imag <= y1]
    assert abs(max(inside, key=abs)) == pytest.approx(panels.rho, rel=1e-3)
    zf = np.asarray(panels.z_fd, complex)
    assert any(x0 <= w.real <= x1 and y0 <= w.imag <= y1 for w in zf)


def test_zoom_window_of_a_fast_loop_sits_by_the_origin():
    c, half = stability.zoom_window([-0.1, -0.001, 0.0])
    assert c.real - half < -0.1 and c.real + half > 0.0 and half < 0.2           # all three, close up


def test_gif_frames_have_a_scale_bar_and_a_time_stamp(panels):
    """Each frame of cycle.gif carries a scale bar in metres whose drawn length is its label, and the time."""
    fig, draw, _ = animation.scene(panels, cycles=2, frames=4)
    draw(2)
    ax = fig.axes[0]
    texts = [t.get_text() for t in ax.texts] + [t.get_text() for t in fig.texts]
    labels = [t for t in texts if t.endswith((" cm", " mm"))]
    assert len(labels) == 1
    value, unit = labels[0].split()
    metres = float(value) * (0.01 if unit == "cm" else 0.001)
    bars = [ln for ln in ax.get_lines() if len(ln.get_xdata()) == 2 and ln.get_ydata()[0] == ln.get_ydata()[1]
            and abs(abs(ln.get_xdata()[1] - ln.get_xdata()[0]) - metres) < 1e-12]
    assert bars, "no bar of the labelled length"
    assert any("t = " in t and " s" in t for t in texts)
