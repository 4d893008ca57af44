"""Telling the user what binds and why (issue: limits and active constraints in every result).

- :func:`active`: the constraints and bounds that hold with equality at the optimum and carry a nonzero
  IPOPT multiplier, named as in the problem file (``limits.accel``, ``bounds.dt2``, ``object.mu``, ...).
- :func:`violations`: what a failed solve's last point violates, by how much, in physical terms, and
  which problem-file key would move it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..plates import LIFTOFF_SEGMENT, LIMITED, STAGE_SEGMENTS, peaks, return_segment
from ..problem import STATE_NAMES, Problem
from .builders import violated
from .nlp import CycleNLP, Solution

LAM_TOL = 1e-8
"""A multiplier above this (relative to the objective's scale) marks a constraint as active."""
AT_BOUND = 1e-6
"""Relative distance to a bound that counts as 'at the bound'."""

WHAT = {
    "friction_roll": ("the friction cone in the roll, |f| <= mu N less its margin (design.friction_margin; the joint NLP: "
                      "3 predicted sd)", "object.mu"),
    "friction_hop": ("the friction cone in the hop, |f| <= mu N less its margin (design.friction_margin; the joint NLP: "
                     "3 predicted sd)", "object.mu"),
    "normal_roll": ("N >= 0 in the roll", ""),
    "normal_hop": ("N >= 0 in the hop", ""),
    "normal_tail": ("N >= 0 before lift-off", ""),
    "clearance": ("the disk above the plate in flight", ""),
    "apex": ("the flight apex", "limits.apex"),
    "dt3": ("the plate's return lasts at least 1 ms", ""),
    "event_order": ("lift-off inside the hop", ""),
    "liftoff_gap_accel": ("no re-contact at lift-off (rigid)", ""),
}
WORDS = {"accel": "acceleration"}
"""A limited plate quantity in words, where its name is short for one."""


@dataclass(frozen=True)
class Binding:
    """A constraint or bound active at the optimum."""

    name: str          # the NLP's family or variable block, e.g. "hop_accel", "p.dt2"
    key: str           # the problem-file key that sets it, e.g. "limits.accel", "bounds.dt2"
    what: str          # in words, with the value where it helps

    def text(self) -> str:
        return f"{self.what} [{self.key}]" if self.key else self.what


def _family_what(name: str, key: str) -> str:
    copy, _, name = name.rpartition(".")
    if copy:
        return f"{_family_what(name, key)} (scenario copy {copy})"
    if name in WHAT:
        return WHAT[name][0]
    if name.startswith("chance_"):
        return f"mean + 3 predicted sd of {name.removeprefix('chance_').replace('_', ' ')} within its limit"
    if name == "landing":
        return "the landing angle within limits.max_landing_deg (mean + 3 predicted sd)"
    seg, _, q = name.partition("_")
    if q in LIMITED:
        return f"the plate's {seg} peak {WORDS.get(q, q)}"
    return name


def belongs(nlp: CycleNLP, sol: Solution) -> bool:
    """Is ``sol`` a point of ``nlp`` (its unknowns and constraints)? A simpler rung's NLP has others."""
    return sol.x.size == nlp.lbx.size and sol.g.size == sol.lam_g.size == nlp.lbg.size


def _check(nlp: CycleNLP, sol: Solution) -> None:
    if not belongs(nlp, sol):
        raise ValueError(f"a point of another NLP ({sol.x.size} unknowns, {sol.g.size} constraints) explained with "
                         f"one of {nlp.lbx.size} unknowns and {nlp.lbg.size} constraints")


def active(nlp: CycleNLP, sol: Solution) -> list[Binding]:
    """Inequality families and variable bounds active at the solution (nonzero multiplier, at the bound)."""
    _check(nlp, sol)
    out: list[Binding] = []
    scale = max(1.0, float(np.max(np.abs(sol.lam_g))) if sol.lam_g.size else 1.0) * LAM_TOL
    for fam in nlp.families:
        if fam.structural:                      # an equation of the cycle's own, never a limit that binds
            continue
        i, j = fam.start, fam.stop
        g, lam = sol.g[i:j], sol.lam_g[i:j]
        lo, hi = nlp.lbg[i:j], nlp.ubg[i:j]
        span = np.maximum(1.0, np.abs(g))
        at = ((np.abs(g - lo) <= AT_BOUND * span) & np.isfinite(lo)) | ((np.abs(hi - g) <= AT_BOUND * span) & np.isfinite(hi))
        if np.any(at & (np.abs(lam) > scale)):
            out.append(Binding(fam.name, fam.key, _family_what(fam.name, fam.key)))
    out += _active_bounds(nlp, sol, scale)
    return out


def _active_bounds(nlp: CycleNLP, sol: Solution, scale: float) -> list[Binding]:
    V, pb = nlp.vars, nlp.problem
    out = []

    def hit(block: str) -> list[tuple[int, str]]:
        sl = V.slice(block)
        x, lam, lb, ub = sol.x[sl], sol.lam_x[sl], nlp.lbx[sl], nlp.ubx[sl]
        res = []
        for i in range(x.size):
            if lb[i] == ub[i] or abs(lam[i]) <= scale:
                continue
            tol = AT_BOUND * max(1.0, abs(x[i]))
            if abs(x[i] - lb[i]) <= tol:
                res.append((i, "lower"))
            elif abs(ub[i] - x[i]) <= tol:
                res.append((i, "upper"))
        return res

    names = pb.plate_family.names
    units = pb.plate_family.units()
    for i, side in hit("p"):
        k = names[i]
        out.append(Binding(f"p.{k}", f"bounds.{k}",
                           f"{k} at its {side} bound {sol.x[V.slice('p')][i]:.4g} {units[k]}"))
    for i, side in hit("s"):
        if i == 0:
            out.append(Binding("s.theta", "limits.max_landing_deg",
                               f"theta* at the landing limit {math.degrees(sol.x[V.slice('s')][0]):.4g} deg"))
    nfb = len(nlp.fb_params)
    for block, cols in (("K", list(STATE_NAMES)), ("K_i", [STATE_NAMES[i] for i in nlp.err_idx])):
        if block not in V:
            continue
        for i, side in hit(block):
            r, c = i % nfb, i // nfb
            out.append(Binding(block, "feedback.max_correction",
                               f"the gain {block}[{nlp.fb_params[r]}, {cols[c]}] at its {side} bound"))
    if "gamma" in V and nlp.objective.minimises_gamma and hit("gamma"):
        out.append(Binding("gamma", "design.rho_floor", f"the radius held at its floor design.rho_floor = "
                                                         f"{pb.design.rho_floor:g} (the rest goes to normality and small gains)"))
    return out


def _limit_text(seg: str, q: str, value: float, limit: float) -> str:
    unit = {"speed": "m/s", "accel": "m/s^2", "stroke": "m", "jerk": "m/s^3"}[q]
    word = WORDS.get(q, q)
    why = (": a hop lifts off only when the plate decelerates faster than g, and the hop's rise and duration set how "
           "hard it must" if seg == LIFTOFF_SEGMENT and q == "accel" else "")
    return f"the {seg} needs a peak {word} of {value:.4g} {unit} > limits.{q} = {limit:g} {unit}{why}"


def violations(nlp: CycleNLP, sol: Solution, tol: float = 1e-6) -> list[str]:
    """What the point ``sol`` violates, in physical terms where they are known, with the key to change: the
    limits and physics first; the cycle's own equations (shooting, periodicity, stability) in one phrase."""
    _check(nlp, sol)
    pb: Problem = nlp.problem
    out, structural = [], []
    for fam, worst in violated(nlp, sol.g, tol):
        base = fam.name.rpartition(".")[2]
        if fam.structural:
            structural.append(base.rstrip("0123456789"))
            continue
        seg, _, q = fam.name.partition("_")
        if q in LIMITED and seg in STAGE_SEGMENTS and sol.plate is not None:
            segment = (sol.plate.segment(seg) if seg != "return"
                       else return_segment(sol.flight_law[0], sol.flight_law[1], sol.plate.hop_rise))
            try:
                value = peaks(segment)[q]
            except (ValueError, ZeroDivisionError):
                value = math.nan
            limit = getattr(pb.limits, q)
            if math.isfinite(value) and value > limit:
                out.append(_limit_text(seg, q, value, limit))
                continue
        if fam.name.startswith("friction"):
            out.append(f"{WHAT[fam.name][0]}: violated (raise object.mu if the plate allows, or lower "
                       f"design.friction_margin = {pb.design.friction_margin:g})")
            continue
        what = _family_what(fam.name, fam.key)
        key = f" [{fam.key}]" if fam.key else ""
        out.append(f"{what}: violated by {worst:.2g}{key}")
    if structural:
        out.append("the cycle's own equations do not close there (" + ", ".join(dict.fromkeys(structural)) + ")")
    return out


def summary(nlp: CycleNLP, sol: Solution | None, reached: Solution | None = None,
            reached_deg: float | None = None) -> str:
    """One phrase for a failed design: what binds at the nearest target reached, what the best point
    violates. A point that is not one of ``nlp``'s is left out (the phrase is part of an error message)."""
    parts = []
    if reached is not None and belongs(nlp, reached):
        binding = [b.text() for b in active(nlp, reached) if b.key]
        if binding:
            at = f" at the nearest target reached ({reached_deg:.4g} deg)" if reached_deg is not None else ""
            parts.append(f"active{at}: " + "; ".join(binding))
    if sol is not None and belongs(nlp, sol):
        v = violations(nlp, sol)
        if v:
            parts.append("the best point violates: " + "; ".join(v))
    return ". ".join(parts)


__all__ = ["Binding", "active", "belongs", "summary", "violations"]
