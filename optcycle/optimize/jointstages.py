"""The joint NLP's stages of a design (docs/model.md section 9), as methods of
:class:`~optcycle.optimize.solve.Designer`: after the sequential design, from a neighbour's joint design (a map's
step), and from the nominal design where the robust plate NLP finds no cycle."""

from __future__ import annotations

import numpy as np

from ..result import JOINT_TEXT
from ..simulator import PhaseError, Simulator
from . import explain, robust
from .prediction import predicted
from .homotopy import DesignError, status_text
from .joint import FLOOR_COST, FLOORS, JointNLP
from .jointpoints import DESIGN, Rounds
from .ladder import _copy_orbit
from .nlp import Solution
from .starts import StartError
from .transients import SCHEDULE as SHOT_SCHEDULE
from .transients import law_of

JOINT_ROUNDS = 8
"""Joint NLP solves at most: each inside a trust region on the plate, with the rows' sensitivities re-linearised
at the previous solution; the last one ends inside its region (a local optimum) or the rounds end."""
SHOT_RAMP = (0.1, 0.3, 1.0)
"""The share of each corner's start-up cost that is its shot cycles' (:mod:`.transients`), raised in these steps,
each solve started from the last, until every corner's run survives: a larger share costs steady precision (at
paper -15 deg, 2026-12-17, the design at share 1 measured a median error of 0.86 deg in its Monte-Carlo where the
joint design had predicted 0.61). Measured at paper 10 deg on an earlier design: started at 1.0 from the linear
design IPOPT ran to its iteration limit (1700 to 2000 iterations, steps of norm 1e3); this ramp solved every step
(460, 46 and 875 iterations). On this stop's design there the ramp stops at 0.3 (3451 iterations) and every
Monte-Carlo goal is met."""
APPROACH = (0.5, 1.0)
"""Where the corners' shot runs start at the ramp's first share, in turn (``approach``, :func:`.transients.shoot`):
half-way from each copy's own cycle to the nominal one, then on it, each solve from the last. From the nominal
cycle a falling corner's simulated run starts the NLP far outside its bounds (paper -15 deg: landings at -27.6,
-49.4 and -130 deg); from half-way it starts near a feasible run."""
CORNER_CYCLES = 30
"""Cycles of each corner's noise-free run from the nominal fixed point that decide whether the shot cycles are
needed (a run that falls within them is a corner the linear design loses)."""
JOINT_BOX = 0.25
"""The trust region's half-width after a failed solve without one, as a fraction of each plate parameter's
bounds' width; quartered after a failed solve, doubled after one that ends on its edge."""


