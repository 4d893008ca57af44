"""One point of a range map (:mod:`.continuation`): the problem at one limit value, the design and verification
at one target (:func:`attempt`), and what its verdict or its failure says (:func:`classify`, the one place that
explains a point's failure)."""

from __future__ import annotations

import json
import traceback
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .plates import SEGMENTS
from .problem import Problem
from .ranges import LIMIT_UNITS
from .result import Result

SWEEPABLE = tuple(LIMIT_UNITS)
"""Limits a map may sweep: NLP parameters, so one built NLP serves every value."""
INITIAL_RUN = False
"""Map points skip the verification's run from the problem file's initial state: it decides nothing (a
warning for the convergence figure), the map's targets are mostly far from that state, and it is 30 of the
verification's 68 simulated cycles. ``verification.initial`` is null in each cycle.json;
``optcycle.verify(path)`` runs it."""

# --- the problem at one limit value --------------------------------------------------------------

def structure_key(problem: Problem) -> str:
    """What a built Designer depends on: the problem without its target, initial state and the
    sweepable limits (those are NLP parameters and variable bounds, set at solve time)."""
    d = problem.model_dump(mode="json")
    d.pop("target", None)
    d.pop("initial", None)
    for k in SWEEPABLE:
        d["limits"].pop(k, None)
    return json.dumps(d, sort_keys=True)


def problem_at(problem: Problem, limit: str | None, value: float | None) -> Problem:
    """The problem with ``limits.<limit> = value`` (validated again)."""
    if limit is None:
        return problem
    lim = problem.limits.model_dump()
    lim[limit] = float(value)
    return problem.with_changes(limits=lim)


# --- one point ---------------------------------------------------------------------------------------

@dataclass
class Attempt:
    """A target tried by a chain: the verdict, and what a neighbour can start from."""

    theta_deg: float
    kind: str
    status: str
    reason: str
    result: Result | None = None
    solution: Any = None                  # the NLP's Solution when IPOPT solved (a warm start)
    start: str = ""
    iterations: int | None = None

    @property
    def verified(self) -> bool:
        return self.status == "verified"

    @property
    def solved(self) -> bool:
        return self.solution is not None


def classify(problem: Problem, theta_deg: float, *, result: Result | None = None, error: Exception | None = None,
             nlp=None) -> tuple[str, str]:
    """``(status, reason)`` of a point: from its result (designed), or from the solver's failure and IPOPT's
    last point (``error.solution``). The one place that explains failures."""
    lim = problem.limits
    if abs(theta_deg) > lim.max_landing_deg:
        return "unreachable", (f"unreachable: |theta| = {abs(theta_deg):g} deg > limits.max_landing_deg = "
                               f"{lim.max_landing_deg:g} deg (the disk lands at theta*; the collision map needs "
                               "|theta| < 90 deg)")
    if result is not None:
        v = result.verification
        if v.passed and result.spectral_radius < 1:
            return "verified", ""
        fails = list(v.failures) or [f"spectral radius {result.spectral_radius:.4g} >= 1"]
        more = f" (and {len(fails) - 1} more)" if len(fails) > 1 else ""
        return "verification_failed", f"verification failed: {fails[0]}{more}"
    from .optimize.builders import violated
    from .optimize.homotopy import status_text

    sol = getattr(error, "solution", None)
    ipopt = f"IPOPT: {status_text(sol.status)}" if sol is not None else str(error)
    viol = violated(nlp, sol.g) if sol is not None and nlp is not None else []
    others = ", ".join(f.name for f, _ in viol[:3]) + (f" and {len(viol) - 3} more" if len(viol) > 3 else "")
    limit = next(((f.key[7:], f.name, "violated") for f, _ in viol
                  if f.key.startswith("limits.") and f.key[7:] in LIMIT_UNITS), None)
    if limit is None and sol is not None:
        limit = _at_bound(problem, sol, nlp)
    if limit is not None:
        name, fam, how = limit
        seg, _, q = fam.partition("_")
        peak = ""
        if sol.plate is not None and seg in SEGMENTS and q in ("speed", "accel", "stroke"):
            from .plates import peaks
            peak = f", the {seg}'s peak {q} {peaks(sol.plate.segment(seg))[q]:.4g} {LIMIT_UNITS[name]}"
        rest = f", while it violates {others}" if how == "at its bound" and others else ""
        return "limit_active", (f"limit active: limits.{name} = {getattr(lim, name):g} {LIMIT_UNITS[name]} {how} at "
                                f"IPOPT's last point ({fam}{peak}){rest}; {ipopt}")
    return "no_cycle", f"no cycle: {error}" + (f"; IPOPT's last point violates {others}" if others else "")


AT_BOUND = 1e-3
"""A hardware limit is at its bound when the plate's peak is within this fraction of it."""


def _at_bound(problem: Problem, sol, nlp) -> tuple[str, str, str] | None:
    """A stage limit that IPOPT's last point presses against (the roll's and hop's closed-form peaks; the
    flight apex from its constraint rows, in metres)."""
    from .plates import peaks

    lim = problem.limits
    if sol.plate is not None:
        for seg in reversed(SEGMENTS):             # the hop first: where the stage's limits bind most
            pk = peaks(sol.plate.segment(seg))
            for q in ("accel", "speed", "stroke"):
                if pk[q] >= (1 - AT_BOUND) * getattr(lim, q):
                    return q, f"{seg}_{q}", "at its bound"
    for fam in nlp.families if nlp is not None else ():
        if fam.key == "limits.apex" and float(np.max(sol.g[fam.start:fam.stop] - nlp.ubg[fam.start:fam.stop])) > -1e-6:
            return "apex", fam.name, "at its bound"
    return None


def attempt(designer, theta_deg: float, warm: Attempt | None, kind: str = "grid") -> Attempt:
    """Design and verify at ``theta_deg``: cold (``warm`` None) or warm from a solved neighbour only."""
    from .optimize.homotopy import DesignError

    pb = designer.problem
    status, reason = classify(pb, theta_deg)
    if status == "unreachable":
        return Attempt(theta_deg, kind, status, reason)
    how = "cold" if warm is None else f"warm from theta = {warm.theta_deg:g} deg"
    try:
        result, sol = designer.design_with_solution(theta_deg, warm=None if warm is None else warm.solution,
                                                    fallback=warm is None, initial_run=INITIAL_RUN)
    except DesignError as exc:
        status, reason = classify(pb, theta_deg, error=exc, nlp=designer.nlp if exc.nlp is None else exc.nlp)
        it = exc.solution.iterations if exc.solution is not None else None
        return Attempt(theta_deg, kind, status, reason, start=how, iterations=it)
    except Exception as exc:          # a bug on one point must not cost the whole map
        where = traceback.extract_tb(exc.__traceback__)[-1]
        return Attempt(theta_deg, kind, "error", f"internal error: {type(exc).__name__}: {exc} "
                       f"({Path(where.filename).name}:{where.lineno})", start=how)
    status, reason = classify(pb, theta_deg, result=result)
    start = how if warm is None else how + ("" if result.solver["start"] == "warm start" else
                                            f" ({result.solver['start']})")
    return Attempt(theta_deg, kind, status, reason, result, sol, start, sol.iterations)


__all__ = ["AT_BOUND", "Attempt", "INITIAL_RUN", "SWEEPABLE", "attempt", "classify", "problem_at", "structure_key"]
