"""Transitions between designed cycles and start-ups from rest (issue 17 items 4, 5).

A transition designs both end cycles with the problem's own pipeline (:func:`optcycle.api.design`: robust
where the problem declares an uncertainty set), plans ``N`` cycles between them with the multi-cycle NLP
(:mod:`optcycle.optimize.transition`: one plate per cycle, the cycle NLP's builders, ``s_0`` the start
design's fixed point, ``s_N`` the end design's), and runs the plan with a tracking law

    p_k = p_k^plan + K_B (m_k - s_k^plan)          (the end design's K on its corrected parameters)

after which the end design's own law takes over (its integrators from zero). A start-up plans from the
problem's ``initial:`` state instead of a design. The plan is verified by the independent simulator and,
with an uncertainty set, judged by a Monte-Carlo whose draws, noise and jitter are :mod:`optcycle.montecarlo`'s.
States inside are relative to the end design's target position (its section coordinates).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from .checks import cycle_checks, failed
from .cycle import Cycle
from .feedback import FeedbackLaw
from .montecarlo import disturbances, flags, machine, simulator_for
from .optimize.transition import Plan, TransitionNLP, reference
from .plates import Plate
from .problem import STATE_NAMES, Problem, ProblemError
from .result import Result
from .simulator import Simulation, Simulator
from .transitionfile import PlanCycle, Transition, TransitionCheck, TransitionMonteCarlo
from .verification import SETTLED

PRE_CHECK, SETTLE_CHECK = 3, 30
"""The noise-free check runs the start design's law this many cycles before the plan, the end's after it."""
JUDGED = 10
"""A Monte-Carlo run is in the end cycle when its median errors over the settle window's last ``JUDGED`` cycles are
within the end design's own Monte-Carlo 95th percentiles, or within what the same machine shows when started on the
end cycle (:func:`monte_carlo`); the window is the set's ``monte_carlo.transient``."""
TRACKING = ("p_k = p_k^plan + K_B (m_k - s_k^plan) + K_iB z_k on the end design's corrected parameters, z_{k+1} = "
            "z_k + (m_k - s_k^plan)[errors], z carried over from the start law (K_i z kept) and into the end law")


class TransitionError(ProblemError):
    """No plan found (the message is one line, with IPOPT's status and what to try)."""


@dataclass
class Schedule:
    """The plate cycle by cycle: ``pre`` cycles of ``first`` (a law, or a fixed plate), the plan's cycles with
    the tracking laws (each at its planned state and plate), then ``then`` (a law, or a fixed plate). Behaves as
    the simulator's ``feedback``.

    With integral action the correction the integrators have learned (``K_i z``, the plate offset a machine's
    parameter errors need) is carried from one law to the next rather than dropped: at each hand-over the next
    law's integrators start at the ``z`` whose ``K_i z`` is the previous law's (least squares), and the tracking
    laws integrate the errors against the planned states with the end design's ``K_i``."""

    first: FeedbackLaw | Plate | None
    pre: int
    tracking: list[FeedbackLaw | Plate]
    then: FeedbackLaw | Plate
    k: int = 0
    z: np.ndarray | None = None
    law: FeedbackLaw | Plate | None = None

    def controller(self) -> "Schedule":
        return Schedule(self.first, self.pre, self.tracking, self.then)

    def _current(self, k: int) -> FeedbackLaw | Plate:
        if k < self.pre:
            return self.first
        if k < self.pre + len(self.tracking):
            return self.tracking[k - self.pre]
        return self.then

    def plate(self, m: np.ndarray) -> Plate:
        law, self.k = self._current(self.k), self.k + 1
        if isinstance(law, Plate):
            return law
        if law.integral is None:
            return law.plate(m)
        if self.z is None or not isinstance(self.law, FeedbackLaw) or self.law.integral is None:
            self.z = np.zeros(law.n_integral)
        elif self.law.integral.K_i is not law.integral.K_i:           # a hand-over: keep K_i z
            self.z = np.linalg.lstsq(law.integral.K_i, self.law.integral.K_i @ self.z, rcond=None)[0]
        self.law = law
        p = law.plate(m, self.z)
        self.z = self.z + law.error(m)
        return p


def shifted_law(result: Result, origin: float) -> FeedbackLaw | Plate:
    """A design's law (its plate, open loop) in section coordinates whose origin is the world ``origin``."""
    law = result.feedback_law()
    if law is None:
        return result.plate_params()
    return FeedbackLaw(law.parameters, law.K, result.s_star() - np.array([0.0, 0.0, origin]), law.p_star, law.integral)


