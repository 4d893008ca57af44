"""Reaching a target the NLP cannot solve for directly: weaker regularisation first, then a homotopy in
the target inclination from a start's own inclination (warm-started solves, steps halved on failure),
so an unreachable target ends with the nearest target that was reached."""

from __future__ import annotations

import math
from typing import Callable

from .nlp import CycleNLP, Solution, Start

STEP = math.radians(2.5)
MIN_STEP = math.radians(0.05)
WEAK = 0.1
"""Cold solves may start with this fraction of the regularisation weights (then a warm polish)."""


class DesignError(RuntimeError):
    """No stable cycle found: the solver failed or the target cannot be reached.

    ``progress`` (0..1) says how far a homotopy got towards the target (to report the best try);
    ``solution`` is the best point IPOPT returned (for explaining what it violates); ``nlp`` the NLP that
    ``solution`` and ``reached_solution`` are points of (a simpler rung's NLP, :mod:`.ladder`, has other
    constraints than the problem's, so its points are explained with their own NLP); ``why`` what binds and
    what the best point violates, by problem-file key; ``tried`` the starting points tried."""

    def __init__(self, message: str, progress: float = 0.0, solution: Solution | None = None,
                 reached: float | None = None, reached_solution: Solution | None = None,
                 nlp: CycleNLP | None = None, why: str = "", tried: int | None = None) -> None:
        super().__init__(message)
        self.message = message
        self.progress = progress
        self.solution = solution
        self.reached = reached
        self.reached_solution = reached_solution
        self.nlp = nlp
        self.why = why
        self.tried = tried

    def __str__(self) -> str:
        tried = f" ({self.tried} starting point(s) tried)" if self.tried is not None else ""
        return self.message + tried + (f". {self.why}" if self.why else "")

    def __reduce__(self):
        """Pickled (to another process) without the NLP: its compiled functions stay where they were built."""
        return (DesignError, (self.message, self.progress, self.solution, self.reached, self.reached_solution,
                              None, self.why, self.tried))


def status_text(status: str) -> str:
    words = {"Infeasible_Problem_Detected": "IPOPT found the constraints infeasible",
             "Maximum_Iterations_Exceeded": "IPOPT reached its iteration limit",
             "Restoration_Failed": "IPOPT's restoration phase failed (locally infeasible)",
             "Solve_Succeeded": "solved", "Solved_To_Acceptable_Level": "solved to an acceptable level",
             "Invalid_Number_Detected": "IPOPT met an invalid number (NaN/Inf) in the model",
             "Search_Direction_Becomes_Too_Small": "IPOPT's search direction became too small",
             "User_Requested_Stop": "interrupted"}
    return words.get(status, status.replace("_", " ").lower())


def weak(nlp: CycleNLP) -> tuple[float, float]:
    return tuple(w * WEAK for w in nlp.weights)  # type: ignore[return-value]


def polish(nlp: CycleNLP, sol: Solution, how: str, theta: float) -> tuple[Solution, str]:
    """Warm re-solve with the problem's full regularisation weights."""
    polished = nlp.solve(sol.x, theta, lam=(sol.lam_x, sol.lam_g))
    if polished.success:
        return polished, how
    return sol, how + (f" (the polish with the full regularisation weights failed: {status_text(polished.status)}; "
                       f"weights x{WEAK:g})")


def homotopy(nlp: CycleNLP, start: Start, theta0: float, theta: float,
             say: Callable[[str], None] = lambda m: None) -> tuple[Solution, str]:
    """From the start's own inclination ``theta0`` to the target ``theta`` (rad) by warm-started solves."""
    sol = nlp.solve(start, theta0, weights=weak(nlp))
    if not sol.success:
        raise DesignError(f"IPOPT failed at the starting orbit (theta = {math.degrees(theta0):.3g} deg): "
                          f"{status_text(sol.status)}", 0.0, sol, None, nlp=nlp)
    reached, step = theta0, math.copysign(STEP, theta - theta0)
    while reached != theta:
        nxt = theta if abs(theta - reached) <= abs(step) else reached + step
        say(f"homotopy: theta {math.degrees(nxt):.3g} deg")
        trial = nlp.solve(sol.x, nxt, lam=(sol.lam_x, sol.lam_g), weights=weak(nlp))
        if trial.success:
            sol, reached = trial, nxt
            step = math.copysign(min(abs(step) * 1.5, STEP * 2), step)
        else:
            step /= 2
            if abs(step) < MIN_STEP:
                raise DesignError(
                    f"target theta = {math.degrees(theta):.4g} deg (target.theta_deg) not reached "
                    f"({status_text(trial.status)}); "
                    f"nearest target reached: theta = {math.degrees(reached):.4g} deg",
                    1.0 - abs(theta - reached) / max(abs(theta - theta0), 1e-12), trial, reached, sol, nlp=nlp)
    return sol, f"{start.how}, then a homotopy in theta from {math.degrees(theta0):.3g} deg"


def solve_from(nlp: CycleNLP, start: Start, theta0: float, theta: float,
               say: Callable[[str], None] = lambda m: None, weak_first: bool = False) -> tuple[Solution, str]:
    """Solve at ``theta`` from one start: directly (unless ``weak_first``); else with weak regularisation
    then a polish; else by the homotopy from the start's own inclination. Raises :class:`DesignError` when
    all fail."""
    if not weak_first:
        sol = nlp.solve(start, theta)
        if sol.success:
            return sol, start.how
    sol = nlp.solve(start, theta, weights=weak(nlp))
    if sol.success:
        return polish(nlp, sol, start.how + " (weak regularisation first)", theta)
    if abs(theta0 - theta) < MIN_STEP:
        raise DesignError(f"IPOPT failed from {start.how}: {status_text(sol.status)}", 0.0, sol, None, nlp=nlp)
    sol, how = homotopy(nlp, start, theta0, theta, say)
    return polish(nlp, sol, how, theta)


__all__ = ["DesignError", "homotopy", "polish", "solve_from", "status_text"]