class JointStages:
    """Mixed into the designer: uses its ``problem``, ``nlp``, ``joint``, ``_say`` and ``build``."""

    def _joint_nlp(self):
        if self.joint is None or self.joint.problem is not self.problem:
            self._say("building the joint NLP (plate, gains and every copy's covariances)")
            self.joint = JointNLP(self.problem, self.nlp.model)
        return self.joint

    def _joint(self, sol: Solution, gains, how: str, theta: float):
        """Plate and gains together (:mod:`.joint`), started from the plate NLP's design and the gain NLP's
        gains. Returns the solution, its NLP, the gains and the text; the sequential design where the joint NLP
        does not solve (said in the text)."""
        J, nlp = self._joint_nlp(), self.nlp
        states = [np.asarray(sol.values["s" if j == 0 else f"sc{j}.s"], float) for j in range(len(nlp.scenarios))]
        qs = [np.array([nlp.copy_plate(sol, j)[k] for k in nlp.fb_params]) for j in range(len(nlp.scenarios))]
        try:
            x0, rows, gp, _ = J.start(sol.plate, states, qs, *gains)
        except (PhaseError, np.linalg.LinAlgError) as exc:
            why = f"the joint NLP had no start from the sequential design ({exc})"
            return self._or_from_nominal(sol, gains, how, why, theta)
        best, found, text = self._joint_rounds(J, x0, rows, gp, theta)
        if best is None:
            why = f"the joint NLP did not solve from the sequential design ({text})"
            return self._or_from_nominal(sol, gains, how, why, theta)
        return self._corner_safe(J, best, found, how + text, theta)

    def _or_from_nominal(self, sol: Solution, gains, how: str, why: str, theta: float):
        """Where the joint NLP does not solve from the sequential design, the joint NLP from the nominal design
        (:meth:`_from_nominal`); the sequential design, said in the text, where that does not solve either."""
        try:
            return self._from_nominal(theta, DesignError(why), before=how)
        except DesignError:
            return sol, self.nlp, gains, how + f"; {why}: kept the sequential design"

    def _joint_rounds(self, J, x0: np.ndarray, rows, gp, theta: float):
        """The joint NLP's rounds (docs/model.md section 9): ``(solution, gains, text)``, or ``(None, None,
        why)`` when no round solves."""
        self._say("plate and gains together: the joint NLP")
        best, gp, iterations, inside, rounds, js = self._rounds(J, x0, rows, gp, theta)
        if best is None:
            return None, None, status_text(js.status) if js is not None else "no round"
        best.iterations = iterations
        K, Ki = J.gains_of(best.values)
        info = predicted(gp, K, Ki)
        broke = J.slacks(best)
        region = "" if inside else f", still on its trust region's edge after {rounds} rounds"
        text = (f"; {JOINT_TEXT}{best.status}{region}, {iterations} iterations; worst "
                f"closed-loop radius {max(info['radii']):.3g}, predicted sd(theta) up to {max(info['sd_theta_deg']):.3g} "
                f"deg, a predicted median |theta - target| of {info['median_theta_deg']:.3g} deg; "
                + ("every limit held at mean + 3 sd)" if not broke else
                   "mean + 3 sd beyond its limit: " + ", ".join(
                       f"{k} by {100 * v:.2g} %" for k, v in sorted(broke.items(), key=lambda kv: -kv[1])[:4]) + ")"))
        return best, (K, Ki), text

    def _rounds(self, J, x0: np.ndarray, rows, gp, theta: float, shot: float = 0.0, mix: tuple = DESIGN,
                approach: float = 1.0):
        """Joint NLP solves in trust-region rounds, the rows re-linearised at each solution: ``(best, gp,
        iterations, inside, rounds, last)``; ``best`` None when no round solves. ``mix``: the cost's
        (:data:`.jointpoints.DESIGN`; a steady floor's, :meth:`_steady_floor`); ``shot``, ``approach``: the corners'
        shot cycles' (:meth:`.joint.JointNLP.solve`)."""
        best, iterations, box, x, inside, rounds, js = None, 0, None, x0, False, 0, None
        for rounds in range(1, JOINT_ROUNDS + 1):
            centre = x
            js = J.solve(centre, theta, rows, box, shot, mix, approach)
            iterations += js.iterations
            if not js.success:                            # a smaller step from the last good point
                box = JOINT_BOX if box is None else box / 4
                if box < JOINT_BOX / 16:
                    break
                self._say(f"the joint NLP did not solve ({status_text(js.status)}, {js.iterations} iterations): again "
                          f"with the plate inside {box:g} of its bounds' widths")
                continue
            best, x = js, js.x
            try:
                gp = robust.gain_problem(J, js, J.maps(js))
            except PhaseError:
                break
            rows = _rows(gp)
            if box is None or not J.at_box(js.x, box, centre):
                inside = True
                break                                     # a local optimum (inside the trust region)
            box = min(2 * box, 1.0)                       # a step that solved on the edge: a larger region
        if best is not None:
            best.iterations = iterations
        return best, gp, iterations, inside, rounds, js

    def _steady_floor(self, J, sol: Solution, theta: float, goal: str) -> tuple[dict | None, Solution | None]:
        """The smallest predicted Monte-Carlo median of the error ``goal`` measures (``theta_err_deg``, ``X_err``)
        over the plate and the gains: the joint NLP from its design ``sol`` minimising the set's mean variance of
        that error beside the design's cost at the weights :data:`.joint.FLOOR_COST` in turn
        (:data:`.joint.FLOORS`; every copy's radius below ``design.rho_max``, the chance constraints elastic as in a
        design, the design's share of shot cycles kept), each in the same trust-region rounds; then, at the last
        weight, the joint NLP with the median itself (``medians``: the copies' mixture median) from there. Returns the floor as
        :class:`optcycle.result.SteadyFloor` takes it (``None`` where the design's copies cannot be linearised) and
        its solution (``None`` where a step did not solve)."""
        self._say(f"the steady floor of {goal}: the joint NLP minimising its predicted spread")
        try:
            gp = robust.gain_problem(J, sol, J.maps(sol))
        except PhaseError:
            return None, None
        x, rows = sol.x, _rows(gp)
        for w in FLOOR_COST:
            best, gp, _, inside, rounds, js = self._rounds(J, x, rows, gp, theta, sol.shot,
                                                           (w, *FLOORS[goal], 0.0))
            if best is None:
                why = status_text(js.status) if js is not None else "no round"
                at = f" (at the design's cost weighed {w:g})" if w < 1 else ""
                return {"median": None, "status": why + at}, None
            x, rows = best.x, _rows(gp)
        # the last step on the Monte-Carlo's median itself (the copies' mixture) where the mean variance led
        if self.joint_medians is None or self.joint_medians.problem is not J.problem:
            self.joint_medians = JointNLP(J.problem, J.model, medians=True)
        Jm = self.joint_medians
        best, gp, _, inside, rounds, js = self._rounds(Jm, Jm.lift(J, best), rows, gp, theta, sol.shot,
                                                       (FLOOR_COST[-1], *FLOORS[goal], 0.0))
        if best is None:
            why = status_text(js.status) if js is not None else "no round"
            return {"median": None, "status": f"{why} (on the median, from the mean variance's floor)"}, None
        J = Jm
        info = predicted(gp, *J.gains_of(best.values))
        binding = sorted({f"{b.key} ({b.name})" if b.key else b.name for b in explain.active(J, best)
                          if "slack_" not in b.name})
        rho_max = self.problem.design.rho_max
        if max(info["radii"]) >= rho_max * (1 - 1e-3):
            binding.append(f"design.rho_max (a closed-loop radius at {rho_max:g})")
        return {"median": info["steady_median_theta_deg" if goal == "theta_err_deg" else "steady_median_X"],
                "status": best.status if inside else f"on its trust region's edge after {rounds} rounds",
                "radius": max(info["radii"]), "binding": binding, "limits_broken": sorted(J.slacks(best))}, best

    def _window_design(self, at: Solution, theta: float, goal: str) -> Solution | None:
        """From a steady floor's solution ``at`` (of :attr:`joint_medians`), the joint NLP minimising the median the
        Monte-Carlo measures: the steady spread and the start-up left in its window (``w_window`` 1), beside the
        design's cost at the floor's last weight. The floor weighs the start-up at that weight only, and its
        design measured up to 10 % above its steady figure for it (docs/model.md section 9). ``None`` where it
        does not solve or breaks a limit."""
        Jm = self.joint_medians
        self._say(f"the design nearest the floor of {goal}: the joint NLP minimising the median in the Monte-Carlo's window")
        try:
            gp = robust.gain_problem(Jm, at, Jm.maps(at))
        except PhaseError:
            return None
        best = self._rounds(Jm, at.x, _rows(gp), gp, theta, at.shot, (FLOOR_COST[-1], *FLOORS[goal], 1.0))[0]
        if best is None or Jm.slacks(best):
            return None
        best.shot = at.shot
        return best

    def _falling_corners(self, J, sol: Solution) -> list[str]:
        """The corner copies whose noise-free run from the nominal fixed point under the solution's law falls
        within :data:`CORNER_CYCLES` cycles."""
        K, Ki = J.gains_of(sol.values)
        s0 = np.asarray(sol.values["s"], float)
        law = law_of(J.fb_params, J.integral.errors, K, Ki, s0, sol.plate)
        return [J.scenarios[j].name for j in range(1, len(J.scenarios))
                if Simulator(J.cycles[j]).run(s0, sol.plate, CORNER_CYCLES, feedback=law).stopped is not None]

    def _shot_nlp(self, model: str, cycles: int) -> JointNLP:
        """The joint NLP with each corner's first ``cycles`` cycles shot (built on first use, per problem)."""
        Js = self.joint_shot.get(cycles)
        if Js is None or Js.problem is not self.problem:
            Js = self.joint_shot[cycles] = JointNLP(self.problem, model, shots=cycles)
        return Js

    def _corner_safe(self, J, best: Solution, gains, text: str, theta: float):
        """Where a corner's run from the nominal cycle falls under the joint design's law, the joint NLP again
        from the joint design with each corner's first cycles shot (:data:`.transients.SCHEDULE`: the next count
        where a corner still falls), their start-up cost raised along :data:`SHOT_RAMP` (docs/model.md section 9),
        their runs' start at its first share moved along :data:`APPROACH`. Returns ``(solution, NLP, gains, text)``: the last count's design that solved, the joint design itself
        where none did, said in the text."""
        fallen = self._falling_corners(J, best)
        if not fallen:
            return best, J, gains, text
        self._say(f"corner(s) {', '.join(fallen)} fall from the nominal cycle: each corner's first cycles shot")
        kept, parts = (best, J, gains), []
        states, qs = J.orbits_of(best.values, best.plate)
        for n in SHOT_SCHEDULE:
            Js = self._shot_nlp(J.model, n)
            try:
                x, rows, gp, _ = Js.start(best.plate, states, qs, *J.gains_of(best.values), approach=APPROACH[0])
            except (PhaseError, np.linalg.LinAlgError) as exc:
                parts.append(f"their first {n} cycles shot had no start ({exc})")
                break
            done, iterations, last, still, held = None, 0, None, [], None
            for w in SHOT_RAMP:
                for a in APPROACH if w == SHOT_RAMP[0] else (1.0,):
                    self._say(f"{n} cycles shot, share {w:g} of the corners' start-up cost"
                              + (f", their runs from {a:g} of the way from their own cycles" if a < 1 else ""))
                    sol, gp_w, it, _, _, js = self._rounds(Js, x, rows, gp, theta, w, approach=a)
                    iterations += it
                    if sol is None:
                        last = status_text(js.status) if js is not None else "no round"
                        if held is not None and held < 1:
                            last += f"; their runs held from {held:g} of the way from their own cycles"
                        break
                    x, gp, rows, held = sol.x, gp_w, _rows(gp_w), a
                if sol is None:
                    break
                done = (sol, w)
                still = self._falling_corners(Js, sol)     # of the last step that solved
                if not still:
                    break                                 # the least start-up weight that holds every corner
            if done is None:
                parts.append(f"their first {n} cycles shot did not solve ({last})")
                break
            sol, w = done
            sol.shot = w                                  # a steady floor keeps it
            K, Ki = Js.gains_of(sol.values)
            info = predicted(gp, K, Ki)
            parts.append(
                f"their first {n} cycles shot (share {w:g} of their start-up cost, {sol.status}, {iterations} "
                f"iterations; worst closed-loop radius {max(info['radii']):.3g}, predicted sd(theta) up to "
                f"{max(info['sd_theta_deg']):.3g} deg; "
                + (f"still falling: {', '.join(still)}" if still else "every corner's run survives") + ")"
                + (f"; a step beyond did not solve ({last})" if last else ""))
            kept = (sol, Js, (K, Ki))
            if not still:
                break
            self._say(f"corner(s) {', '.join(still)} still fall with {n} cycles shot")
        head = f"; the corners' runs from the nominal cycle fell ({', '.join(fallen)}): " + "; then ".join(parts)
        if kept[0] is best:
            return best, J, gains, text + head + ": kept the joint design"
        return (*kept, text + head)

    def _refine_joint(self, sol: Solution, J, how: str, theta: float):
        """:meth:`_refine` on a joint design: the joint NLP (with shot cycles where ``J`` has them) of the designer of
        the finer steps (:meth:`refined`), its rounds from the design, the design's share of shot cycles kept.
        Returns ``(solution, NLP, text, designer)``: the designer and its joint NLP of the grid the design ends on
        (this one and ``J`` where it is not refined)."""

        def nlp_of(d):                                # the designer's joint NLP of J's kind
            return d._shot_nlp(J.model, J.shots) if J.shots else d._joint_nlp()

        def resolve(d, problem, at: Solution):
            f = d.refined(problem)
            self._say(f"the joint NLP again on {'/'.join(str(g.steps) for _, g in problem.discretisation)} "
                      "Runge-Kutta steps per interval")
            finer = nlp_of(f)
            try:
                gp = robust.gain_problem(finer, at, finer.maps(at))
            except PhaseError:
                return None
            best = f._rounds(finer, at.x, _rows(gp), gp, theta, at.shot)[0]
            if best is None:
                return None
            best.shot = at.shot
            return best, f

        sol, how, d = self._refine(sol, how, theta, resolve)
        if d is self:
            return sol, J, how, self
        return sol, nlp_of(d), how, d

    def _continue_joint(self, warm: Solution, theta: float):
        """The joint NLP from a neighbour's joint design at another target (a range map's step): its rows
        re-linearised there, then the rounds. ``None`` when it does not solve."""
        J = self._joint_nlp()
        if warm.x.size != J.lbx.size:
            return None
        self._say("warm: the joint NLP from the neighbour's joint design")
        try:
            gp = robust.gain_problem(J, warm, J.maps(warm))
        except PhaseError:
            return None
        rows = _rows(gp)
        best, gains, text = self._joint_rounds(J, warm.x, rows, gp, theta)
        if best is None:
            return None
        return self._corner_safe(J, best, gains, "warm start from the neighbour's joint design" + text, theta)

    def _rescuable(self, fallback: bool) -> bool:
        pb = self.problem
        return (fallback and self.nlp.plate_only and len(self.nlp.scenarios) > 1 and self.joint is not False
                and pb.feedback is not None and pb.feedback.integral is not None)

    def _from_nominal(self, theta: float, exc: DesignError, before: str | None = None):
        """No robust plate: the nominal design, each copy's orbit at the target with its own corrected
        parameters, gains for every copy, then the joint NLP from there (elastic: the most robust cycle it can
        hold, the chance constraints it cannot named); where the joint NLP does not solve and there is no robust
        plate, the nominal design with the gains of every copy where they hold every copy (or its own gains where
        the joint NLP has no start). Raises ``exc`` where there is no nominal design, or no gain of it that holds
        every copy, or where the joint NLP does not solve from it either and a sequential design exists: the robust
        plate holds every copy at the target and the nominal plate only its own (``paper.yaml`` with a heavy disk at
        5 deg kept the nominal design, and 18 of 20 runs fell). ``before``: the design's text so far, where a
        sequential design exists that the joint NLP did not solve from (``exc`` says why); ``None``: there is no
        robust plate (``exc`` says why)."""
        self._say(f"{'no robust plate' if before is None else exc.message}: the nominal design first, then the joint "
                  "NLP from it")
        nominal = type(self).build(self.problem, self.nlp.model, nominal=True)
        nominal.say = self.say
        try:
            nsol, nhow = nominal.solve(theta)
        except (DesignError, StartError):
            raise exc from None
        J = self._joint_nlp()
        s0, plate = np.asarray(nsol.values["s"], float), nsol.plate
        states, qs = [s0], [np.array([plate[k] for k in J.fb_params])]
        why = exc.message.rstrip(".")
        head = (f"{nhow}; no robust plate ({why})" if before is None else
                f"{before}; {why}; then the nominal design: {nhow}")
        try:
            for j in range(1, len(J.scenarios)):
                s_j, _, q_j = _copy_orbit(J, j, plate, s0, None)
                states.append(np.asarray(s_j, float))
                qs.append(np.asarray(q_j, float))
            x0, rows, gp, found = J.start(plate, states, qs)
        except (PhaseError, np.linalg.LinAlgError) as err:
            if before is not None:
                raise exc from None                       # the sequential design stays
            sol, gains, how, _ = nominal._gains(nsol, head, theta)
            return sol, nominal.nlp, gains, how + (f"; the joint NLP had no start from the nominal design ({err}): "
                                                   "kept the nominal design")
        best, gains, text = self._joint_rounds(J, x0, rows, gp, theta)
        head += ": from the nominal design, every copy at the target with its own corrections, gains by the H2 NLP " \
                "on every copy"
        if best is None:
            if before is not None or max(predicted(gp, *found)["radii"]) >= 1.0:
                raise exc                                 # the sequential design stays, or nothing better
            return nsol, nominal.nlp, found, head + (f"; the joint NLP from there did not solve ({text}): kept the "
                                                     "nominal design with those gains")
        return self._corner_safe(J, best, gains, head + text, theta)


def _rows(gp) -> Rounds:
    """The rows' sensitivities of every copy of a gain problem, as the joint NLP's parameters take them."""
    return Rounds([c.rows.Rs for c in gp.copies], [c.rows.Rp for c in gp.copies], [c.rows.Rj for c in gp.copies])
