"""The design NLP (MODEL.md section 6): the cycle by multiple shooting, the fixed point as a
constraint, the largest Floquet multiplier minimised through a smooth reformulation.

Decision variables are named blocks of a :class:`~optcycle.layout.Layout`: the plate parameters
``p`` (one without bounds is a fixed variable), the section state ``s``, the shooting unknowns of the
cycle ``cycle.*`` (nodes, event times, sensitivities), the feedback gain ``K``, the radius ``gamma``
and the stability formulation's lifted variables. Constraints are named families with the
problem-file key that sets them. The numbers a user changes between solves are not baked into the
expressions: the target inclination, the regularisation weights and the stage's limits are NLP
parameters (:data:`PARAMETERS`), the bounds are variable bounds, so one built NLP serves a sweep of
targets or of limits with warm starts. Coordinates are relative to the target position: ``X* = 0``.

Feedback designs are solved in one stage, the orbit and ``K`` together: the orbit decides how
controllable ``(A, B)`` is, and a two-stage design would fix a possibly poor orbit first.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from ..cycle import CONTACT, DT3_MIN, Cycle
from ..layout import Layout
from ..plates import Plate, quintic_limits
from ..problem import Problem
from ..transcription import Transcription, grids
from .objectives import OBJECTIVES, Lifted

IPOPT_PRINT_LEVEL = int(os.environ.get("OPTCYCLE_IPOPT_PRINT", "0"))
"""IPOPT's print level (0-12); set OPTCYCLE_IPOPT_PRINT=5 to watch the iterations."""
SEGMENT_LIMITS = ("roll", "hop", "return")
PARAMETERS = ("theta_target", "w_nonnormal", "w_gain", "speed", "accel", "stroke", "apex", "mu")
"""The NLP's parameters: target (rad), regularisation weights, the stage's limits (SI) and the friction
coefficient the cone is enforced with (``mu (1 - friction_margin)``)."""


def parameter_values(problem: Problem, theta: float, weights: tuple[float, float]) -> np.ndarray:
    lim = problem.limits
    return np.array([theta, *weights, lim.speed, lim.accel, lim.stroke, lim.apex,
                     problem.object.mu * (1 - problem.design.friction_margin)], float)


@dataclass
class Family:
    """A named family of constraints: rows ``[start, stop)`` of ``g``, and the problem-file key."""

    name: str
    start: int
    stop: int
    key: str


class Constraints:
    """Named constraint families, assembled into ``lbg <= g <= ubg``."""

    def __init__(self) -> None:
        self.items: list[tuple[str, ca.SX, Any, Any, str]] = []

    def eq(self, name: str, expr: ca.SX, key: str = "") -> None:
        self.items.append((name, ca.vec(expr), 0.0, 0.0, key))

    def ineq(self, name: str, expr: ca.SX, lb: Any, ub: Any, key: str = "") -> None:
        self.items.append((name, ca.vec(expr), lb, ub, key))

    def build(self) -> tuple[ca.SX, np.ndarray, np.ndarray, list[Family]]:
        exprs, lbs, ubs, index, i = [], [], [], [], 0
        for name, e, lb, ub, key in self.items:
            n = e.numel()
            if n == 0:
                continue
            exprs.append(e)
            lbs.append(np.broadcast_to(np.asarray(lb, float), (n,)))
            ubs.append(np.broadcast_to(np.asarray(ub, float), (n,)))
            index.append(Family(name, i, i + n, key))
            i += n
        return ca.vertcat(*exprs), np.concatenate(lbs), np.concatenate(ubs), index


@dataclass
class Start:
    """A starting point: plate, section state, shooting unknowns and (feedback) gain."""

    plate: Plate
    s: np.ndarray
    w: np.ndarray
    K: np.ndarray | None = None
    how: str = ""


