"""Shared pieces of the figures: the Agg canvas, style, saving, phase shading and the simulations.

No pyplot: every figure is a :class:`matplotlib.figure.Figure` drawn on its own Agg canvas
(non-interactive, nothing global is switched, safe inside a user's notebook or a server).
The data of the figures come from a :class:`~optcycle.result.Result` and from re-simulating it
with the event-located :class:`~optcycle.simulator.Simulator` (the independent checker), never
from the NLP. :func:`prepare` runs the shared simulations once; each figure takes the result
(plus this data).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ..cycle import Cycle
from ..feedback import FeedbackLaw
from ..plates import Plate
from ..problem import Problem
from ..result import Result
from ..simulator import CycleRecord, PhaseError, Simulation, Simulator

DPI = 100
"""Resolution of every PNG: a figure of ``figsize`` inches is ``figsize * DPI`` pixels."""

STYLE = {"font.size": 9.5, "axes.titlesize": 10.5, "axes.labelsize": 9.5, "legend.fontsize": 8.5,
         "figure.titlesize": 11, "axes.grid": True, "grid.alpha": 0.3, "lines.linewidth": 1.4}

PHASE_NAMES = ("roll", "hop (contact)", "flight")
"""Shaded spans of a cycle: the roll, the hop until lift-off (its tail included), the flight."""
PHASE_COLOURS = ("#cfe3f7", "#fbd9b0", "#e3f1dc")
RUN_COLOURS = ("#1f5fa8", "#c2401f", "#2b8a3e", "#7d3c98", "#b8860b")


def new_figure(figsize: tuple[float, float]) -> Figure:
    fig = Figure(figsize=figsize, dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def save(fig: Figure, out_dir: Path, stem: str, svg: bool = False) -> list[Path]:
    """Write ``stem.png`` (and ``stem.svg``); the PNG is exactly ``figsize * DPI`` pixels."""
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = [out_dir / f"{stem}.png"]
    fig.savefig(paths[0], dpi=DPI)
    if svg:
        paths.append(out_dir / f"{stem}.svg")
        fig.savefig(paths[1])
    return paths


def deg(x) -> np.ndarray:
    return np.degrees(np.asarray(x, float))


def plural(n: int, word: str) -> str:
    return f"{n} {word}{'' if n == 1 else 's'}"


def stop_note(run: Simulation) -> str:
    return f", stopped after {plural(len(run.records), 'cycle')}" if run.stopped else ""


def shade_phases(ax, spans: list[tuple[float, float, float, float]], labels: bool = True) -> None:
    """Shade roll / hop / flight of each cycle; ``spans`` = (t_start, t_roll_end, t_liftoff, t_end)."""
    for i, (t0, t1, t2, t3) in enumerate(spans):
        for j, (a, b) in enumerate(((t0, t1), (t1, t2), (t2, t3))):
            ax.axvspan(a, b, color=PHASE_COLOURS[j], lw=0, zorder=0,
                       label=PHASE_NAMES[j] if labels and i == 0 else None)


@dataclass
class Stitched:
    """Traced cycles of a run joined in world time and world coordinates (m, s, rad)."""

    t: np.ndarray
    k: np.ndarray              # cycle index of each sample (0-based)
    phase: np.ndarray
    theta: np.ndarray
    dtheta: np.ndarray
    plate_x: np.ndarray        # world plate position (X0 + displacement), m
    plate_y: np.ndarray        # world plate height, m
    centre_x: np.ndarray
    centre_y: np.ndarray       # world, m
    spans: list[tuple[float, float, float, float]]
    starts: np.ndarray         # world time of each cycle start (and the last end)


def stitch(run: Simulation, problem: Problem, cycles: int | None = None) -> Stitched:
    recs = [r for r in run.records[:cycles] if r.trace is not None]
    x0, y1 = problem.plate.X0, problem.plate.y1
    plate_starts = run.plate_starts
    parts, spans, t0 = [], [], 0.0
    starts = [0.0]
    for k, rec in enumerate(recs):
        tr = rec.trace
        parts.append((t0 + tr.t, np.full(tr.t.size, k), tr.phase, tr.theta, tr.dtheta,
                      x0 + plate_starts[k] + tr.plate_x, y1 + tr.plate_y, run.origin + tr.centre_x, y1 + tr.centre_y))
        t_roll = float(rec.plate.segment("roll").T)
        spans.append((t0, t0 + t_roll, t0 + t_roll + rec.t_liftoff, t0 + float(tr.t[-1])))
        t0 += float(tr.t[-1])
        starts.append(t0)
    if not parts:
        empty = np.zeros(0)
        return Stitched(*(empty,) * 9, spans=[], starts=np.array(starts))
    cols = [np.concatenate(c) for c in zip(*parts)]
    return Stitched(*cols, spans=spans, starts=np.array(starts))


@dataclass
class PlotData:
    """What the figures share: the result (None for a plain simulation) and its simulations."""

    problem: Problem
    result: Result | None
    sim: Simulator
    plate: Plate
    law: FeedbackLaw | None
    s_star: np.ndarray | None        # world coordinates

    perturbed: Simulation | None     # from s* + verification.perturbation, traced
    initial: Simulation              # from problem.initial (closed loop if the result has feedback)
    orbit: CycleRecord | None        # the designed cycle itself, traced
    cycles: int
    origin: float = 0.0              # world X of the simulations' origin (the target position), m

    @property
    def scales(self) -> np.ndarray:
        return np.array(self.problem.design.scales.vector())

    def step(self, s) -> np.ndarray:
        """The next section state (world) after one cycle of the (closed-loop) map from ``s`` (world)."""
        o = np.array([0.0, 0.0, self.origin])
        s = np.asarray(s, float) - o
        return self.sim.cycle_map(s, self.law.plate(s) if self.law is not None else self.plate).s1 + o

    def run(self, s0, cycles: int, trace: bool = True) -> Simulation:
        """Cycles from the world state ``s0``."""
        run = self.sim.run(np.asarray(s0, float) - np.array([0.0, 0.0, self.origin]), self.plate, cycles,
                           feedback=self.law, trace=trace)
        run.origin = self.origin
        return run

    def loop_name(self) -> str:
        if self.result is None:
            return "open loop, problem's plate"
        if self.law is None:
            return "open loop"
        return ("event feedback on " + ", ".join(self.law.parameters)
                + (" with integral action" if self.law.integral is not None else ""))


def prepare(result: Result, cycles: int | None = None) -> PlotData:
    """Re-simulate a result: the perturbed start, the problem's initial state and the orbit."""
    problem = result.problem
    sim = Simulator(Cycle(problem, result.model))
    n = int(cycles or problem.simulation.cycles)
    law, plate, s_star = result.feedback_law(), result.plate_params(), result.s_star()
    data = PlotData(problem=problem, result=result, sim=sim, plate=plate, law=law, s_star=s_star,
                    perturbed=None, initial=Simulation([]), orbit=None, cycles=n, origin=result.origin)
    pert = result.verification.perturbation or [0.0, 0.0, 0.0]
    data.perturbed = data.run(s_star + np.array(pert), n)
    data.initial = data.run(np.array(problem.initial.vector()), n)
    try:
        data.orbit = sim.cycle_map(result.s_star_rel(), plate, trace=True)
    except PhaseError:
        data.orbit = None
    return data


def for_simulation(problem: Problem, simulation: Simulation) -> PlotData:
    """Figure data of a plain simulation (no design): the run is the 'initial' one."""
    cycle = Cycle(problem)
    return PlotData(problem=problem, result=None, sim=Simulator(cycle), plate=cycle.plate(problem.plate.values()),
                    law=None, s_star=None, perturbed=None, initial=simulation, orbit=None,
                    cycles=len(simulation.records), origin=simulation.origin)


def fmt_state(s) -> str:
    return (f"\u03b8 = {math.degrees(s[0]):.3f}\u00b0, d\u03b8/dt = {math.degrees(s[1]):.2f}\u00b0/s, "
            f"X = {1e3 * s[2]:.3f} mm")
