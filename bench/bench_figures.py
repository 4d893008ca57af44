#!/usr/bin/env python
"""Benchmark of the figures: the whole ``optcycle plot`` process against matplotlib's own floor.

    python bench/bench_figures.py                 # 3 runs of each (about a minute)
    python bench/bench_figures.py --repeat 5 --result results/rigid/cycle.json

Measured in the same run, alternately, each in a fresh Python process:

(a) the whole process: ``python -m optcycle plot RESULT --out TMP`` (start-up, imports, loading the
    result, every simulation the figures need, drawing and writing the seven PNGs and the GIF);
(b) the floor: a process that imports matplotlib, loads the already computed panels of the same
    result (``optcycle.plots.compute_panels(...).save(...)``, an ``.npz`` written once before the
    runs) and draws and writes the same seven PNGs and the GIF (``optcycle.plots.draw_all``),
    importing neither CasADi, scipy nor the simulator (checked).

It prints the medians (wall and CPU), their ratio beside the goal (whole process <= 2x the floor),
checks that both wrote byte-identical files, gives the animation's size, and breaks one whole
process down into its parts. Numbers live here, not in the tests.
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
GOAL_RATIO = 2.0
MIN_GIF_WIDTH = 480
FLOOR = """
import sys
from optcycle.plots import Panels, draw_all
files = draw_all(Panels.load(sys.argv[1]), sys.argv[2])
heavy = [m for m in ("casadi", "scipy", "optcycle.simulator", "optcycle.result", "pydantic") if m in sys.modules]
if heavy:
    sys.exit(f"the floor imported {heavy}")
"""
BREAKDOWN = """
import time
T = [time.perf_counter(), time.process_time()]
def mark(what):
    w, c = time.perf_counter(), time.process_time()
    print(f"  {what:54s} {w - T[0]:6.2f} s wall  {c - T[1]:6.2f} s CPU"); T[:] = [w, c]
import sys
from pathlib import Path
import optcycle.cli
mark("imports of the command line (cli, api)")
from optcycle.result import load_result
result = load_result(sys.argv[1])
mark("loading the result (pydantic)")
from optcycle.plots import compute
mark("imports of the simulations (CasADi, scipy)")
panels = compute.compute(result)
mark(f"simulations: {panels.simulated} distinct cycles ({panels.reused} reused)")
import matplotlib
from optcycle.plots import _drawers, animation
from optcycle.plots.common import STYLE, save
mark("imports of the drawing (matplotlib)")
out = Path(sys.argv[2])
with matplotlib.rc_context(STYLE):
    for stem, draw in _drawers().items():
        save(draw(panels), out, stem)
        mark(f"figure {stem}: build, lay out, render, write")
    animation.animate(panels, out / "cycle.gif")
    mark(f"animation: {animation.FRAMES} frames, palette, write")