def schedule(plan: Plan, start: FeedbackLaw | Plate | None, end: Result, pre: int) -> Schedule:
    """The run of a plan: ``pre`` cycles of ``start``, the plan tracked with the end design's gain, then its law."""
    law = end.feedback_law()
    tracking = [p if law is None else FeedbackLaw(law.parameters, law.K, s, p, law.integral)
                for p, s in zip(plan.plates, plan.states[:-1])]
    return Schedule(start, pre, tracking, law if law is not None else end.plate_params())


def plan_between(problem: Problem, s0: np.ndarray, end: Result, cycles: int, start_plate: Plate | None,
                 say: Callable[[str], None] | None = None) -> Plan:
    """The multi-cycle NLP from ``s0`` (relative to the end target) into ``end``'s fixed point within ``cycles``,
    started from the reference schedule (the start plate interpolated to the end's, or the end's throughout)."""
    if say:
        say(f"planning {cycles} cycles (multi-cycle NLP)")
    nlp = TransitionNLP(end.problem, cycles, end.model)
    ref = reference(start_plate or end.plate_params(), end.plate_params(), cycles)
    sim = Simulator(nlp.cycle)
    return nlp.solve(s0, end.s_star_rel(), ref, nlp.initial_guess(sim, s0, end.s_star_rel(), ref))


def scaled(problem: Problem, S: np.ndarray, target: np.ndarray) -> np.ndarray:
    """Scaled distance of section states to ``target`` (``design.scales``)."""
    return np.linalg.norm((np.atleast_2d(S) - target) / np.array(problem.design.scales.vector()), axis=1)


def check(problem: Problem, end: Result, plan: Plan, start: FeedbackLaw | Plate | None,
          pre: int = PRE_CHECK, settle: int = SETTLE_CHECK) -> tuple[TransitionCheck, Simulation]:
    """The noise-free, nominal run of the plan on the independent simulator, and its verdict: it survives, every
    cycle passes every check, it arrives within ``SETTLED`` (scaled) of the end fixed point after the plan and
    ends there with ``|theta - theta_B| <= 1e-4`` rad."""
    sim = Simulator(Cycle(end.problem, end.model))
    pre = pre if start is not None else 0
    run = sim.run(plan.states[0], plan.plates[0], pre + len(plan.plates) + settle,
                  feedback=schedule(plan, start, end, pre))
    S, sB = run.states - np.array([0.0, 0.0, run.origin]), end.s_star_rel()
    d = scaled(problem, S, sB)
    failures = [] if run.stopped is None else [f"the run stopped: {run.stopped}"]
    bad = [(k + 1, c) for k, r in enumerate(run.records) for c in failed(cycle_checks(r, end.problem))]
    if bad:
        failures.append(f"{len({k for k, _ in bad})} cycle(s) violate a check, first cycle {bad[0][0]}: {bad[0][1].text()}")
    n = pre + len(plan.plates)
    arrival = float(d[n]) if len(d) > n else None
    if arrival is not None and arrival > SETTLED:
        failures.append(f"after the plan the disk is {arrival:.3g} (scaled) from the end cycle, more than {SETTLED:g}")
    th_err = float(abs(S[-1, 0] - sB[0])) if len(S) else None
    if run.stopped is None and (d[-1] > SETTLED or th_err > 1e-4):
        failures.append(f"the end law does not settle the disk: scaled distance {d[-1]:.3g}, theta error {th_err:.2e} rad")
    out = np.nonzero(d[n:] > SETTLED)[0]                  # cycles after the plan still away from the end cycle
    settled_after = (None if run.stopped or len(d) <= n or (out.size and out[-1] == len(d) - n - 1)
                     else int(out[-1] + 1) if out.size else 0)
    world = run.states + np.array([0.0, 0.0, end.origin])
    return TransitionCheck(passed=not failures, pre=pre, settle=settle, arrival_distance=arrival,
                           final_distance=float(d[-1]) if len(d) else None, final_theta_error=th_err,
                           settled_after=settled_after, states=world.tolist(), failures=failures), run


