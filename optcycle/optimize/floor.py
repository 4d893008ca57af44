"""A target's floor (docs/model.md section 9): the smallest spread of ``theta`` (or ``X``) that the stage's timing
jitter alone gives one cycle after a landing, over every plate motion inside the limits with its cycle at the
target. It is the certificate where a Monte-Carlo goal on an error cannot be met.

Why it bounds every design: the closed loop on the error is ``x+ = A_cl x + G_n n + G_j d`` (:mod:`.joint`),
so its steady covariance ``P = A_cl P A_cl^T + W`` is at least ``W``, and ``W`` at least the jitter's
``G_j S_j G_j^T``: whatever the gains (any law that acts on the measured landing), ``sd(theta) >= sqrt(sum_k
(d theta+/d t_k)^2 sigma_k^2)``, the derivatives those of the nominal cycle map along the jittered durations at
its fixed point. A zero-mean Gaussian error of that spread has a median ``|error|`` of 0.674 times it.

The NLP: the nominal machine's cycle at the target (its transcription with the derivatives along the jittered
durations), contact, the friction cone at ``mu`` itself (no design margin), clearance, apex and the stage's
limits as declared, the stage closed as the problem asks; no gains, no covariances. It minimises the one-cycle
variance from a design, so its figure is a local minimum (stated as such), not a global bound.
"""

from __future__ import annotations

import math
from typing import Any

import casadi as ca
import numpy as np

from ..cycle import Cycle
from ..layout import Layout
from ..problem import Problem
from ..simulator import PhaseError, Simulator
from ..transcription import Transcription, grids
from .builders import Constraints, cycle_variables, dynamics, ipopt_options, limits, optional_limits, \
    plate_variables, stage, validity, variable_bounds
from .prediction import MEDIAN
from .joint import JointNLP
from .robust import JITTER

ROWS = {"theta_err_deg": 0, "X_err": 2}
"""The goals a floor is computed for, and the section state each measures."""
TOL = 1e-9
BOX = 0.1
"""The plate's box around the design for the second solve, as a fraction of each parameter's bounds' width."""