@dataclass
class Solution:
    status: str
    success: bool
    iterations: int
    wall_s: float
    values: dict[str, np.ndarray]
    M: np.ndarray          # open-loop monodromy dP/ds (3 x 3)
    B: np.ndarray          # dP/dp for the corrected parameters (3 x nfb)
    M_design: np.ndarray   # the designed map (open loop: the (theta, dtheta) block; feedback: A + B K)
    x: np.ndarray
    g: np.ndarray
    lam_g: np.ndarray
    lam_x: np.ndarray
    violations: list[str] = field(default_factory=list)
    plate: Plate | None = None
    flight_law: tuple[float, float] = (math.nan, math.nan)     # (dt3, dx3) at the point, s and m

    def event(self, name: str) -> float:
        return float(self.values[f"cycle.{name}"][0])


# --- builders -------------------------------------------------------------------------------------

def plate_variables(V: Layout, problem: Problem) -> ca.SX:
    """The plate parameters: those with bounds are free, the others fixed at their value."""
    values = problem.plate.values()
    lb = [problem.bounds[k][0] if k in problem.bounds else v for k, v in values.items()]
    ub = [problem.bounds[k][1] if k in problem.bounds else v for k, v in values.items()]
    return V.add("p", ca.SX.sym("p", len(values)), lb, ub, list(values.values()))


def cycle_variables(V: Layout, tr: Transcription, prefix: str) -> ca.SX:
    """The transcription's inner unknowns, as blocks ``prefix.<name>``; returns the stacked symbol."""
    V.extend(tr.layout, prefix)
    return tr.w


def gain_variables(V: Layout, problem: Problem, nfb: int, scales: np.ndarray) -> ca.SX:
    """``K`` (nfb x 3, column-major), ``|K_ij| <= max_correction / scale_j``."""
    K_vec = ca.SX.sym("K", nfb * 3)
    kmax = problem.feedback.max_correction / scales
    kb = np.tile(kmax, (nfb, 1)).ravel(order="F")
    V.add("K", K_vec, -kb, kb, 0.0)
    return ca.reshape(K_vec, nfb, 3)


def dynamics(C: Constraints, out: dict[str, ca.SX], s: ca.SX, theta_target: ca.SX) -> None:
    """Shooting gaps and guards, periodicity ``P(s) = s`` (zero drift), the target ``(theta*, 0)``."""
    C.eq("shooting", out["gaps"])
    C.eq("periodicity", out["s_next"] - s)
    C.eq("target", ca.vertcat(s[0] - theta_target, s[2]), "target.theta_deg")


def validity(C: Constraints, out: dict[str, ca.SX], p: Plate, par: dict[str, ca.SX], model: str) -> None:
    """N >= 0 in contact, the friction cone (with its margin) where checked, the disk above the plate and
    below the apex limit in flight, the plate's return not too short, the events inside the hop."""
    mu = par["mu"]
    for ph in CONTACT:
        N, f = out[f"N_{ph.name}"], out[f"f_{ph.name}"]
        if ph.friction:
            C.ineq(f"normal_{ph.name}", N, 0.0, ca.inf)
            C.ineq(f"friction_{ph.name}", (mu * N) ** 2 - f**2, 0.0, ca.inf, "object.mu")
        else:
            C.ineq(f"normal_{ph.name}", N[:-1], 0.0, ca.inf)       # N = 0 at lift-off by the guard
    C.ineq("clearance", out["clearance"], 0.0, ca.inf)
    C.ineq("apex", out["heights"] - par["apex"], -ca.inf, 0.0, "limits.apex")
    C.ineq("dt3", out["dt3"], DT3_MIN, ca.inf)
    T_hop = p.segment("hop").T
    C.ineq("event_order", ca.vertcat(out["t_liftoff"] - out["t_nmin"], T_hop - out["t_liftoff"]), 0.0, ca.inf)
    if model == "rigid":
        C.ineq("liftoff_gap_accel", out["gap_accel"], 0.0, ca.inf)


def limits(C: Constraints, out: dict[str, ca.SX], p: Plate, par: dict[str, ca.SX]) -> None:
    """The stage's speed, acceleration and stroke in every plate motion of the cycle: the family's roll
    and hop, and the flight law's return (a straight quintic)."""
    lim = (par["speed"], par["accel"], par["stroke"])
    rows = {seg: p.family.limits(seg, p, *lim) for seg in ("roll", "hop")}
    rows["return"] = quintic_limits(out["dt3"], out["dx3"], -p.hop_rise, *lim)
    for seg in SEGMENT_LIMITS:
        for q in ("speed", "accel", "stroke"):
            C.ineq(f"{seg}_{q}", ca.vertcat(*[e for name, e in rows[seg] if name == q]), -ca.inf, 0.0, f"limits.{q}")


