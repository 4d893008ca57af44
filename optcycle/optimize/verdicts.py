"""The stages after a design (docs/model.md section 9), as methods of :class:`~optcycle.optimize.solve.Designer`:
its verification and Monte-Carlo, and where the Monte-Carlo misses an error goal, the floors of that goal and the
floor's designs, each judged by its own Monte-Carlo: one that meets every goal is the design, and where none does,
one that misses no goal the cost's optimum meets and measures less than it."""

from __future__ import annotations

from typing import Sequence

import numpy as np

from ..result import Result
from .floor import ROWS as FLOOR_GOALS
from .floor import floors
from .joint import FLOOR_COST, JointNLP
from .nlp import Solution


class Verdicts:
    """Mixed into the designer: uses its ``problem``, ``result``, ``joint``, ``joint_medians``, the Monte-Carlo's
    settings and the joint stages' ``_joint_nlp``, ``_steady_floor`` and ``_window_design``."""

    def _judged(self, sol: Solution, final: Solution, final_nlp, gains, how: str, theta: float, theta_deg: float,
                verify_cycles: int | None, progress, initial_run: bool, unreachable: Sequence[str] = ()
                ) -> tuple[Result, Solution]:
        """The design verified and, with an uncertainty set, judged by its Monte-Carlo; where it misses an error
        goal, the floors, and a floor's design where that meets every goal or misses less (:meth:`_floor_design`).
        ``unreachable``: the modes out of reach of the feedback (the result's ``solver.unreachable``)."""
        pb = self.problem
        self._say("verifying by simulation")
        result = self.result(final, how, theta_deg, verify_cycles or pb.simulation.cycles, progress, gains,
                             initial_run, nlp=final_nlp, unreachable=unreachable)
        if self.monte_carlo and pb.uncertainty is not None and result.verification.passed:
            from ..montecarlo import monte_carlo
            from ..verdict import missed_goals, verdict

            self._say("Monte-Carlo against the uncertainty set ...")
            mc = monte_carlo(result, mapper=self.mapper, progress=self.mc_progress)
            if self.on_monte_carlo is not None:
                self.on_monte_carlo(mc)
            missed = [g for g in missed_goals(pb, mc, result.model) if g in FLOOR_GOALS]
            found, at_floor = self._floors(missed, theta, final, final_nlp, result.model) if missed else ({}, {})
            met = self._floor_design(at_floor, found, mc, result, how, verify_cycles or pb.simulation.cycles,
                                     progress, initial_run, self.joint_medians)
            if met is not None:                       # a floor's design meets every goal, or misses less: the design
                result, mc, at, every = met
                at = self.joint.point_of(at)          # a map's warm start: the joint NLP's point
                at.plate_solution, sol = getattr(sol, "plate_solution", None), at
                found = {} if every else found
            mc = {**mc, "floors": {result.model: found}} if found else mc
            result = result.model_copy(update={"robustness": verdict(pb, mc)})
        return result, sol

    def _floors(self, missed: list[str], theta: float, final: Solution, final_nlp, model: str) -> tuple[dict, dict]:
        """The floors of the missed error goals (:func:`.floor.floors`): the jitter's, and where the design is the
        joint NLP's, its steady floor beside each (:meth:`_steady_floor`); and the steady floors' solutions."""
        self._say(f"the floor of {', '.join(missed)}: the smallest spread the timing jitter leaves")
        found = floors(self.problem, model, missed, theta, final.plate, np.asarray(final.values["s"], float))
        designs = {}
        J, start = final_nlp, final
        if isinstance(J, JointNLP) and J.shots:           # the shot cycles hold the start-up, not the steady spread:
            J = self._joint_nlp()                         # without them the floor is no higher, so still a floor
            start = J.point_of(final, shot=0.0)
        for g in found if isinstance(J, JointNLP) else ():
            steady, at = self._steady_floor(J, start, theta, g)
            if steady is not None:
                found[g]["steady"] = steady
            if at is not None and not steady["limits_broken"]:
                designs[g] = [d for d in (self._window_design(at, theta, g), at) if d is not None]
        return found, designs

    def _floor_design(self, designs: dict, found: dict, mc: dict, result: Result, how: str, cycles: int, progress,
                      initial_run: bool, nlp) -> tuple[Result, dict, Solution, bool] | None:
        """Each steady floor's candidates (:meth:`_floors`: the design nearest it, :meth:`_window_design`, then the
        floor's own solution) as the design, verified and judged by its own Monte-Carlo: the first that meets every
        goal, as ``(result, Monte-Carlo, solution, True)``. Where none does, the one that misses no goal the cost's
        optimum meets and measures the least of its floor's goal, below the optimum's, as ``(..., False)`` (its
        floors said in the verdict); ``None`` where none is better (the cost's optimum stays the design). Each
        floor keeps the smallest error its candidates measured in ``found``."""
        from ..montecarlo import median_interval, monte_carlo
        from ..verdict import measured, measured_text, missed_goals

        pb = self.problem
        figures = measured_text(pb, mc, result.model, FLOOR_GOALS)
        base_missed = set(missed_goals(pb, mc, result.model))
        before = f"{how}; at the cost's optimum the Monte-Carlo missed {', '.join(sorted(base_missed))} ({figures})"
        judged = sorted(base_missed & set(FLOOR_GOALS))
        better, least = None, {g: measured(pb, mc, result.model, g) for g in judged}
        for goal, candidates in designs.items():
            steady = found[goal]["steady"]
            for k, at in enumerate(candidates):
                window = len(candidates) > 1 and k == 0
                what = ("the one nearest the steady floor of" if window else "the steady floor of") + f" {goal}"
                self._say(f"{what} as the design: verifying it and its Monte-Carlo")
                spread = "the median in the Monte-Carlo's window" if window else "its predicted spread"
                text = (f"{before}: the design is {what} (the joint NLP minimising {spread} beside "
                        f"{FLOOR_COST[-1]:g} of the cost, {at.status})")
                trial = self.result(at, text, result.problem.target.theta_deg, cycles, progress,
                                    nlp.gains_of(at.values), initial_run, nlp)
                if not trial.verification.passed:
                    steady.setdefault("measured_missed", ["verification"])
                    continue
                mc2 = monte_carlo(trial, mapper=self.mapper, progress=self.mc_progress)
                value, missed = measured(pb, mc2, trial.model, goal), missed_goals(pb, mc2, trial.model)
                if not missed or steady.get("measured") is None or (value is not None and value < steady["measured"]):
                    steady["measured"], steady["measured_missed"] = value, missed
                    drawn = [r for r in mc2["samples"] if r["model"] == trial.model]
                    interval = median_interval(drawn, goal, mc2["transient"], mc2["seed"])
                    steady["measured_interval"] = None if interval is None else list(interval)
                if missed:                            # better: no new miss, none worse, its own goal less
                    now = {g: measured(pb, mc2, trial.model, g) for g in judged}
                    if (set(missed) <= base_missed and None not in now.values()
                            and all(now[g] <= least[g] for g in judged) and now[goal] < least[goal]):
                        better, least = (trial, mc2, at), now
                    continue
                if self.on_monte_carlo is not None:
                    self.on_monte_carlo(mc2)
                return trial, mc2, at, True
        if better is not None and self.on_monte_carlo is not None:
            self.on_monte_carlo(better[1])
        return None if better is None else (*better, False)