"""


def _child(cmd: list[str]) -> tuple[float, float]:
    """Wall and CPU time of a child process (which must succeed)."""
    ru0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=REPO)
    wall = time.perf_counter() - t0
    ru1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode:
        sys.exit(f"failed ({proc.returncode}): {' '.join(cmd)}\n{proc.stderr}")
    return wall, (ru1.ru_utime + ru1.ru_stime) - (ru0.ru_utime + ru0.ru_stime)


def _same_files(a: Path, b: Path) -> list[str]:
    names = sorted(p.name for p in a.iterdir())
    if names != sorted(p.name for p in b.iterdir()):
        return ["different file lists"]
    return [n for n in names if (a / n).read_bytes() != (b / n).read_bytes()]


def _busy_other_cores(seconds: float = 1.0) -> float | None:
    """Cores kept busy by other processes while this one sleeps."""
    def busy():
        with open("/proc/stat") as fh:
            v = [int(x) for x in fh.readline().split()[1:9]]
        return sum(v) - v[3] - v[4]
    try:
        b0 = busy()
        time.sleep(seconds)
        return (busy() - b0) / os.sysconf("SC_CLK_TCK") / seconds
    except (OSError, ValueError):
        return None


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--result", default=str(REPO / "results" / "paper" / "cycle.json"))
    ap.add_argument("--repeat", type=int, default=3, help="runs of each process (median)")
    ap.add_argument("--no-breakdown", action="store_true", help="skip the breakdown of one whole process")
    args = ap.parse_args()

    from PIL import Image

    from optcycle.plots import compute_panels

    result = str(Path(args.result).resolve())
    py = sys.executable
    others = _busy_other_cores()
    print(f"optcycle figures benchmark: {result}")
    print(f"  python {sys.version.split()[0]} ({py}), {os.cpu_count()} cores, load average "
          + " / ".join(f"{x:.2f}" for x in os.getloadavg())
          + ("" if others is None else f"; other processes keep {others:.2f} cores busy"
             + ("  <- contended: wall times inflated" if others > 0.15 else "")))
    with tempfile.TemporaryDirectory(prefix="bench_figures_") as tmp:
        tmp = Path(tmp)
        t0 = time.perf_counter()
        panels = compute_panels(result)
        npz = panels.save(tmp / "panels.npz")
        print(f"  panels computed once for the floor in {time.perf_counter() - t0:.2f} s "
              f"({panels.simulated} distinct cycles simulated), {npz.stat().st_size / 1e6:.2f} MB .npz")
        base = {"python start-up": [py, "-c", "pass"],
                "python + matplotlib (Agg, Figure) imports": [py, "-c", "import matplotlib.figure, "
                                                               "matplotlib.backends.backend_agg"]}
        for what, cmd in base.items():
            print(f"  {what}: {min(_child(cmd)[0] for _ in range(3)):.3f} s wall (best of 3)")

        whole, floor = [], []
        for i in range(args.repeat):                # alternate, so a change of load hits both alike
            whole.append(_child([py, "-m", "optcycle", "plot", result, "--out", str(tmp / f"whole{i}"), "--quiet"]))
            floor.append(_child([py, "-c", FLOOR, str(npz), str(tmp / f"floor{i}")]))
            print(f"  run {i + 1}: whole process {whole[-1][0]:.2f} s wall ({whole[-1][1]:.2f} s CPU), "
                  f"floor {floor[-1][0]:.2f} s wall ({floor[-1][1]:.2f} s CPU)")
        differ = _same_files(tmp / "whole0", tmp / "floor0")
        with Image.open(tmp / "whole0" / "cycle.gif") as gif:
            size, frames = gif.size, gif.n_frames
        gif_bytes = (tmp / "whole0" / "cycle.gif").stat().st_size

        if not args.no_breakdown:
            print("\none whole process, broken down (after interpreter start-up):")
            proc = subprocess.run([py, "-c", BREAKDOWN, result, str(tmp / "breakdown")], capture_output=True,
                                  text=True, cwd=REPO)
            print(proc.stdout.rstrip() if proc.returncode == 0 else f"  failed: {proc.stderr.strip()}")

    w_whole, c_whole = (statistics.median(x) for x in zip(*whole))
    w_floor, c_floor = (statistics.median(x) for x in zip(*floor))
    ratio = w_whole / w_floor
    print(f"\n{'':34s}{'measured':>22s}   goal")
    print(f"{'whole optcycle plot process':34s}{w_whole:9.2f} s wall {c_whole:6.2f} s CPU")
    print(f"{'floor (draw + write saved panels)':34s}{w_floor:9.2f} s wall {c_floor:6.2f} s CPU")
    print(f"{'ratio whole / floor':34s}{ratio:9.2f} x wall {c_whole / c_floor:6.2f} x CPU   <= {GOAL_RATIO:g} x: "
          f"{'met' if ratio <= GOAL_RATIO else 'NOT met'}")
    print(f"{'animation':34s}{size[0]:6d} x {size[1]} px, {frames} frames, {gif_bytes / 1e3:.0f} kB   width >= "
          f"{MIN_GIF_WIDTH} px: {'met' if size[0] >= MIN_GIF_WIDTH else 'NOT met'}")
    print(f"{'same files from both':34s}{'yes, byte for byte' if not differ else 'NO: ' + ', '.join(differ):>22s}")
    print(f"(median of {args.repeat} runs each)")


if __name__ == "__main__":
    main()