def stability(V: Layout, C: Constraints, Ms: ca.SX, gamma: ca.SX, problem: Problem, prefix: str = "") -> Lifted:
    """The objective's lifted variables and constraints on the scaled designed map ``Ms``."""
    lifted = OBJECTIVES[problem.design.objective].lifted(Ms, gamma, problem.design, prefix)
    for name, sym, lo, hi in lifted.variables:
        V.add(name, sym, lo, hi, 0.0)
    for i, e in enumerate(lifted.equalities):
        C.eq(f"{prefix}stability{i}", e, "design.objective")
    for i, (e, lo, hi) in enumerate(lifted.inequalities):
        C.ineq(f"{prefix}stability_ineq{i}", e, lo, hi, "design.objective")
    return lifted


def ipopt_options(problem: Problem) -> dict[str, Any]:
    des = problem.design
    return {"ipopt.print_level": IPOPT_PRINT_LEVEL, "print_time": False, "ipopt.sb": "yes",
            "ipopt.max_iter": des.max_iter, "ipopt.tol": des.tol, "ipopt.constr_viol_tol": 1e-10,
            "ipopt.fixed_variable_treatment": "make_parameter", "ipopt.mu_strategy": "adaptive"}


WARM_OPTIONS = {"ipopt.warm_start_init_point": "yes", "ipopt.mu_init": 1e-6, "ipopt.warm_start_bound_push": 1e-9,
                "ipopt.warm_start_mult_bound_push": 1e-9, "ipopt.warm_start_slack_bound_push": 1e-9,
                "ipopt.mu_strategy": "monotone"}
"""IPOPT started from a previous solution and its multipliers (a sweep over targets)."""


# --- the NLP ---------------------------------------------------------------------------------------