def monte_carlo(problem: Problem, end: Result, plan: Plan, start: FeedbackLaw | Plate | None, runs: int | None = None,
                seed: int | None = None, progress: Callable[[int, int], None] | None = None,
                settle: int | None = None) -> TransitionMonteCarlo:
    """Drawn machines, noise and jitter (``uncertainty``): the start law for the set's ``transient`` cycles (the
    drawn machine settles in the start cycle), the plan, then ``settle`` (default: the set's ``transient``) cycles
    of the end law."""
    unc = end.problem.uncertainty
    mc, goals = unc.monte_carlo, unc.goals
    runs = mc.runs if runs is None else runs
    seed = mc.seed if seed is None else seed
    pre = mc.transient if start is not None else 0
    models = list(unc.models) if unc.models else [end.model]
    settle = mc.transient if settle is None else int(settle)
    n_total = pre + len(plan.plates) + settle
    sB = end.s_star_rel()
    ok, survived, slipped, broke, unreached, reasons, thetas, Xs, outcomes, pooled = 0, 0, 0, 0, 0, {}, [], [], [], []
    tasks = [(m, r) for m in models for r in range(runs)]
    for i, (model, r) in enumerate(tasks, 1):
        d = machine(end.problem, model, seed, r)
        measure, execute = disturbances(end.problem, seed, r)
        run = simulator_for(end.problem, d).run(plan.states[0], plan.plates[0], n_total,
                                                feedback=schedule(plan, start, end, pre), measure=measure, execute=execute)
        slips, broken, _ = flags(run.records[pre:], d)
        S = run.states
        err = late_errors(S, sB)
        # the band: where the end design's Monte-Carlo keeps the disk, or where this machine keeps it on the end
        # cycle itself (the same draw, noise and jitter, started on the cycle), whichever is wider
        measure, execute = disturbances(end.problem, seed, r)
        own = simulator_for(end.problem, d).run(sB, end.plate_params(), n_total, feedback=end.feedback_law(),
                                                measure=measure, execute=execute)
        own_err = late_errors(own.states, sB) if own.stopped is None else (math.inf, math.inf)
        band = tuple(max(b, o) for b, o in zip(steady_band(end, model), own_err))
        there = run.stopped is None and err[0] <= band[0] and err[1] <= band[1]
        if run.stopped is None:
            pooled.append(np.abs(late_window(S) - sB)[:, [0, 2]])
        survived += run.stopped is None
        slipped += any(slips)
        broke += any(map(bool, broken))
        unreached += run.stopped is None and not there
        if run.stopped is not None:
            why = run.stopped.split(": ", 1)[-1].split(":", 1)[0]
            reasons[why] = reasons.get(why, 0) + 1
        good = bool(there and not any(slips) and not any(map(bool, broken)))
        ok += good
        where = len(run.records) + 1 - pre
        outcomes.append("reached" if good else
                        f"fell in cycle {where} of the transition ({run.stopped})" if run.stopped and where > 0 else
                        f"fell in the start cycle, before the plan ({run.stopped})" if run.stopped else
                        "; ".join(w for w, bad in ((f"slipped in {sum(slips)} cycle(s)", any(slips)),
                                                   (f"broke {sorted({k for b in broken for k in b})}", any(map(bool, broken))),
                                                   (f"not there: median errors {err[0]:.2f} deg, {1e3 * err[1]:.2f} mm "
                                                    f"(this machine on the end cycle: {own_err[0]:.2f} deg, "
                                                    f"{1e3 * own_err[1]:.2f} mm)", not there)) if bad))
        thetas.append(S[:, 0].tolist())
        Xs.append((S[:, 2] + end.origin).tolist())
        if progress is not None:
            progress(i, len(tasks))
    n = len(tasks)
    med = np.median(np.vstack(pooled), axis=0) if pooled else np.full(2, np.nan)
    band = steady_band(end, models[0])
    return TransitionMonteCarlo(theta_err_median_deg=_finite(math.degrees(med[0])), X_err_median=_finite(med[1]),
                                band_deg=band[0], band_X=band[1], runs=n, seed=seed, pre=pre, settle=settle,
                                share=ok / n, goal=goals.survival,
                                passed=ok / n >= goals.survival, survived=survived / n, slipped=slipped / n,
                                limits=broke / n, unreached=unreached / n, failures=reasons, outcomes=outcomes,
                                theta=thetas, X=Xs)


def late_window(S: np.ndarray) -> np.ndarray:
    """A run's last :data:`JUDGED` landings (all of a shorter run's)."""
    return S[-JUDGED:] if len(S) > JUDGED else S


def late_errors(S: np.ndarray, s_end: np.ndarray) -> tuple[float, float]:
    """A run's median ``|theta - theta_B|`` (deg) and ``|X - X_B|`` (m) over its last :data:`JUDGED` landings."""
    late = late_window(S)
    return math.degrees(float(np.median(np.abs(late[:, 0] - s_end[0])))), float(np.median(np.abs(late[:, 2] - s_end[2])))


