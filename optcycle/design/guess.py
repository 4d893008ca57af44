"""Periodic orbits from the simulator (no NLP involved): starting points and baselines.

:func:`periodic_orbit` solves, by Newton on the simulator, for the section rate ``dtheta*`` and two
plate parameters (``dx1`` and ``dx2`` by preference) such that ``theta*`` is a given inclination,
``(theta, dtheta)`` is periodic and ``X`` does not drift: a feasible point of the design NLP. The
tests use it for random feasible starting points; the benchmark for its random-search baseline.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import root

from ..cycle import Plate
from ..problem import PLATE_PARAMS, Problem
from ..simulate import CycleRecord, PhaseError, Simulator

PREFERRED = ("dx1", "dx2", "dt1", "dy2", "dt2")


class GuessError(RuntimeError):
    pass


def free_parameters(problem: Problem) -> list[str]:
    """Plate parameters with design bounds."""
    return [k for k in PLATE_PARAMS if getattr(problem.bounds, k) is not None]


def knobs_of(problem: Problem) -> tuple[str, str]:
    knobs = tuple(k for k in PREFERRED if k in free_parameters(problem))[:2]
    if len(knobs) < 2:
        raise GuessError("a periodic orbit needs two plate parameters with bounds (e.g. dx1 and dx2)")
    return knobs  # type: ignore[return-value]


def periodic_orbit(sim: Simulator, problem: Problem, p: Plate, theta: float, dtheta0: float = 0.0,
                   knobs: tuple[str, str] | None = None) -> tuple[Plate, np.ndarray, CycleRecord]:
    """A drift-free periodic orbit at inclination ``theta`` with two plate parameters adjusted.

    Raises :class:`GuessError` when Newton fails or the adjusted parameters leave their bounds.
    """
    knobs = knobs or knobs_of(problem)
    X = problem.target.X
    base = p._asdict()

    def plate(z) -> Plate:
        return p._replace(**{knobs[0]: base[knobs[0]] + z[1], knobs[1]: base[knobs[1]] + z[2]})

    def F(z):
        s = np.array([theta, z[0], X])
        try:
            rec = sim.cycle_map(s, plate(z))
        except PhaseError:
            return np.full(3, 1e3)
        return (rec.s1 - s) * np.array([1.0, 0.1, 10.0])

    sol = root(F, [dtheta0, 0.0, 0.0], method="hybr", tol=1e-13)
    pz = plate(sol.x)
    s = np.array([theta, sol.x[0], X])
    try:
        rec = sim.cycle_map(s, pz)
    except PhaseError as exc:
        raise GuessError(str(exc)) from None
    res = float(np.max(np.abs(rec.s1 - s)))
    inside = all(getattr(problem.bounds, k)[0] <= getattr(pz, k) <= getattr(problem.bounds, k)[1] for k in knobs)
    if not (res < 1e-9 and inside):
        raise GuessError(f"no drift-free orbit at theta = {math.degrees(theta):.3g} deg (residual {res:.1e}"
                         f"{'' if inside else ', outside the bounds'})")
    return pz, s, rec


def random_plate(problem: Problem, rng: np.random.Generator) -> Plate:
    """Plate parameters drawn uniformly inside the bounds (fixed ones at their values)."""
    vals = dict(zip(PLATE_PARAMS, problem.plate.values()))
    for k in free_parameters(problem):
        vals[k] = float(rng.uniform(*getattr(problem.bounds, k)))
    return Plate(**vals)