class CycleNLP:
    """The design NLP of one problem, built once, solvable for many targets and starts."""

    def __init__(self, problem: Problem, model: str | None = None, open_loop: bool | None = None) -> None:
        self.problem = problem
        self.cycle = Cycle(problem, model)
        self.open_loop = problem.feedback is None if open_loop is None else open_loop
        self.fb_params: tuple[str, ...] = () if self.open_loop else tuple(problem.feedback.parameters)
        self.objective = OBJECTIVES[problem.design.objective]
        des = problem.design
        scales = np.array(des.scales.vector())
        self.tr = tr = Transcription(self.cycle, grids(problem.discretisation), self.fb_params)
        fn = tr.function()

        V = self.vars = Layout()
        pv = plate_variables(V, problem)
        th_max = math.radians(problem.limits.max_landing_deg)        # landing angle = theta* (theta+ = theta-)
        s = V.add("s", ca.SX.sym("s", 3), [-th_max, -ca.inf, -ca.inf], [th_max, ca.inf, ca.inf], 0.0)
        w = cycle_variables(V, tr, "cycle")
        out = fn.call({"s": s, "p": pv, "w": w})
        p = self.cycle.plate(pv)
        M, B = out["M"], out["B"]
        if self.open_loop:
            self.K = None
            Md, S = M[:2, :2], np.diag(scales[:2])
            B = ca.SX(3, 0)
        else:
            self.K = gain_variables(V, problem, len(self.fb_params), scales)
            Md, S = M + ca.mtimes(B, self.K), np.diag(scales)
        self.S = S
        Ms = ca.mtimes([np.linalg.inv(S), Md, S])                     # scaled designed map
        lo, hi = self.objective.gamma_bounds(des)
        gamma = V.add("gamma", ca.SX.sym("gamma"), lo, hi, self.objective.gamma_start(1.0, des))

        par = {name: ca.SX.sym(name) for name in PARAMETERS}
        C = Constraints()
        dynamics(C, out, s, par["theta_target"])
        validity(C, out, p, par, self.cycle.model)
        limits(C, out, p, par)
        self.lifted = stability(V, C, Ms, gamma, problem)

        # objective; the regularisation weights are NLP parameters (a cold solve starts with weaker ones)
        self.weights = (des.nonnormality, des.gain_weight)
        effort = p.family.accel2("hop", p) / par["accel"] ** 2
        J = self.objective.cost(gamma, effort, des) + par["w_nonnormal"] * ca.sumsqr(Ms)
        if self.K is not None:
            J = J + par["w_gain"] * ca.sumsqr(ca.mtimes(self.K, S) / problem.feedback.max_correction)
        g, self.lbg, self.ubg, self.families = C.build()
        par = ca.vertcat(*par.values())
        self._nlp = {"x": V.x, "p": par, "f": J, "g": g}
        self._opts = ipopt_options(problem)
        self.solver = ca.nlpsol("optcycle", "ipopt", self._nlp, self._opts)
        self._shared: dict[str, ca.Function] = {}          # the warm solver, shared with views
        self.outputs = ca.Function("outputs", [V.x, par], [M, B, Md, g, ca.vertcat(out["dt3"], out["dx3"])],
                                   ["x", "par"], ["M", "B", "Md", "g", "flight_law"])
        self.lbx, self.ubx = self.bounds(problem)

    # ----------------------------------------------------------------------------------------
    def initial_vector(self, start: Start) -> np.ndarray:
        """Pack a start; the lifted stability variables are initialised from its monodromy."""
        values: dict[str, Any] = {"p": start.plate.vector(), "s": start.s, **self._cycle_blocks(start.w)}
        if self.K is not None:
            values["K"] = start.K if start.K is not None else np.zeros(self.K.shape)
        x = self.vars.pack(values)
        if self.K is not None and start.K is None:
            M, B, *_ = self.outputs(x, self._par0)
            values["K"] = self.lqr_gain(np.asarray(M), np.asarray(B))
            x = self.vars.pack(values)
        _, _, Md, *_ = self.outputs(x, self._par0)
        Ms = np.linalg.solve(self.S, np.asarray(Md) @ self.S)
        des = self.problem.design
        gamma0 = self.objective.gamma_start(float(np.max(np.abs(np.linalg.eigvals(Ms)))), des)
        values["gamma"] = gamma0
        for (name, *_), x0 in zip(self.lifted.variables, self.objective.start(Ms, gamma0, des)):
            values[name] = x0
        return self.vars.pack(values)

    @property
    def _par0(self) -> np.ndarray:
        return parameter_values(self.problem, 0.0, self.weights)

    def bounds(self, problem: Problem) -> tuple[np.ndarray, np.ndarray]:
        """Variable bounds for a problem of this NLP's structure: its plate bounds (a parameter without
        bounds fixed at its value), the landing limit on ``theta*``, the gain bound."""
        V = self.vars
        lb, ub = V.stacked("lb"), V.stacked("ub")
        values = problem.plate.values()
        sl = V.slice("p")
        lb[sl] = [problem.bounds[k][0] if k in problem.bounds else v for k, v in values.items()]
        ub[sl] = [problem.bounds[k][1] if k in problem.bounds else v for k, v in values.items()]
        th_max = math.radians(problem.limits.max_landing_deg)
        lb[V.slice("s").start], ub[V.slice("s").start] = -th_max, th_max
        if self.K is not None:
            kmax = problem.feedback.max_correction / np.array(problem.design.scales.vector())
            kb = np.tile(kmax, (len(self.fb_params), 1)).ravel(order="F")
            lb[V.slice("K")], ub[V.slice("K")] = -kb, kb
        return lb, ub

    def _cycle_blocks(self, w: np.ndarray) -> dict[str, np.ndarray]:
        return {f"cycle.{k}": v for k, v in self.tr.layout.unpack(w).items()}

    def lqr_gain(self, M: np.ndarray, B: np.ndarray) -> np.ndarray:
        """A stabilising start for ``K``: discrete LQR in scaled coordinates, clipped to the gain bounds."""
        from scipy.linalg import solve_discrete_are

        S, kmax = self.S, self.problem.feedback.max_correction
        As, Bs = np.linalg.solve(S, M @ S), np.linalg.solve(S, B) * kmax
        try:
            P = solve_discrete_are(As, Bs, np.eye(3), np.eye(Bs.shape[1]))
            Ks = -np.linalg.solve(np.eye(Bs.shape[1]) + Bs.T @ P @ Bs, Bs.T @ P @ As)
        except (np.linalg.LinAlgError, ValueError):
            return np.zeros((Bs.shape[1], 3))
        Ks = np.clip(Ks, -0.999, 0.999)                      # |K_ij scale_j| <= max_correction
        return Ks * kmax @ np.linalg.inv(S)

    def view(self, problem: Problem) -> "CycleNLP":
        """The same NLP for another problem of the same structure: its limits, bounds, gain bound and
        friction are taken from ``problem`` (they are parameters and bounds, not part of the expressions)."""
        import copy

        other = copy.copy(self)
        other.problem = problem
        other.lbx, other.ubx = self.bounds(problem)
        return other

    @property
    def warm_solver(self) -> ca.Function:
        """IPOPT set up to start from a previous solution and its multipliers (built on first use)."""
        if "warm" not in self._shared:
            self._shared["warm"] = ca.nlpsol("optcycle_warm", "ipopt", self._nlp, {**self._opts, **WARM_OPTIONS})
        return self._shared["warm"]

    def solve(self, start: Start | np.ndarray, theta: float, lam: tuple[np.ndarray, np.ndarray] | None = None,
              weights: tuple[float, float] | None = None) -> Solution:
        """Solve at the target inclination ``theta`` (rad) from a start (or a previous solution's ``x`` and,
        warm, its multipliers ``lam``); ``weights`` (non-normality, gain) default to the problem's."""
        import time

        par = parameter_values(self.problem, theta, weights if weights is not None else self.weights)
        x0 = start if isinstance(start, np.ndarray) else self.initial_vector(start)
        args: dict[str, Any] = {"x0": x0, "p": par, "lbx": self.lbx, "ubx": self.ubx, "lbg": self.lbg,
                                "ubg": self.ubg}
        if lam is not None:
            args["lam_x0"], args["lam_g0"] = lam
        solver = self.warm_solver if lam is not None else self.solver
        t0 = time.perf_counter()
        sol = solver(**args)
        wall = time.perf_counter() - t0
        st = solver.stats()
        x = np.asarray(sol["x"]).ravel()
        M, B, Md, g, fl = (np.asarray(v) for v in self.outputs(x, par))
        values = self.vars.unpack(x)
        g = g.ravel()
        return Solution(status=st["return_status"], success=bool(st["success"]), iterations=int(st["iter_count"]),
                        wall_s=wall, values=values, M=M, B=B, M_design=Md, x=x, g=g,
                        lam_g=np.asarray(sol["lam_g"]).ravel(), lam_x=np.asarray(sol["lam_x"]).ravel(),
                        violations=self.violated(g), plate=self.cycle.plate(values["p"]),
                        flight_law=(float(fl.ravel()[0]), float(fl.ravel()[1])))

    def gain(self, sol: Solution) -> np.ndarray | None:
        if self.K is None:
            return None
        return np.asarray(sol.values["K"], float).reshape(self.K.shape, order="F")

    def shooting_w(self, sol: Solution) -> np.ndarray:
        """The solution's shooting unknowns as the transcription's ``w``."""
        return np.concatenate([sol.values[f"cycle.{k}"] for k in self.tr.layout])

    def violated(self, g: np.ndarray, tol: float = 1e-7) -> list[str]:
        out = []
        for fam in self.families:
            i, j = fam.start, fam.stop
            worst = max(np.max(self.lbg[i:j] - g[i:j]), np.max(g[i:j] - self.ubg[i:j]))
            if worst > tol:
                out.append(f"{fam.name} (by {worst:.2g})")
        return out


__all__ = ["Constraints", "CycleNLP", "Family", "Solution", "Start", "WARM_OPTIONS"]
