"""Starting points of the design NLP, from the simulator (no NLP involved).

- :func:`orbit_start`: the open-loop fixed point of given plate parameters near the target (Newton on
  the simulator) and its simulated orbit for the shooting nodes, or else one simulated cycle from the
  target.
- :func:`multistart`: the problem's own plate first, then seeded random plates inside the bounds,
  screened by the mismatch of one simulated cycle and ranked (periodic ones first, least unstable
  first).
- :func:`periodic_orbit`: a drift-free orbit at a given inclination with two plate parameters adjusted
  (random feasible points for tests and the benchmark's baseline).

Coordinates are relative to the target position (``X = 0``).
"""

from __future__ import annotations

import math
from typing import Iterator

import numpy as np

from ..analysis import AnalysisError, fd_jacobian, find_fixed_point, solve_on_simulator
from ..plates import Plate
from ..problem import Problem
from ..simulator import CycleRecord, PhaseError, Simulator
from ..transcription import Transcription
from .nlp import Start, StartError

GUESS_ANGLES_DEG = (5.0, 0.0, 10.0, 15.0, 20.0, -5.0)
"""Inclinations tried for a fixed point when the target's own fails."""
SCREEN = 10
"""Random plate parameters screened per multistart."""
PREFERRED_KNOBS = ("dx1", "dx2", "dt1", "dy2", "dt2")


def orbit_start(sim: Simulator, tr: Transcription, theta: float, p: Plate, label: str,
                angles_deg: tuple[float, ...] = GUESS_ANGLES_DEG) -> tuple[Start, float]:
    """A start from plate ``p``: its open-loop fixed point near the target, or one simulated cycle from
    the target. Returns the start and its own inclination (rad)."""
    errors = []
    for th in [theta] + [math.radians(a) for a in angles_deg]:
        try:
            fp = find_fixed_point(sim, p, (th, 0.0, 0.0))
        except AnalysisError as exc:
            errors.append(str(exc))
            continue
        return Start(p, fp.s, tr.initial_w(fp.record), how=f"open-loop fixed point of {label}"), float(fp.s[0])
    s = np.array([theta, 0.0, 0.0])
    try:
        rec = sim.cycle_map(s, p, strict=False)
    except PhaseError as exc:
        raise StartError(f"no starting orbit: {label} have no open-loop fixed point near the tried inclinations "
                         f"({errors[0]}), and a cycle from the target fails ({exc})") from None
    return Start(p, s, tr.initial_w(rec), how=f"one simulated cycle of {label} from the target"), float(theta)


def random_plate(problem: Problem, rng: np.random.Generator, base: Plate) -> Plate:
    """Plate parameters drawn uniformly inside the bounds (fixed ones at their values)."""
    return base.replace(**{k: float(rng.uniform(*problem.bounds[k])) for k in problem.free_parameters()})


def mismatch(sim: Simulator, problem: Problem, p: Plate, theta: float) -> float:
    """Scaled distance between the start and the end of one simulated cycle from the target."""
    s = np.array([theta, 0.0, 0.0])
    try:
        s1 = sim.cycle_map(s, p, strict=False).s1
    except PhaseError:
        return math.inf
    return float(np.linalg.norm(((s1 - s) / np.array(problem.design.scales.vector()))[:2]))


def open_loop_radius(sim: Simulator, start: Start) -> float:
    """Open-loop spectral radius of the (theta, dtheta) modes at a start (simulator, FD)."""
    try:
        M = fd_jacobian(sim, start.s, start.plate)
    except PhaseError:
        return math.inf
    return float(np.max(np.abs(np.linalg.eigvals(M[:2, :2]))))


def multistart(sim: Simulator, tr: Transcription, problem: Problem, base: Plate, theta: float,
               open_loop: bool) -> Iterator[tuple[Start, float]]:
    """Starting points in the order tried (seeded, so reproducible).

    First the problem's own plate parameters (with feedback: the gain does the stabilising). Then random
    plate parameters inside the bounds: many are screened by the mismatch of one simulated cycle from the
    target, the closest are made starts (their fixed point, or that cycle), and these are tried periodic
    ones first, the least unstable first. Open loop, where the design must find a stable plate motion
    itself, the problem's own start is ranked with them."""
    n = problem.design.multistarts - 1
    own = None
    try:
        own = orbit_start(sim, tr, theta, base, "the problem's plate parameters")
    except StartError:
        pass
    if own is not None and not (open_loop and n > 0):
        yield own
        own = None
    if n <= 0:
        return
    rng = np.random.default_rng(0)
    screened = []
    for i in range(SCREEN * n):
        p = random_plate(problem, rng, base)
        screened.append((mismatch(sim, problem, p, theta), i, p))
    ranked = [] if own is None else [((0, open_loop_radius(sim, own[0])), own)]
    for d, i, p in sorted(screened, key=lambda r: r[:2])[:2 * n]:
        if not math.isfinite(d):
            break
        try:
            start = orbit_start(sim, tr, theta, p, f"random plate parameters #{i + 1} (seed 0)", angles_deg=())
        except StartError:
            continue
        periodic = start[0].how.startswith("open-loop fixed point")
        ranked.append(((0, open_loop_radius(sim, start[0])) if periodic else (1, d), start))
    for _, start in sorted(ranked, key=lambda r: r[0])[:n + (own is not None)]:
        yield start


def knobs_of(problem: Problem) -> tuple[str, str]:
    knobs = tuple(k for k in PREFERRED_KNOBS if k in problem.free_parameters())[:2]
    if len(knobs) < 2:
        raise StartError("a periodic orbit needs two plate parameters with bounds (e.g. dx1 and dx2)")
    return knobs  # type: ignore[return-value]


def periodic_orbit(sim: Simulator, problem: Problem, p: Plate, theta: float, dtheta0: float = 0.0,
                   knobs: tuple[str, str] | None = None) -> tuple[Plate, np.ndarray, CycleRecord]:
    """A drift-free periodic orbit at inclination ``theta``: ``dtheta*`` and two plate parameters solved so
    that ``(theta, dtheta, X)`` returns to itself. Raises :class:`StartError` when Newton fails or the
    adjusted parameters leave their bounds."""
    knobs = knobs or knobs_of(problem)

    def cycle_of(z):
        return np.array([theta, z[0], 0.0]), p.replace(**{knobs[0]: p[knobs[0]] + z[1], knobs[1]: p[knobs[1]] + z[2]})

    weights = np.array([1.0, 0.1, 10.0])
    try:
        z, rec = solve_on_simulator(sim, cycle_of, lambda z, r: (r.s1 - r.s0) * weights, np.array([dtheta0, 0, 0.0]))
    except AnalysisError as exc:
        raise StartError(str(exc)) from None
    s, pz = cycle_of(z)
    res = float(np.max(np.abs(rec.s1 - s)))
    inside = all(problem.bounds[k][0] <= pz[k] <= problem.bounds[k][1] for k in knobs)
    if not (res < 1e-9 and inside):
        raise StartError(f"no drift-free orbit at theta = {math.degrees(theta):.3g} deg (residual {res:.1e}"
                         f"{'' if inside else ', outside the bounds'})")
    return pz, s, rec


__all__ = ["StartError", "knobs_of", "mismatch", "multistart", "open_loop_radius", "orbit_start", "periodic_orbit",
           "random_plate"]
