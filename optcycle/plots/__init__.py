"""Figures of a design result (the article's Figs. 7-14) and of a plain simulation.

``write_all(result, out_dir)`` re-simulates the result with the event-located simulator (never
the NLP), every simulation once (:mod:`.compute`), and draws each figure once from those data
(:class:`~.panels.Panels`):

- ``convergence.png``    theta[k], X[k] over cycles from the perturbed start and the initial state [Figs. 7, 8]
- ``snapshots.png``      disk and plate just after each landing [Fig. 9]
- ``plate.png``          plate trajectory settling to one cycle [Fig. 10]
- ``cycle.png``          one designed cycle in time: plate, theta, N and |f|/N with their limits
- ``phase_portrait.png`` (theta, dtheta) and (X, dX/dt) from perturbed starts [Figs. 11, 12]
- ``poincare.png``       theta[k+1] vs theta[k], X[k+1] vs X[k] with the slope at s* [Figs. 13, 14]
- ``multipliers.png``    Floquet multipliers, designed vs the problem's hand-tuned plate
- ``cycle.gif``          an animation of 3 cycles

``write_simulation(problem, simulation, out_dir)`` writes the convergence and plate figures of a
run of ``optcycle simulate`` (traced). ``draw_all(panels, out_dir)`` draws saved panels
(``Panels.load``) without simulating: this package's drawing modules import only numpy and
matplotlib; the simulator is imported by :mod:`.compute` when a result is to be re-simulated, and
importing this package imports neither (``NAMES`` and ``check_names`` serve the command line).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Iterable

from .names import FIGURES, NAMES, check_names

if TYPE_CHECKING:
    from .panels import Panels
    from ..problem import Problem
    from ..result import Result
    from ..simulator import Simulation


def _drawers():
    from . import figures, stability

    return {"convergence": figures.convergence, "snapshots": figures.snapshots, "plate": figures.plate,
            "cycle": figures.cycle, "phase_portrait": stability.phase_portrait, "poincare": stability.poincare,
            "multipliers": stability.multipliers}


def draw_all(panels: "Panels", out_dir: str | Path, svg: bool = False, only: Iterable[str] | None = None) -> list[Path]:
    """Draw and save the figures of computed panels (those they were computed for, or those named in
    ``only``); returns the files."""
    import matplotlib

    from . import animation
    from .common import STYLE, save

    wanted = check_names(only) if only is not None else tuple(panels.figures)
    missing = [n for n in wanted if n not in panels.figures]
    if missing:
        raise ValueError(f"these panels were computed for {', '.join(panels.figures) or 'no figure'}, "
                         f"not for {', '.join(missing)}")
    out = Path(out_dir)
    written: list[Path] = []
    draw = _drawers()
    with matplotlib.rc_context(STYLE):
        for stem in FIGURES:
            if stem not in wanted or (stem == "cycle" and panels.orbit is None):
                continue                            # the designed cycle cannot be simulated: nothing to show
            written += save(draw[stem](panels), out, stem, svg)
        if "animation" in wanted and panels.track is not None and panels.track.n_cycles:
            written.append(animation.animate(panels, out / "cycle.gif"))
    return written


def compute_panels(result: "Result | str | Path", cycles: int | None = None,
                   only: Iterable[str] | None = None) -> "Panels":
    """Every simulation the figures of a result (or a result file) need, once (see :mod:`.compute`)."""
    from ..result import Result, load_result
    from .compute import compute

    if not isinstance(result, Result):
        result = load_result(result)
    return compute(result, cycles, check_names(only) if only is not None else None)


def write_all(result: "Result | str | Path", out_dir: str | Path, svg: bool = False,
              cycles: int | None = None, gif: bool = True, only: Iterable[str] | None = None) -> list[Path]:
    """Every figure of a result (or a result file), or those named in ``only``, into ``out_dir``; returns
    the files written.

    ``cycles`` is the length of the shared simulations (default: the problem's ``simulation.cycles``); the
    phase portraits use at most 4 cycles per start.
    """
    wanted = check_names(only) if only is not None else NAMES if gif else FIGURES
    return draw_all(compute_panels(result, cycles, wanted), out_dir, svg, wanted)


def write_simulation(problem: "Problem", simulation: "Simulation", out_dir: str | Path,
                     svg: bool = False) -> list[Path]:
    """Convergence and plate figures of a traced open-loop simulation (``Simulator.run(..., trace=True)``)."""
    from .compute import for_simulation

    return draw_all(for_simulation(problem, simulation), out_dir, svg)


def __getattr__(name: str):
    """``DPI``, ``Panels`` and the modules on first use (the drawing ones import matplotlib)."""
    import importlib

    if name == "DPI":
        return importlib.import_module(".common", __name__).DPI
    if name == "Panels":
        return importlib.import_module(".panels", __name__).Panels
    if name in ("figures", "stability", "animation", "common", "compute", "panels"):
        return importlib.import_module(f".{name}", __name__)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ["write_all", "write_simulation", "draw_all", "compute_panels", "check_names", "FIGURES", "NAMES", "DPI",
           "Panels"]