def steady_band(end: Result, model: str) -> tuple[float, float]:
    """Where the end design's own Monte-Carlo keeps the disk (deg, m): the 95th percentiles of its errors after
    the transient; without one, ``uncertainty.goals``' medians."""
    st = None if end.robustness is None else end.robustness.models.get(model)
    goals = end.problem.uncertainty.goals
    if st is None or st.theta_err_p95_deg is None or st.X_err_p95 is None:
        return goals.theta_err_deg, goals.X_err
    return st.theta_err_p95_deg, st.X_err_p95


def _finite(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def finish(problem: Problem, s0_rel: np.ndarray, start: Result | None, end: Result, plan: Plan, with_mc: bool = True,
           runs: int | None = None, say: Callable[[str], None] | None = None,
           mc_progress: Callable[[int, int], None] | None = None, settle: int | None = None) -> Transition:
    """Verify a solved plan by simulation, run its Monte-Carlo (an uncertainty set, ``with_mc`` and a passed
    check) and return the typed ``transition.json`` (a start-up when ``start`` is None)."""
    first = None if start is None else shifted_law(start, end.origin)
    if say:
        say("verifying the plan by simulation")
    verification, _ = check(end.problem, end, plan, first)
    mc = None
    if with_mc and end.problem.uncertainty is not None and verification.passed:
        if say:
            say("Monte-Carlo of the plan against the uncertainty set ...")
        mc = monte_carlo(end.problem, end, plan, first, runs, progress=mc_progress, settle=settle)
    kind = "start-up" if start is None else "transition"
    origin = np.array([0.0, 0.0, end.origin])
    world = plan.states + origin
    return Transition(
        kind=kind, name=problem.name, model=end.model, cycles=len(plan.plates),
        start_state=dict(zip(STATE_NAMES, (float(v) for v in s0_rel + origin))), start=start, end=end,
        tracking=TRACKING if end.feedback is not None else "the planned plates as they are, then the end design's plate",
        solver={"status": plan.status, "iterations": plan.iterations, "wall_s": plan.wall_s},
        plan=[PlanCycle(state=dict(zip(STATE_NAMES, map(float, s))), plate=p.floats(), dt3=float(t))
              for s, p, t in zip(world[:-1], plan.plates, plan.dt3)],
        verification=verification, monte_carlo=mc, problem=problem)


def parse_target(text: str, option: str) -> tuple[float, float | None]:
    """``THETA[,X]`` (deg[, m]) of the command line; :class:`~optcycle.problem.ProblemError` with one line."""
    parts = [s.strip() for s in str(text).split(",")]
    try:
        values = [float(s) for s in parts]
    except ValueError:
        values = []
    if len(values) not in (1, 2) or not all(map(math.isfinite, values)):
        raise ProblemError(f"{option} {text!r}: expected THETA[,X], an inclination in deg and optionally a position in m")
    return values[0], (values[1] if len(values) == 2 else None)


def summary(tr: Transition) -> str:
    """A few lines for the terminal: the plan, the simulator's verdict, the Monte-Carlo."""
    v, mc = tr.verification, tr.monte_carlo
    frm = ("rest at theta {:.3g} deg, X {:g} m".format(math.degrees(tr.start_state["theta"]), tr.start_state["X"])
           if tr.start is None else f"theta {tr.start.theta_deg:.4g} deg, X {tr.start.origin:g} m")
    lines = [f"{tr.kind}: {tr.name} ({tr.model}) from {frm} to theta {tr.end.theta_deg:.4g} deg, X {tr.end.origin:g} m "
             f"in {tr.cycles} cycles ({tr.solver['status']}, {tr.solver['iterations']} iterations, "
             f"{tr.solver['wall_s']:.1f} s)",
             f"  simulator: {'PASSED' if v.passed else 'FAILED'}; after the plan {v.arrival_distance:.2g} (scaled) from "
             f"the end cycle, at the end |theta - theta*| {v.final_theta_error:.2g} rad" if v.arrival_distance is not None
             else f"  simulator: FAILED ({'; '.join(v.failures)})"]
    lines += [f"  simulator: {f}" for f in v.failures if v.arrival_distance is not None]
    if mc is not None:
        lines.append(f"  Monte-Carlo: {100 * mc.share:.3g} % of {mc.runs} runs reach the end cycle without slip or a "
                     f"broken limit (goal {100 * mc.goal:.3g} %; survived {100 * mc.survived:.3g} %, slipped "
                     f"{100 * mc.slipped:.3g} %, broke a limit {100 * mc.limits:.3g} %, not there "
                     f"{100 * mc.unreached:.3g} %)")
    return "\n".join(lines)


__all__ = ["JUDGED", "Schedule", "TRACKING", "TransitionError", "check", "finish", "monte_carlo",
           "late_errors", "late_window", "parse_target", "plan_between", "schedule", "shifted_law", "steady_band", "summary"]
