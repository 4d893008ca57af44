"""Figures of the committed paper design (results/paper/cycle.json) and of a plain simulation.

Each figure is written once on a short run (4 cycles) and checked to be a valid, non-empty PNG
of exactly ``figsize * DPI`` pixels; the GIF has several frames; ``optcycle plot`` writes them
all and rejects bad input with exit 2 and one line.
"""

from __future__ import annotations

import json
import math
import shutil
import time
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from optcycle.cli import main
from optcycle.plots import DPI, FIGURES, write_all, write_simulation
from optcycle.plots import animation, figures, stability
from optcycle.plots.common import new_figure, prepare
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
    t0 = time.perf_counter()
    files = write_all(result, out, svg=True, cycles=CYCLES)
    return out, files, time.perf_counter() - t0


def _png_ok(path: Path, figsize) -> None:
    assert path.stat().st_size > 10_000, f"{path.name} is suspiciously small"
    with Image.open(path) as im:
        assert im.format == "PNG"
        assert im.size == (round(figsize[0] * DPI), round(figsize[1] * DPI))
        colours = im.convert("RGB").getcolors(maxcolors=1 << 20)
        assert colours is not None and len(colours) > 50, f"{path.name} looks blank"


def test_write_all_lists_every_file(written):
    out, files, seconds = written
    names = {f.name for f in files}
    assert names == {f"{s}.png" for s in FIGURES} | {f"{s}.svg" for s in FIGURES} | {"cycle.gif"}
    assert all(f.parent == out and f.exists() for f in files)
    assert seconds < 40, f"write_all took {seconds:.1f} s on {CYCLES} cycles"


@pytest.mark.parametrize("stem", FIGURES)
def test_figure_is_a_png_of_the_expected_size(written, stem):
    out, _, _ = written
    _png_ok(out / f"{stem}.png", SIZES[stem])


@pytest.mark.parametrize("stem", FIGURES)
def test_svg_written_on_request(written, stem):
    out, _, _ = written
    text = (out / f"{stem}.svg").read_text()
    assert "<svg" in text[:2000] and text.rstrip().endswith("</svg>")


def test_gif_is_a_small_animation(written):
    out, _, _ = written
    gif = out / "cycle.gif"
    assert 0 < gif.stat().st_size < 1_000_000
    with Image.open(gif) as im:
        assert im.format == "GIF"
        assert im.n_frames == animation.FRAMES > 1
        assert im.size == (round(animation.SIZE_GIF[0] * animation.DPI_GIF),
                           round(animation.SIZE_GIF[1] * animation.DPI_GIF))


def test_shared_simulations_start_where_the_result_says(result):
    """The perturbed run starts at s* + perturbation and converges; the orbit is the fixed point."""
    data = prepare(result, cycles=3)
    S = data.perturbed.states
    np.testing.assert_allclose(S[0], result.s_star() + np.array(result.verification.perturbation))
    assert np.linalg.norm((S[-1] - result.s_star()) / data.scales) < 1e-2 * np.linalg.norm((S[0] - result.s_star()) / data.scales)
    np.testing.assert_allclose(data.orbit.s1, result.s_star_rel(), atol=1e-8)
    np.testing.assert_array_equal(data.initial.states[0], data.problem.initial.vector())


def test_hand_tuned_comparison_is_the_articles_unstable_point(result):
    """The multipliers figure compares with the article's plate: theta* 4.89 deg, -14.4 (MODEL.md section 7)."""
    data = prepare(result, cycles=1)
    fp, z = stability.hand_tuned(data)
    assert z is not None
    assert math.degrees(fp.s[0]) == pytest.approx(4.89, abs=0.01)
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
