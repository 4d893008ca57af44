"""Initial guesses for the design NLP, from the simulator (no NLP involved).

Strategy (deterministic, no hand tuning):

1. the open-loop fixed point of the problem's own plate parameters (Newton on the simulator);
2. a continuation in the inclination from that fixed point to the target, each step a Newton solve
   on the simulator for ``(dtheta*, q1, q2)`` -- two free plate parameters, ``dx1`` and ``dx2`` by
   preference -- such that ``theta*`` is the step's inclination, ``(theta, dtheta)`` is periodic and
   the drift of ``X`` is zero. The end point is a feasible periodic orbit at the target;
3. if that fails, multistarts: the same solve from plate parameters drawn inside the bounds
   (seeded, so reproducible).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import root

from ..analysis import AnalysisError, find_fixed_point
from ..cycle import Plate
from ..problem import PLATE_PARAMS, Problem
from ..simulate import CycleRecord, PhaseError, Simulator

PREFERRED = ("dx1", "dx2", "dt1", "dy2", "dt2")
STEP_DEG = 2.5


class GuessError(RuntimeError):
    pass


@dataclass
class Guess:
    plate: Plate
    s: np.ndarray
    record: CycleRecord
    how: str


def free_parameters(problem: Problem) -> list[str]:
    return [k for k in PLATE_PARAMS if getattr(problem.bounds, k) is not None]


def _clip(problem: Problem, p: Plate) -> Plate:
    vals = p._asdict()
    for k in free_parameters(problem):
        lo, hi = getattr(problem.bounds, k)
        vals[k] = float(np.clip(vals[k], lo, hi))
    return Plate(**vals)


def _orbit_solve(sim: Simulator, problem: Problem, p: Plate, theta: float, dtheta0: float,
                 knobs: tuple[str, str]) -> tuple[Plate, np.ndarray, CycleRecord]:
    X = problem.target.X

    def plate(z) -> Plate:
        return p._replace(**{knobs[0]: p._asdict()[knobs[0]] + z[1], knobs[1]: p._asdict()[knobs[1]] + z[2]})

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
    res = np.max(np.abs(rec.s1 - s))
    inside = all(getattr(problem.bounds, k)[0] <= pz._asdict()[k] <= getattr(problem.bounds, k)[1] for k in knobs)
    if not (res < 1e-9 and inside):
        raise GuessError(f"no drift-free orbit at theta = {math.degrees(theta):.3g} deg (residual {res:.1e}"
                         f"{'' if inside else ', outside the bounds'})")
    return pz, s, rec


def initial_guess(sim: Simulator, problem: Problem, theta_target: float, seed: int = 0,
                  tries: int = 4) -> Guess:
    """A drift-free periodic orbit at ``theta_target`` with plate parameters inside the bounds."""
    free = free_parameters(problem)
    knobs = tuple(k for k in PREFERRED if k in free)[:2]
    if len(knobs) < 2:
        raise GuessError("the design needs at least two plate parameters with bounds (e.g. dx1 and dx2)")
    p0 = _clip(problem, Plate(*problem.plate.values()))
    rng = np.random.default_rng(seed)
    errors = []
    for attempt in range(tries):
        p = p0 if attempt == 0 else _random_plate(problem, p0, rng)
        try:
            return _continue(sim, problem, p, theta_target, knobs,
                             "continuation from the problem's plate parameters" if attempt == 0
                             else f"continuation from random start {attempt}")
        except (GuessError, AnalysisError) as exc:
            errors.append(str(exc))
    raise GuessError("no periodic orbit to start from: " + "; ".join(errors[:2]))


def _random_plate(problem: Problem, p0: Plate, rng) -> Plate:
    vals = p0._asdict()
    for k in free_parameters(problem):
        lo, hi = getattr(problem.bounds, k)
        mid, half = 0.5 * (lo + hi), 0.25 * (hi - lo)
        vals[k] = float(np.clip(vals[k] + rng.uniform(-half, half) * 0.5, lo, hi)) if k in ("dx1", "dx2") \
            else float(rng.uniform(mid - half, mid + half))
    return Plate(**vals)


def _continue(sim: Simulator, problem: Problem, p: Plate, theta_target: float, knobs, how: str) -> Guess:
    X = problem.target.X
    fp = None
    for th in [theta_target] + [math.radians(d) for d in (5.0, 0.0, 10.0, 15.0, 20.0)]:
        try:
            fp = find_fixed_point(sim, p, (th, 0.0, X))
            break
        except AnalysisError:
            continue
    if fp is None:
        raise GuessError("the plate parameters have no open-loop fixed point to start from")
    theta, dtheta = fp.s[0], fp.s[1]
    n = max(1, math.ceil(abs(math.degrees(theta_target - theta)) / STEP_DEG))
    for th in np.linspace(theta, theta_target, n + 1)[1:]:
        p, s, rec = _orbit_solve(sim, problem, p, float(th), dtheta, knobs)
        dtheta = s[1]
    return Guess(plate=p, s=s, record=rec, how=how)
