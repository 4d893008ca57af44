"""Continuation in the design's structure: a robust design is hard for IPOPT from a cold start (an
unstable hand-tuned plate, five integrator and state modes, scenario copies), and easy
from a nearby verified design. The ladder solves simpler problems first, each started from the previous
one's solution:

1. the nominal cycle with proportional feedback and the problem's objective minimising the radius
   (``jury``), no noise term, no scenarios: the design optcycle has always made reliably;
2. the problem itself (integral action, the noise cost, the objective it asks for, every scenario copy).

The orbit of each copy is re-simulated for the next rung (its fixed point with the previous plate and
gains), so every start is an exact orbit with exact sensitivities.
"""

from __future__ import annotations

import numpy as np

from ..analysis import AnalysisError, find_fixed_point
from ..feedback import FeedbackLaw
from ..problem import Problem
from ..simulator import PhaseError, Simulator
from .nlp import CycleNLP, Solution, Start
from .starts import StartError, periodic_orbit


def rungs(problem: Problem) -> list[tuple[Problem, bool]]:
    """The simpler problems to solve first, as (problem, open loop), simplest first; empty when the problem
    is simple already. A robust design starts from the blind (open-loop) optimum: a plate motion that is
    nearly stable by itself needs little gain, and little gain amplifies little noise (docs/model.md section 8)."""
    fb = problem.feedback
    if problem.uncertainty is None and (fb is None or fb.integral is None):
        return []
    if problem.uncertainty is not None and problem.feedback is None:
        return []
    design = {**problem.design.model_dump(), "objective": "jury", "defect_weight": 0.0}
    simple = problem.with_changes(uncertainty=None, design=design, feedback=None)
    return [(simple, True)]


def start_from(nlp: CycleNLP, prev: CycleNLP, sol: Solution, how: str) -> Start:
    """A start for ``nlp`` from a solution of a simpler NLP of the same problem: the plate, the nominal orbit,
    the gain (integrators' gains from LQR on the new map), every scenario copy's own orbit."""
    plate = sol.plate
    s = np.asarray(sol.values["s"], float)
    sim = Simulator(nlp.cycle)
    try:
        rec = sim.cycle_map(s, plate)
    except PhaseError as exc:
        raise StartError(f"the previous rung's orbit cannot be simulated: {exc}") from None
    K, _ = prev.gains(sol)
    copies = []
    for j in range(1, len(nlp.scenarios)):
        copies.append(_copy_orbit(nlp, j, plate, s, K))
    defects = []
    for j, tr in enumerate(nlp.trs_defect, 1):            # each scenario's first cycle from s* with p*
        try:
            defects.append(tr.initial_w(Simulator(nlp.cycles[j]).cycle_map(s, plate, strict=False)))
        except PhaseError as exc:
            raise StartError(f"scenario {nlp.scenarios[j].name}: its first cycle from s* cannot be simulated: "
                             f"{exc}") from None
    w = nlp.tr.initial_w(rec)
    return Start(plate, s, w, K=K, K_i=None, how=how, copies=copies, defects=defects)


def _copy_orbit(nlp: CycleNLP, j: int, plate, s: np.ndarray, K: np.ndarray | None):
    """Scenario copy ``j``'s orbit: with integral action periodic at the target with the corrected
    parameters solved for; with proportional feedback the closed loop's own fixed point."""
    sim = Simulator(nlp.cycles[j])
    tr = nlp.trs[j]
    pb = nlp.problem
    if nlp.integral is not None and nlp.fb_params:
        loose = pb.with_changes(bounds={**pb.bounds, **{k: (-1.0, 1.0) for k in nlp.fb_params
                                                         if k not in pb.bounds}})
        try:
            pz, sz, rec = periodic_orbit(sim, loose, plate, float(s[0]), float(s[1]), knobs=nlp.fb_params[:2])
            return sz, tr.initial_w(rec), np.array([pz[k] for k in nlp.fb_params])
        except StartError:
            pass
    try:
        law = None if K is None else FeedbackLaw(nlp.fb_params, K, s, plate)
        fp = find_fixed_point(sim, plate, s, law)
        p_j = plate if law is None else law.plate(fp.s)
        rec = sim.cycle_map(fp.s, p_j)
        return fp.s, tr.initial_w(rec), np.array([p_j[k] for k in nlp.fb_params]) if nlp.fb_params else None
    except (AnalysisError, PhaseError):
        rec = sim.cycle_map(s, plate, strict=False)            # the nominal orbit as a rough start
        return s, tr.initial_w(rec), np.array([plate[k] for k in nlp.fb_params]) if nlp.fb_params else None


__all__ = ["rungs", "start_from"]
