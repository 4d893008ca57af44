"""The joint NLP's stages of a design (docs/model.md section 9), as methods of
:class:`~optcycle.optimize.solve.Designer`: after the sequential design, from a neighbour's joint design (a map's
step), and from the nominal design where the robust plate NLP finds no cycle."""

from __future__ import annotations

import numpy as np

from ..result import JOINT_TEXT
from ..simulator import PhaseError
from . import robust
from .gains import predicted
from .homotopy import DesignError, status_text
from .joint import JointNLP, Rounds
from .ladder import _copy_orbit
from .nlp import Solution
from .starts import StartError

JOINT_ROUNDS = 8
"""Joint NLP solves at most: each inside a trust region on the plate, with the rows' sensitivities re-linearised
at the previous solution; the last one ends inside its region (a local optimum) or the rounds end."""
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
            return sol, nlp, gains, how + f"; the joint NLP had no start ({exc})"
        best, found, text = self._joint_rounds(J, x0, rows, gp, theta)
        if best is None:
            return sol, nlp, gains, how + f"; the joint NLP did not solve ({text}: kept the sequential design)"
        return best, J, found, how + text

    def _joint_rounds(self, J, x0: np.ndarray, rows, gp, theta: float):
        """The joint NLP's rounds (docs/model.md section 9): ``(solution, gains, text)``, or ``(None, None,
        why)`` when no round solves."""
        self._say("plate and gains together: the joint NLP")
        best, iterations, box, x, inside, rounds, js = None, 0, None, x0, False, 0, None
        for rounds in range(1, JOINT_ROUNDS + 1):
            centre = x
            js = J.solve(centre, theta, rows, box)
            iterations += js.iterations
            if not js.success:                            # a smaller step from the last good point
                box = JOINT_BOX if box is None else box / 4
                if box < JOINT_BOX / 16:
                    break
                continue
            best, x = js, js.x
            try:
                gp = robust.gain_problem(J, js, J.maps(js))
            except PhaseError:
                break
            rows = Rounds([c.rows.Rs for c in gp.copies], [c.rows.Rp for c in gp.copies],
                          [c.rows.Rj for c in gp.copies])
            if box is None or not J.at_box(js, box, centre):
                inside = True
                break                                     # a local optimum (inside the trust region)
            box = min(2 * box, 1.0)                       # a step that solved on the edge: a larger region
        if best is None:
            return None, None, status_text(js.status) if js is not None else "no round"
        best.iterations = iterations
        K, Ki = J.gains_of(best.values)
        info = predicted(gp, K, Ki)
        broke = J.slacks(best)
        region = "" if inside else f", still on its trust region's edge after {rounds} rounds"
        text = (f"; {JOINT_TEXT}{best.status}{region}, {iterations} iterations; worst "
                f"closed-loop radius {max(info['radii']):.3g}, predicted sd(theta) up to {max(info['sd_theta_deg']):.3g} "
                "deg; " + ("every limit held at mean + 3 sd)" if not broke else
                           "mean + 3 sd beyond its limit: " + ", ".join(
                               f"{k} by {100 * v:.2g} %" for k, v in sorted(broke.items(), key=lambda kv: -kv[1])[:4])
                           + ")"))
        return best, (K, Ki), text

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
        rows = Rounds([c.rows.Rs for c in gp.copies], [c.rows.Rp for c in gp.copies], [c.rows.Rj for c in gp.copies])
        best, gains, text = self._joint_rounds(J, warm.x, rows, gp, theta)
        if best is None:
            return None
        return best, J, gains, "warm start from the neighbour's joint design" + text

    def _rescuable(self, fallback: bool) -> bool:
        pb = self.problem
        return (fallback and self.nlp.plate_only and len(self.nlp.scenarios) > 1 and self.joint is not False
                and pb.feedback is not None and pb.feedback.integral is not None)

    def _from_nominal(self, theta: float, exc: DesignError):
        """No robust plate: the nominal design, each copy's orbit at the target with its own corrected
        parameters, gains for every copy, then the joint NLP from there (elastic: the most robust cycle it can
        hold, the chance constraints it cannot named). Raises ``exc`` when there is no nominal design either."""
        self._say("no robust plate: the nominal design first, then the joint NLP from it")
        nominal = type(self).build(self.problem, self.nlp.model, nominal=True)
        nominal.say = self.say
        try:
            nsol, nhow = nominal.solve(theta)
        except (DesignError, StartError):
            raise exc from None
        J = self._joint_nlp()
        s0, plate = np.asarray(nsol.values["s"], float), nsol.plate
        states, qs = [s0], [np.array([plate[k] for k in J.fb_params])]
        for j in range(1, len(J.scenarios)):
            s_j, _, q_j = _copy_orbit(J, j, plate, s0, None)
            states.append(np.asarray(s_j, float))
            qs.append(np.asarray(q_j, float))
        try:
            x0, rows, gp, _ = J.start(plate, states, qs)
        except (PhaseError, np.linalg.LinAlgError):
            raise exc from None
        best, gains, text = self._joint_rounds(J, x0, rows, gp, theta)
        if best is None:
            raise exc
        why = exc.message.rstrip(".")
        return best, J, gains, (f"{nhow}; no robust plate ({why}): from the nominal design, every copy at the target "
                                f"with its own corrections, gains by the H2 NLP on every copy" + text)
