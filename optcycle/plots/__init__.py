"""Figures of a design result (the article's Figs. 7-14) and of a plain simulation.

``write_all(result, out_dir)`` re-simulates the result with the event-located simulator (never
the NLP) and writes

- ``convergence.png``    theta[k], X[k] over cycles from the perturbed start and the initial state [Figs. 7, 8]
- ``snapshots.png``      disk and plate just after each landing [Fig. 9]
- ``plate.png``          plate trajectory settling to one cycle [Fig. 10]
- ``cycle.png``          one designed cycle in time: plate, theta, N and |f|/N with their limits
- ``phase_portrait.png`` (theta, dtheta) and (X, dX/dt) from perturbed starts [Figs. 11, 12]
- ``poincare.png``       theta[k+1] vs theta[k], X[k+1] vs X[k] with the slope at s* [Figs. 13, 14]
- ``multipliers.png``    Floquet multipliers, designed vs the problem's hand-tuned plate
- ``cycle.gif``          an animation of 3 cycles

``write_simulation(problem, simulation, out_dir)`` writes the convergence and plate figures of a
run of ``optcycle simulate`` (traced).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

from ..problem import Problem
from ..result import Result, load_result
from ..simulator import Simulation
from . import animation, figures, stability
from .common import DPI, STYLE, PlotData, for_simulation, prepare, save

FIGURES = ("convergence", "snapshots", "plate", "cycle", "phase_portrait", "poincare", "multipliers")
"""Stems of the PNG figures of a result, in the order written (then ``cycle.gif``)."""
NAMES = FIGURES + ("animation",)
"""What ``--figures`` accepts: the PNG stems and ``animation`` (``cycle.gif``)."""

_DRAW = {
    "convergence": figures.convergence,
    "snapshots": figures.snapshots,
    "plate": figures.plate,
    "cycle": figures.cycle,
    "phase_portrait": stability.phase_portrait,
    "poincare": stability.poincare,
    "multipliers": stability.multipliers,
}


def check_names(names) -> tuple[str, ...]:
    """Validate figure names (``--figures``); raise ``ValueError`` naming the allowed ones."""
    names = tuple(names)
    bad = [n for n in names if n not in NAMES]
    if bad or not names:
        raise ValueError(f"unknown figure {', '.join(bad) or '(none given)'}; choose from {', '.join(NAMES)}")
    return names


def write_all(result: Result | str | Path, out_dir: str | Path, svg: bool = False,
              cycles: int | None = None, gif: bool = True, only=None) -> list[Path]:
    """Every figure of a result (or a result file), or those named in ``only``, into ``out_dir``; returns
    the files written.

    ``cycles`` is the length of the shared simulations (default: the problem's ``simulation.cycles``); the
    phase portraits use at most 4 cycles per start.
    """
    if not isinstance(result, Result):
        result = load_result(result)
    wanted = check_names(only) if only is not None else NAMES if gif else FIGURES
    out = Path(out_dir)
    written: list[Path] = []
    with matplotlib.rc_context(STYLE):
        data = prepare(result, cycles)
        for stem in FIGURES:
            if stem not in wanted or (stem == "cycle" and data.orbit is None):
                continue                            # the designed cycle cannot be simulated: nothing to show
            fig = _DRAW[stem](data)
            written += save(fig, out, stem, svg)
        source = data.perturbed if data.perturbed is not None else data.initial
        if "animation" in wanted and any(r.trace is not None for r in source.records):
            written.append(animation.animate(data, out / "cycle.gif"))
    return written


def write_simulation(problem: Problem, simulation: Simulation, out_dir: str | Path, svg: bool = False) -> list[Path]:
    """Convergence and plate figures of a traced open-loop simulation (``Simulator.run(..., trace=True)``)."""
    out = Path(out_dir)
    written: list[Path] = []
    with matplotlib.rc_context(STYLE):
        data = for_simulation(problem, simulation)
        written += save(figures.convergence(data), out, "convergence", svg)
        if any(r.trace is not None for r in simulation.records):
            written += save(figures.plate(data), out, "plate", svg)
    return written


__all__ = ["write_all", "write_simulation", "FIGURES", "NAMES", "DPI", "PlotData", "check_names", "prepare",
           "figures", "stability", "animation"]