class FloorNLP:
    """The floor NLP of one problem (a set with timing jitter) and model, built once for every goal."""

    box = JointNLP.box
    at_box = JointNLP.at_box

    def __init__(self, problem: Problem, model: str | None = None) -> None:
        pb = self.problem = problem
        unc = pb.uncertainty
        names = pb.plate.values().keys()
        self.jitter = tuple(k for k in JITTER if unc is not None and getattr(unc.jitter, k) > 0 and k in names)
        if not self.jitter:
            raise ValueError("no timing jitter declared: the floor is zero")
        self.model = model or pb.model
        self.cycle = Cycle(pb, self.model)
        self.tr = Transcription(self.cycle, grids(pb.discretisation), self.jitter)
        V = self.vars = Layout()
        pv = plate_variables(V, pb)
        th_max = math.radians(pb.limits.max_landing_deg)
        s = V.add("s", ca.SX.sym("s", 3), [-th_max, -ca.inf, -ca.inf], [th_max, ca.inf, ca.inf])
        w = cycle_variables(V, self.tr, "cycle")
        theta, row = ca.SX.sym("theta_target"), ca.SX.sym("row")
        lim = pb.limits
        par = {"mu": pb.object.mu, "apex": lim.apex, "speed": lim.speed, "accel": lim.accel, "stroke": lim.stroke,
               **optional_limits(pb)}
        out = self.tr.function().call({"s": s, "p": pv, "w": w})
        plate = self.cycle.plate(pv)
        C = Constraints()
        dynamics(C, out, s, theta)
        out = stage(C, out, plate, pb, True)
        validity(C, out, plate, par, self.model)
        limits(C, out, plate, par)
        sig = np.array([getattr(unc.jitter, k) for k in self.jitter])
        var = [ca.sumsqr(out["B"][i, :] * sig.reshape(1, -1)) for i in (0, 2)]          # rad^2, m^2
        scale = [math.radians(1.0) ** 2, 1e-3 ** 2]
        f = (1 - row) * var[0] / scale[0] + row * var[1] / scale[1]
        g, self.lbg, self.ubg, _ = C.build()
        self.var = ca.Function("floor_variance", [V.x], [ca.vertcat(*var)])
        self.solver = ca.nlpsol("optcycle_floor", "ipopt", {"x": V.x, "p": ca.vertcat(theta, row), "f": f, "g": g},
                                {**ipopt_options(pb), "ipopt.tol": TOL, "ipopt.max_iter": 500,
                                 "ipopt.mu_init": 1e-4, "ipopt.bound_push": 1e-9, "ipopt.bound_frac": 1e-9,
                                 "show_eval_warnings": False})
        self.lbx, self.ubx = variable_bounds(self.vars, pb)     # the plate's (alpha free for a closed stage)
        self._names = list(pb.plate.values())

    def start(self, plate, s: np.ndarray) -> np.ndarray:
        """The NLP's point at a design's plate and fixed point (its orbit simulated)."""
        rec = Simulator(self.cycle).cycle_map(np.asarray(s, float), plate)
        return self.vars.pack({"p": plate.vector(), "s": np.asarray(s, float),
                               **{f"cycle.{k}": v for k, v in self.tr.layout.unpack(self.tr.initial_w(rec)).items()}})

    def solve(self, goal: str, theta: float, plate, s: np.ndarray) -> tuple[dict[str, Any], np.ndarray]:
        """The floor of ``goal`` (a key of :data:`ROWS`) at the target ``theta`` (rad), from the design
        ``(plate, s)``, as :class:`optcycle.result.GoalFloor` takes it, and the NLP's point that has it
        (:meth:`point`). A solve that ends above the design's own spread found another, higher minimum: the
        NLP then runs again with the plate inside :data:`BOX` of the design's (a minimum there counts only off
        the box's edge). Where neither gives a minimum below the design, the status says so and the figure is
        the design's own (not a floor). Raises :class:`~optcycle.simulator.PhaseError` when the design's cycle
        cannot be simulated."""
        x0 = self.start(plate, s)
        row = 0 if goal == "theta_err_deg" else 1
        x, status = x0, "no minimum below the design's own spread"
        for box in (None, BOX):
            lbx, ubx = self.box(x0, box)
            sol = self.solver(x0=x0, p=[theta, float(row)], lbx=lbx, ubx=ubx, lbg=self.lbg, ubg=self.ubg)
            st = self.solver.stats()["return_status"]
            xs = np.asarray(sol["x"]).ravel()
            on_edge = box is not None and self.at_box(xs, box, x0)
            if st == "Solve_Succeeded" and self.variance(xs)[row] <= self.variance(x0)[row] and not on_edge:
                x, status = xs, st
                break
            if st != "Solve_Succeeded":
                status = st
            elif on_edge:
                status = "a minimum only on the edge of the plate's box around the design"
        var = self.variance(x)[row]
        sd = math.degrees(math.sqrt(var)) if row == 0 else math.sqrt(var)
        p = self.vars.unpack(x)["p"]
        sl = self.vars.slice("p")
        lo, hi = self.lbx[sl], self.ubx[sl]
        free = lo < hi
        at = [k for k, v, a, b, f in zip(self._names, p, lo, hi, free) if f and min(v - a, b - v) <= 1e-6 * (b - a)]
        return {"unit": "deg" if row == 0 else "m", "sd": sd, "median": MEDIAN * sd, "status": status,
                "plate": {k: float(v) for k, v in zip(self._names, p)}, "at_bounds": at}, x

    def point(self, x: np.ndarray) -> tuple[Any, np.ndarray]:
        """The plate and the fixed point (section state) of the NLP's point ``x``."""
        v = self.vars.unpack(x)
        return self.cycle.plate(v["p"]), np.asarray(v["s"], float)

    def variance(self, x: np.ndarray) -> np.ndarray:
        """One cycle's variances of ``theta`` (rad^2) and ``X`` (m^2) from the jitter, at the NLP's point ``x``."""
        return np.asarray(self.var(x)).ravel()


def floors(problem: Problem, model: str, goals: list[str], theta: float, plate, s: np.ndarray
           ) -> dict[str, dict[str, Any]]:
    """The floors of ``goals`` (keys of :data:`ROWS`) at a design; empty without jitter or where the design's
    cycle cannot be simulated."""
    try:
        nlp = FloorNLP(problem, model)
        return {g: nlp.solve(g, theta, plate, s)[0] for g in goals}
    except (ValueError, PhaseError):
        return {}


__all__ = ["MEDIAN", "ROWS", "FloorNLP", "floors"]
