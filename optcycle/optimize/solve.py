"""Design a cycle end to end: starts, the NLP (with a homotopy when needed), refinement, verification,
the result. Angles in the public methods are degrees, as in the files and on the command line."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

import numpy as np

from ..feedback import FeedbackLaw, Integral
from ..plates import LIFTOFF_SEGMENT
from ..problem import STATE_NAMES, Problem
from ..result import BindingOut, FeedbackOut, IntegralOut, Result, complex_list
from ..simulator import PhaseError, Simulator
from ..verification import RESIDUAL_TOL, Design, verify
from . import explain, robust
from .gains import closed_map
from .prediction import broken as gains_broken
from .homotopy import DesignError, solve_from, status_text
from .joint import JointNLP
from .jointstages import JointStages
from .verdicts import Verdicts
from .nlp import CycleNLP, Solution, grid_key
from .ladder import rungs, start_from
from .starts import StartError, multistart

MAX_REFINEMENTS = 2
@dataclass
class Designer(JointStages, Verdicts):
    """A built NLP and simulator for one problem, reusable across targets (warm starts). The joint NLP's stages
    (:class:`.jointstages.JointStages`) and the verdict's (:class:`.verdicts.Verdicts`) are its methods too. It
    never changes its problem nor replaces an NLP it built: a refinement gives a finer designer (:meth:`refined`)."""

    problem: Problem
    nlp: CycleNLP
    sim: Simulator
    say: Callable[[str], None] | None = None      # progress messages (starts, homotopy steps)
    monte_carlo: bool = True                      # run the problem's Monte-Carlo (when it declares a set)
    mapper: Callable | None = None                # runs the Monte-Carlo's runs (default: here, in order)
    mc_progress: Callable[[int, int], None] | None = None       # runs done of all, when run here
    on_monte_carlo: Callable[[dict], None] | None = None        # given the Monte-Carlo's data (its figures want it)
    joint: Any = None                             # the joint NLP (built on first use); False: the sequential design
    joint_shot: dict = field(default_factory=dict)  # the joint NLPs with the corners' first cycles shot, by count
    joint_medians: Any = None                     # the joint NLP with the steady medians (a steady floor's last step)
    finer: dict = field(default_factory=dict)     # the designers refined from this one (:meth:`refined`), by grid

    def _say(self, msg: str) -> None:
        if self.say is not None:
            self.say(msg)

    @classmethod
    def build(cls, problem: Problem, model: str | None = None, open_loop: bool | None = None,
              nominal: bool = False) -> "Designer":
        """The designer of a problem. With an uncertainty set and feedback: the plate NLP, then the gains by H2
        against the set's noise (:mod:`.robust`), robust (a copy of the cycle per scenario, and the Monte-Carlo
        in the verdict) unless ``nominal`` (the nominal copy alone, no Monte-Carlo). Otherwise one NLP with
        the gain inside."""
        if not problem.free_parameters():
            raise DesignError("no plate parameter has design bounds: add `bounds:` to the problem file")
        robust = not nominal and problem.uncertainty is not None
        if robust and (open_loop or problem.feedback is None) and problem.uncertainty.goals is not None:
            raise DesignError(
                "a robust blind (open-loop) design cannot meet the uncertainty set's goals: without feedback the "
                "position mode is neutral (docs/model.md section 5), so X drifts under the set's parameter errors and "
                "random-walks under its timing jitter, and uncertainty.goals.X_err cannot hold; --open-loop --nominal designs the "
                "nominal blind cycle, and feedback: in the problem file the robust one")
        plate_only = problem.uncertainty is not None and problem.feedback is not None and not open_loop
        nlp = CycleNLP(problem, model, open_loop, robust=robust, plate_only=plate_only)
        return cls(problem, nlp, Simulator(nlp.cycle), monte_carlo=not nominal)

    def refined(self, problem: Problem) -> "Designer":
        """The designer of ``problem``, this one's on another discretisation (a refinement, :meth:`_refine`): its
        NLP rebuilt, the simulator shared, built once and kept in :attr:`finer`, the one record every designer
        refined from the same one shares; its messages and Monte-Carlo settings this one's. No designer changes its
        own problem or NLPs: a design at one target does not change how the next is started."""
        key = grid_key(problem)
        d = self.finer.get(key)
        if d is None:
            d = self.finer[key] = Designer(problem, self.nlp.rebuilt(problem), self.sim,
                                           joint=False if self.joint is False else None, finer=self.finer)
        d.say, d.monte_carlo, d.mapper = self.say, self.monte_carlo, self.mapper
        d.mc_progress, d.on_monte_carlo = self.mc_progress, self.on_monte_carlo
        return d

    def _at(self, warm: Solution | None) -> "Designer":
        """The designer a warm start is a point of: this one, or the one on the finer grid it was refined to."""
        grid = getattr(warm, "grid", ())
        if not grid or grid == grid_key(self.problem):
            return self
        return self.refined(self.problem.with_changes(
            discretisation={name: {"nodes": nodes, "steps": steps} for name, nodes, steps in grid}))

    def variant(self, problem: Problem) -> "Designer":
        """A designer for another problem of the same structure (other limits, bounds or gain bound), sharing
        this one's NLP and simulator: no rebuild (a sweep over a hardware limit)."""
        return Designer(problem, self.nlp.view(problem), self.sim, self.say, self.monte_carlo, self.mapper,
                        self.mc_progress, self.on_monte_carlo)

    # --- solve ------------------------------------------------------------------------------
    def solve(self, theta: float, warm: Solution | None = None, fallback: bool = True) -> tuple[Solution, str]:
        """Solve at the target inclination ``theta`` (rad); returns the solution and how it was started.

        With ``warm`` and ``fallback=False`` a failed warm start is the answer (a :class:`DesignError`
        carrying IPOPT's last point), not followed by cold starts: a continuation wants to know that the
        neighbour's branch ends, and does not pay for a multistart at every point beyond it."""
        if warm is not None and warm.x.size != self.nlp.lbx.size:
            warm = None                                # a point of the joint NLP (a rescued design): start cold
        if warm is not None:
            sol = self.nlp.solve(warm.x, theta, lam=(warm.lam_x, warm.lam_g))
            if sol.success:
                return sol, "warm start"
            if not fallback:
                raise DesignError(f"the warm-started solve failed: {status_text(sol.status)}", 0.0, sol, None,
                                  nlp=self.nlp)
        failures: list[DesignError] = []
        for rung, open_loop in rungs(self.problem):
            try:
                return self._from_rung(rung, open_loop, theta)
            except (DesignError, StartError) as exc:
                failures.append(exc if isinstance(exc, DesignError) else DesignError(str(exc)))
        base = self.nlp.cycle.plate(self.problem.plate.values())
        for k, (start, theta0) in enumerate(multistart(self.sim, self.nlp.tr, self.problem, base, theta,
                                                       self.nlp.open_loop), 1):
            self._say(f"start {k}: {start.how}")
            try:
                return solve_from(self.nlp, start, theta0, theta, self._say)
            except (DesignError, StartError) as exc:
                failures.append(exc if isinstance(exc, DesignError) else DesignError(f"from {start.how}: {exc}"))
        if not failures:
            raise DesignError("no starting orbit: neither the problem's plate parameters (plate) nor random ones "
                              "inside its bounds (bounds) have a fixed point near the target (target.theta_deg)")
        best = max(failures, key=lambda e: e.progress)
        nlp = self.nlp if best.nlp is None else best.nlp          # a rung's point is explained by the rung's NLP
        why = best.why or explain.summary(nlp, best.solution, best.reached_solution,
                                          None if best.reached is None else math.degrees(best.reached))
        raise DesignError(best.message, best.progress, best.solution, best.reached, best.reached_solution, nlp, why,
                          tried=sum(e.tried or 1 for e in failures))

    def _from_rung(self, rung: Problem, open_loop: bool, theta: float) -> tuple[Solution, str]:
        """Solve a simpler problem first (:mod:`.ladder`) and start this one from its solution."""
        self._say(f"first the nominal cycle {'open loop' if open_loop else 'with proportional feedback'} "
                  "(the ladder's first rung)")
        simple = Designer.build(rung, self.nlp.model, open_loop, nominal=True)
        simple.say = self.say
        prev, how = simple.solve(theta)
        start = start_from(self.nlp, simple.nlp, prev, f"{how}; then the problem itself from that design")
        if self.nlp.plate_only:
            n = len(self.nlp.scenarios)
            self._say("then the robust plate, every scenario copy with it" if n > 1 else "then the plate NLP")
            sol, how = solve_from(self.nlp, start, theta, theta, self._say)
            return sol, how + (f"; the robust plate with {n} copies (the nominal and {n - 1} scenarios)" if n > 1
                               else "; the plate NLP (nominal copy)")
        # the gains and the orbits first, the plate held where the first rung left it; then all of it
        held = self.problem.with_changes(plate={**self.problem.plate.model_dump(), **prev.plate.floats()}, bounds={})
        self._say("then the gains and orbits with that plate held, then everything")
        sol, how = solve_from(self.nlp.view(held), start, theta, theta, self._say, weak_first=True)
        free = self.nlp.solve(sol.x, theta, lam=(sol.lam_x, sol.lam_g))
        if free.success:
            return free, how + "; the gains first with the plate held"
        return solve_from(self.nlp, start, theta, theta, self._say, weak_first=True)

    def design(self, theta_deg: float | None = None, warm: Solution | None = None, verify_cycles: int | None = None,
               progress=None) -> Result:
        """Design and verify a cycle at ``theta_deg`` (default: the problem's target)."""
        return self.design_with_solution(theta_deg, warm, verify_cycles, progress)[0]

    def design_with_solution(self, theta_deg: float | None = None, warm: Solution | None = None,
                             verify_cycles: int | None = None, progress=None,
                             fallback: bool = True, initial_run: bool = True) -> tuple[Result, Solution]:
        """:meth:`design`, also returning the NLP's solution (a warm start for a nearby target);
        ``fallback`` as in :meth:`solve`, ``initial_run`` as in :func:`~optcycle.verification.verify`."""
        pb = self.problem
        theta_deg = pb.target.theta_deg if theta_deg is None else float(theta_deg)
        th_max = pb.limits.max_landing_deg
        if abs(theta_deg) > th_max:
            raise DesignError(
                f"target theta = {theta_deg:.4g} deg cannot be reached: the disk lands at theta*, and landings are "
                f"admitted up to |theta| = {th_max:g} deg (limits.max_landing_deg; the collision map needs |theta| < "
                f"90 deg); nearest admissible target: theta = {math.copysign(th_max, theta_deg):g} deg")
        return self._at(warm)._designed(math.radians(theta_deg), theta_deg, warm, verify_cycles, progress, fallback,
                                        initial_run)

    def _designed(self, theta: float, theta_deg: float, warm: Solution | None, verify_cycles: int | None, progress,
                  fallback: bool, initial_run: bool) -> tuple[Result, Solution]:
        """:meth:`design_with_solution` on this designer's grid: the design (:meth:`_designing`), then its verdict
        by the designer of the grid it ended on (:meth:`_judged`)."""
        d, sol, final, final_nlp, gains, how, unreachable = self._designing(theta, warm, fallback)
        return d._judged(sol, final, final_nlp, gains, how, theta, theta_deg, verify_cycles, progress, initial_run,
                         unreachable)

    def _designing(self, theta: float, warm: Solution | None, fallback: bool):
        """The design at ``theta`` (rad): ``(designer, solution, final, NLP, gains, text, unreachable)``, the
        designer that of the grid the design ended on (this one, or one it refined to, :meth:`refined`);
        ``solution`` the plate NLP's where it has one; ``unreachable`` the modes the robust plate's gain NLP found out
        of reach of the feedback (:func:`.robust.unreachable`)."""
        d, continued, unreachable = self, None, []
        if warm is not None and self.joint is not None and warm.x.size == self.joint.lbx.size:
            continued = self._continue_joint(warm, theta)      # a neighbour's joint design: continue it
            warm = getattr(warm, "plate_solution", None)       # else the plate NLP from the neighbour's plate
        if continued is not None:
            final, final_nlp, gains, how = continued
            sol = None
        else:
            try:
                sol, how = self.solve(theta, warm, fallback)
            except DesignError as exc:
                if not self._rescuable(fallback):
                    raise
                final, final_nlp, gains, how = self._from_nominal(theta, exc)
                sol = None
            else:
                sol, how, d = self._refine(sol, how, theta)
                gains, final, final_nlp = None, sol, d.nlp
                if d.nlp.plate_only:
                    sol, gains, how, unreachable = d._gains(sol, how, theta)
                    final = sol
                    if d._rescuable(True) and unreachable:
                        how += ("; the joint NLP not tried: its certificate needs every copy's modes below "
                                "design.rho_max, and no gain on the feedback parameters moves the one named")
                    elif d._rescuable(True):
                        final, final_nlp, gains, how = d._joint(sol, gains, how, theta)
        if isinstance(final_nlp, JointNLP):
            final, final_nlp, how, d = d._refine_joint(final, final_nlp, how, theta)
            gains = final_nlp.gains_of(final.values)
        if final_nlp is not d.nlp:
            final.plate_solution = sol            # the joint design is the warm start; the plate NLP's beside it
            sol = final
        return d, sol, final, final_nlp, gains, how, unreachable

    def _gains(self, sol: Solution, how: str, theta: float):
        """The gains of a robust plate (the H2 NLP); where their predicted spreads break a limit's chance
        constraint, the plate is solved again with that limit backed off by the spread (warm, the same NLP with
        other limit parameters) and the gains designed again, at most :data:`robust.BACKOFF_ROUNDS` times. Returns
        ``(solution, (K, K_i), text, out_of_reach)``, the last the modes no gain on the feedback parameters moves
        (:func:`.robust.unreachable`; empty where the gains hold every copy)."""
        self._say("gains: the H2 NLP on every copy's Lyapunov equation")
        K, Ki, info = robust.gains_for(self.nlp, sol)
        tight, rounds = self.problem, 0
        while rounds < robust.BACKOFF_ROUNDS:
            tighter = robust.backed_off(tight, info)
            if tighter is None:
                break
            rounds += 1
            self._say(f"back-off {rounds}: the plate again with room for the predicted spreads")
            trial = self.nlp.view(tighter).solve(sol.x, theta, lam=(sol.lam_x, sol.lam_g))
            if not trial.success:
                how += f"; back-off {rounds} failed ({status_text(trial.status)})"
                break
            K2, Ki2, info2 = robust.gains_for(self.nlp, trial)
            if len(gains_broken(info2)) > len(gains_broken(info)) or not np.isfinite(info2["cost"]):
                break
            sol, K, Ki, info, tight = trial, K2, Ki2, info2, tighter
            how += f"; plate backed off ({_backoff_text(self.problem, tighter)})"
        return sol, (K, Ki), f"{how}; {robust.gain_text(info)}", info.get("unreachable", [])

    def _refine(self, sol: Solution, how: str, theta: float,
                resolve: Callable[["Designer", Problem, Solution], tuple[Solution, "Designer"] | None] | None = None
                ) -> tuple[Solution, str, "Designer"]:
        """Double the Runge-Kutta steps (up to twice) while the simulator finds the NLP's fixed point less
        exact than the verification asks: the NLP's integration error is what it sees. ``resolve(designer, problem,
        sol)`` solves the design's NLP built on the finer ``problem`` from ``sol``: ``(solution, the designer of
        that grid)``, ``None`` where it does not solve; by default the plate NLP's (a joint design's:
        :meth:`_refine_joint`). Returns the solution, the text and the designer of the grid it is a point of (this
        one, or one refined from it, :meth:`refined`)."""
        resolve = resolve or (lambda d, problem, at: d._resolve_plate(problem, at, theta))
        previous, d = math.inf, self
        for attempt in range(MAX_REFINEMENTS + 1):
            s = np.asarray(sol.values["s"], float)
            try:
                residual = float(np.max(np.abs(self.sim.cycle_map(s, sol.plate).s1 - s)))
            except PhaseError:
                return sol, how, d                   # verification will say why
            if residual <= RESIDUAL_TOL / 10 or residual > previous / 4 or attempt == MAX_REFINEMENTS:
                return sol, how, d                   # exact enough, not an integration error, or enough
            previous = residual
            finer = {name: {"nodes": grid.nodes, "steps": 2 * grid.steps} for name, grid in d.problem.discretisation}
            out = resolve(d, d.problem.with_changes(discretisation=finer), sol)
            if out is None:
                return sol, how, d
            sol, d = out
            how += (f"; refined to {'/'.join(str(g['steps']) for g in finer.values())} steps (fixed-point residual was "
                    f"{residual:.1e})")
        return sol, how, d

    def _resolve_plate(self, problem: Problem, sol: Solution, theta: float) -> tuple[Solution, "Designer"] | None:
        finer = self.refined(problem)
        trial = finer.nlp.solve(sol.x, theta)    # same variables; more force samples, so no multipliers
        return (trial, finer) if trial.success else None

    # --- result -----------------------------------------------------------------------------
    def result(self, sol: Solution, how: str, theta_deg: float, cycles: int, progress=None,
               gains: tuple[np.ndarray, np.ndarray | None] | None = None, initial_run: bool = True,
               nlp: Any = None, unreachable: Sequence[str] = ()) -> Result:
        """The result of a solution: verified, with its checks, what binds, its multipliers. ``gains`` (K, K_i)
        designed after the NLP (the robust plate's) replace the NLP's own; ``nlp`` the NLP ``sol`` is a point of
        (default: the designer's own; the joint NLP's); ``unreachable`` the modes out of reach of the feedback, kept
        as ``solver.unreachable`` where there are any."""
        pb, nlp = self.problem, (self.nlp if nlp is None else nlp)
        p = sol.plate
        s = np.asarray(sol.values["s"], float)
        K, K_i = nlp.gains(sol) if gains is None else gains
        integral = None if K_i is None else Integral(tuple(nlp.integral.errors), K_i)
        law = FeedbackLaw(nlp.fb_params, K, s, p, integral) if K is not None else None
        if law is None:
            M_claim = sol.M
        elif gains is not None:
            M_claim = closed_map(sol.M, sol.B, K, K_i, nlp.err_idx)
        else:
            M_claim = sol.M_design
        ev_all = _sorted(np.linalg.eigvals(M_claim))
        designed = ev_all if law is not None else _sorted(np.linalg.eigvals(sol.M[:2, :2]))
        modes = 2 if law is None else M_claim.shape[0]
        ver = verify(pb, self.sim, Design(p, s, law, M_claim, modes), cycles, progress, initial_run)
        det = float(np.linalg.det(sol.M[:2, :2]))
        bound = {"sqrt_abs_det": math.sqrt(abs(det))}
        if nlp.cycle.model == "paper":
            bound["abs_cos_theta"] = abs(math.cos(s[0]))
        obj, X0 = pb.object, pb.target.X
        t_lo, t_fl = sol.event("t_liftoff"), sol.event("t_flight")
        dt3 = t_lo + t_fl - float(p.segment(LIFTOFF_SEGMENT).T)
        travel = self.sim.cycle_map(s, p).travel if ver.fixed_point_residual is not None else None
        return Result(
            name=pb.name, model=nlp.cycle.model,
            object={"m": obj.m, "r": obj.r, "rc": obj.rc, "I": obj.inertia, "g": obj.g, "mu": obj.mu},
            plate={"family": p.family.name, **p.floats(), "y1": pb.plate.y1},
            feedback=None if law is None else FeedbackOut(
                parameters=list(nlp.fb_params), K=K.tolist(),
                integral=None if K_i is None else IntegralOut(errors=list(nlp.integral.errors), K_i=K_i.tolist())),
            fixed_point=dict(zip(STATE_NAMES, (float(s[0]), float(s[1]), float(s[2]) + X0))),
            target={"theta": math.radians(theta_deg), "X": X0},
            events={"t_nmin": sol.event("t_nmin"), "t_liftoff": t_lo, "t_flight": t_fl, "dt3": dt3},
            plate_travel=travel,
            multipliers=complex_list(ev_all), spectral_radius=float(np.max(np.abs(designed))),
            monodromy=np.asarray(M_claim).tolist(),
            solver={"status": sol.status, "iterations": sol.iterations, "start": how, "objective": pb.design.objective,
                    **({"unreachable": list(unreachable)} if unreachable else {})},
            verification=ver, objective=pb.design.objective, bound=bound,
            active=[BindingOut(name=b.name, key=b.key, what=b.what) for b in explain.active(nlp, sol)],
            problem=pb.model_copy(update={"model": nlp.cycle.model, "feedback": pb.feedback if law is not None else None,
                                          "target": pb.target.model_copy(update={"theta_deg": theta_deg})}),
        )


def _backoff_text(problem: Problem, tighter: Problem) -> str:
    out = [f"limits.{k} {getattr(tighter.limits, k):.4g}" for k in ("speed", "accel", "stroke", "apex")
           if getattr(tighter.limits, k) < getattr(problem.limits, k)]
    if tighter.design.friction_margin > problem.design.friction_margin:
        out.append(f"friction margin {tighter.design.friction_margin:.3g}")
    return ", ".join(out) or "unchanged"


def _sorted(ev: np.ndarray) -> np.ndarray:
    return ev[np.argsort(-np.abs(ev), kind="stable")]


__all__ = ["DesignError", "Designer", "status_text"]
