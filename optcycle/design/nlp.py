"""The design NLP (MODEL.md section 6): one cycle by multiple shooting, the fixed point as a
constraint, the largest Floquet multiplier minimised through a smooth reformulation.

Decision variables, all named (:class:`Vars`): the plate parameters ``p`` (a parameter without
bounds is a fixed variable), the section state ``s``, the shooting unknowns ``w`` (nodes and
event times), the feedback gain ``K`` (rows per corrected parameter), the radius ``gamma`` and the
stability formulation's lifted variables. The target is an NLP parameter, so one built NLP serves
a sweep of targets with warm starts.

Feedback designs are solved in one stage: the orbit and ``K`` together, because the orbit decides
how controllable ``(A, B)`` is and a two-stage design would fix a possibly poor orbit first.
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np
from scipy.linalg import solve_discrete_are

from ..cycle import Cycle, Plate
from ..physics.plate import PEAK_ACCEL, PEAK_SPEED, quintic
from ..problem import PLATE_PARAMS, Problem
from ..transcription import Grid, Transcription
from . import objectives

DT3_MIN = 1e-3
"""Shortest plate return after the hop, s."""
IPOPT_PRINT_LEVEL = int(os.environ.get("OPTCYCLE_IPOPT_PRINT", "0"))
"""IPOPT's print level (0-12); set OPTCYCLE_IPOPT_PRINT=5 to watch the iterations."""


class Vars:
    """Named decision variables with bounds and initial values; pack / unpack by name."""

    def __init__(self) -> None:
        self._items: list[tuple[str, ca.SX, np.ndarray, np.ndarray, np.ndarray]] = []

    def add(self, name: str, sym: ca.SX, lb, ub, x0) -> ca.SX:
        n = sym.numel()
        self._items.append((name, sym, np.broadcast_to(np.asarray(lb, float), (n,)).copy(),
                            np.broadcast_to(np.asarray(ub, float), (n,)).copy(),
                            np.broadcast_to(np.asarray(x0, float), (n,)).copy()))
        return sym

    def set_initial(self, name: str, x0) -> None:
        for i, (nm, sym, lb, ub, _) in enumerate(self._items):
            if nm == name:
                self._items[i] = (nm, sym, lb, ub, np.broadcast_to(np.asarray(x0, float), (sym.numel(),)).copy())
                return
        raise KeyError(name)

    @property
    def x(self) -> ca.SX:
        return ca.vertcat(*[s for _, s, *_ in self._items])

    def stacked(self, which: int) -> np.ndarray:
        return np.concatenate([item[which] for item in self._items])

    def unpack(self, x: np.ndarray) -> dict[str, np.ndarray]:
        out, i = {}, 0
        for name, sym, *_ in self._items:
            n = sym.numel()
            out[name] = np.asarray(x[i:i + n], float).ravel()
            i += n
        return out

    def pack(self, values: dict[str, Any]) -> np.ndarray:
        parts = []
        for name, sym, _, _, x0 in self._items:
            v = values.get(name)
            parts.append(x0 if v is None else np.asarray(v, float).reshape(-1, order="F"))
        return np.concatenate(parts)


class Constraints:
    def __init__(self) -> None:
        self.items: list[tuple[str, ca.SX, float, float]] = []

    def eq(self, name: str, expr: ca.SX) -> None:
        self.items.append((name, ca.vec(expr), 0.0, 0.0))

    def ineq(self, name: str, expr: ca.SX, lb: float, ub: float) -> None:
        self.items.append((name, ca.vec(expr), lb, ub))

    def build(self) -> tuple[ca.SX, np.ndarray, np.ndarray, list[tuple[str, int, int]]]:
        exprs, lbs, ubs, index, i = [], [], [], [], 0
        for name, e, lb, ub in self.items:
            n = e.numel()
            if n == 0:
                continue
            exprs.append(e)
            lbs.append(np.full(n, lb))
            ubs.append(np.full(n, ub))
            index.append((name, i, i + n))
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
    lam_g: np.ndarray
    lam_x: np.ndarray
    violations: list[str] = field(default_factory=list)

    @property
    def plate(self) -> Plate:
        return Plate(*self.values["p"])


class CycleNLP:
    """The design NLP of one problem, built once, solvable for many targets and starts."""

    def __init__(self, problem: Problem, model: str | None = None, open_loop: bool | None = None) -> None:
        self.problem = problem
        self.cycle = Cycle(problem, model)
        d = problem.discretisation
        self.open_loop = problem.feedback is None if open_loop is None else open_loop
        self.fb_params: tuple[str, ...] = () if self.open_loop else tuple(problem.feedback.parameters)
        self.tr = tr = Transcription(self.cycle, Grid(d.roll, d.hop), self.fb_params)
        des, lim, obj = problem.design, problem.limits, problem.object
        scales = np.array(des.scales.vector())

        V = self.vars = Vars()
        # plate parameters: bounded ones are free, others fixed at their value
        lb, ub = [], []
        for k, v in zip(PLATE_PARAMS, problem.plate.values()):
            b = getattr(problem.bounds, k)
            lb.append(b[0] if b else v)
            ub.append(b[1] if b else v)
        V.add("p", tr.p, lb, ub, problem.plate.values())
        th_max = math.radians(lim.max_landing_deg)                     # landing angle = theta* (theta+ = theta-)
        V.add("s", tr.s, [-th_max, -ca.inf, -ca.inf], [th_max, ca.inf, ca.inf], 0.0)
        n_nodes, n_sens = tr.n_nodes, tr.sens.numel()
        V.add("w", tr.w, [-ca.inf] * (2 * n_nodes) + [1e-6, 1e-6, 1e-3] + [-ca.inf] * n_sens, ca.inf, 0.0)
        M, B_all = tr.M, tr.B
        if self.open_loop:
            Md = M[:2, :2]
            S = np.diag(scales[:2])
            self.K = None
            B = ca.SX(3, 0)
        else:
            B = B_all
            nfb = len(self.fb_params)
            K_vec = ca.SX.sym("K", nfb * 3)
            self.K = ca.reshape(K_vec, nfb, 3)                           # column-major, as Vars packs
            kmax = problem.feedback.max_correction / scales              # |K_ij| <= max_corr / scale_j
            kb = np.tile(kmax, (nfb, 1)).ravel(order="F")
            V.add("K", K_vec, -kb, kb, 0.0)
            Md = M + ca.mtimes(B, self.K)
            S = np.diag(scales)
        self.M_expr, self.B_expr, self.Md_expr = M, B, Md
        Si = np.linalg.inv(S)
        Ms = ca.mtimes([Si, Md, S])                                     # scaled designed map
        self.Ms_expr = Ms
        gamma = ca.SX.sym("gamma")
        fixed_gamma = des.objective == "bound"
        V.add("gamma", gamma, des.rho_max if fixed_gamma else des.rho_floor, des.rho_max if fixed_gamma else 10.0,
              des.rho_max if fixed_gamma else 1.0)
        self.gamma = gamma

        target = ca.SX.sym("target", 2)            # theta (rad), X (m)
        self.target = target
        C = self.constraints = Constraints()
        C.eq("shooting", tr.gaps)
        C.eq("periodicity", tr.s_next - tr.s)
        C.eq("target", ca.vertcat(tr.s[0] - target[0], tr.s[2] - target[1]))
        # validity of contact: N >= 0 everywhere; friction cone where N >= n_min
        mu = obj.mu * (1 - des.friction_margin)
        for phase in ("roll", "hop"):
            N, f = tr.samples[phase]
            C.ineq(f"normal_{phase}", N, 0.0, ca.inf)
            C.ineq(f"friction_{phase}", (mu * N) ** 2 - f**2, 0.0, ca.inf)
        C.ineq("normal_tail", tr.samples["tail"][0][:-1], 0.0, ca.inf)
        # flight
        C.ineq("clearance", tr.clearance, 0.0, ca.inf)
        C.ineq("apex", tr.heights, -ca.inf, lim.apex)
        C.ineq("dt3", tr.dt3, DT3_MIN, ca.inf)
        # the events in order, inside the hop (the quintic means nothing past dt2)
        C.ineq("event_order", ca.vertcat(tr.tau[1] - tr.tau[0], tr.p[2] - tr.tau[1]), 0.0, ca.inf)
        if self.cycle.model == "rigid":
            _, _, c_acc = self.cycle.centre_rates(tr.y_lo)
            ay_lo = quintic(tr.tau[1], tr.p[2], tr.p[4])[2]
            C.ineq("liftoff_gap_accel", c_acc[1] - ay_lo, 0.0, ca.inf)
        # plate limits (closed-form peaks of the quintics; squared to stay smooth)
        p = Plate(*ca.vertsplit(tr.p))
        dt3, dx3 = tr.dt3, tr.dx3
        v2, a2 = lim.speed**2, lim.accel**2
        C.ineq("speed_roll", PEAK_SPEED**2 * p.dx1**2 - v2 * p.dt1**2, -ca.inf, 0.0)
        C.ineq("accel_roll", PEAK_ACCEL**2 * p.dx1**2 - a2 * p.dt1**4, -ca.inf, 0.0)
        C.ineq("speed_hop", PEAK_SPEED**2 * (p.dx2**2 + p.dy2**2) - v2 * p.dt2**2, -ca.inf, 0.0)
        C.ineq("accel_hop", PEAK_ACCEL**2 * (p.dx2**2 + p.dy2**2) - a2 * p.dt2**4, -ca.inf, 0.0)
        C.ineq("speed_return", PEAK_SPEED**2 * (dx3**2 + p.dy2**2) - v2 * dt3**2, -ca.inf, 0.0)
        C.ineq("accel_return", PEAK_ACCEL**2 * (dx3**2 + p.dy2**2) - a2 * dt3**4, -ca.inf, 0.0)
        C.ineq("stroke", ca.vertcat(p.dx1, p.dx2, dx3) ** 2, -ca.inf, lim.stroke**2)

        # stability formulation
        if des.objective == "smoothed":
            lifted = objectives.smoothed_radius(Ms, gamma, des.smoothing)
        else:
            lifted = objectives.schur_cohn(Ms, gamma, des.margin)
        self.lifted = lifted
        for name, sym, l, u in lifted.variables:
            V.add(name, sym, l, u, 0.0)
        for i, e in enumerate(lifted.equalities):
            C.eq(f"stability{i}", e)
        for i, (e, l, u) in enumerate(lifted.inequalities):
            C.ineq(f"stability_ineq{i}", e, l, u)

        # objective; the regularisation weights are NLP parameters (a cold solve starts with weaker ones)
        weights = ca.SX.sym("weights", 2)                # non-normality, gain
        self.weights = (des.nonnormality, des.gain_weight)
        J = 0 if fixed_gamma else gamma
        J = J + weights[0] * ca.sumsqr(Ms)
        if self.K is not None:
            J = J + weights[1] * ca.sumsqr(ca.mtimes(self.K, S) / problem.feedback.max_correction)
        hop_acc2 = PEAK_ACCEL**2 * (p.dx2**2 + p.dy2**2) / p.dt2**4 / a2
        J = J + (des.accel_weight + (1e-3 if fixed_gamma else 0.0)) * hop_acc2
        g, self.lbg, self.ubg, self.g_index = C.build()
        par = ca.vertcat(target, weights)
        nlp = {"x": V.x, "p": par, "f": J, "g": g}
        self._nlp = nlp
        self._opts = {"ipopt.print_level": IPOPT_PRINT_LEVEL, "print_time": False, "ipopt.sb": "yes",
                      "ipopt.max_iter": des.max_iter, "ipopt.tol": des.tol,
                      "ipopt.constr_viol_tol": 1e-10, "ipopt.fixed_variable_treatment": "make_parameter",
                      "ipopt.mu_strategy": "adaptive"}
        self.solver = ca.nlpsol("optcycle", "ipopt", nlp, self._opts)
        self._warm: ca.Function | None = None
        self.outputs = ca.Function("outputs", [V.x, par], [M, B, Md, g])
        self.lbx, self.ubx = V.stacked(2), V.stacked(3)

    # ----------------------------------------------------------------------------------------
    def initial_vector(self, start: Start) -> np.ndarray:
        """Pack a start; the lifted stability variables are initialised from its monodromy."""
        values: dict[str, Any] = {"p": np.array(start.plate, float), "s": start.s, "w": start.w}
        if self.K is not None:
            values["K"] = start.K if start.K is not None else np.zeros(self.K.shape)
        x = self.vars.pack(values)
        if self.K is not None and start.K is None:
            M, B, _, _ = self.outputs(x, np.zeros(4))
            values["K"] = self.lqr_gain(np.asarray(M), np.asarray(B))
            x = self.vars.pack(values)
        M, B, Md, _ = self.outputs(x, np.zeros(4))
        Md = np.asarray(Md)
        S = self._S()
        Ms = np.linalg.solve(S, Md @ S)
        rho = float(np.max(np.abs(np.linalg.eigvals(Ms))))
        des = self.problem.design
        gamma0 = des.rho_max if des.objective == "bound" else max(rho * 1.05, des.rho_floor)
        values["gamma"] = gamma0
        if des.objective == "smoothed":
            x0s = objectives.smoothed_start(Ms, gamma0)
        else:
            x0s = objectives.schur_cohn_start(Ms, gamma0, des.margin)
        for (name, *_), x0 in zip(self.lifted.variables, x0s):
            values[name] = x0
        return self.vars.pack(values)

    def lqr_gain(self, M: np.ndarray, B: np.ndarray) -> np.ndarray:
        """A stabilising start for ``K``: discrete LQR in scaled coordinates, clipped to the gain bounds."""
        S = self._S()
        kmax = self.problem.feedback.max_correction
        As, Bs = np.linalg.solve(S, M @ S), np.linalg.solve(S, B) * kmax
        try:
            P = solve_discrete_are(As, Bs, np.eye(3), np.eye(Bs.shape[1]))
            Ks = -np.linalg.solve(np.eye(Bs.shape[1]) + Bs.T @ P @ Bs, Bs.T @ P @ As)
        except (np.linalg.LinAlgError, ValueError):
            return np.zeros((Bs.shape[1], 3))
        Ks = np.clip(Ks, -0.999, 0.999)                      # |K_ij scale_j| <= max_correction
        return Ks * kmax @ np.linalg.inv(S)

    def _S(self) -> np.ndarray:
        sc = np.array(self.problem.design.scales.vector())
        return np.diag(sc[:2] if self.open_loop else sc)

    @property
    def warm_solver(self) -> ca.Function:
        """IPOPT set up to start from a previous solution and its multipliers (built on first use)."""
        if self._warm is None:
            self._warm = ca.nlpsol("optcycle_warm", "ipopt", self._nlp, {
                **self._opts, "ipopt.warm_start_init_point": "yes", "ipopt.mu_init": 1e-6,
                "ipopt.warm_start_bound_push": 1e-9, "ipopt.warm_start_mult_bound_push": 1e-9,
                "ipopt.warm_start_slack_bound_push": 1e-9, "ipopt.mu_strategy": "monotone"})
        return self._warm

    def solve(self, start: Start | np.ndarray, target: tuple[float, float],
              lam: tuple[np.ndarray, np.ndarray] | None = None, weights: tuple[float, float] | None = None
              ) -> Solution:
        """Solve from a start (or a previous solution's ``x`` and, warm, its multipliers ``lam``);
        ``weights`` (non-normality, gain) default to the problem's."""
        par = np.array([*target, *(weights if weights is not None else self.weights)], float)
        x0 = start if isinstance(start, np.ndarray) else self.initial_vector(start)
        args: dict[str, Any] = {"x0": x0, "p": par, "lbx": self.lbx, "ubx": self.ubx,
                                "lbg": self.lbg, "ubg": self.ubg}
        if lam is not None:
            args["lam_x0"], args["lam_g0"] = lam
        solver = self.warm_solver if lam is not None else self.solver
        t0 = time.perf_counter()
        sol = solver(**args)
        wall = time.perf_counter() - t0
        st = solver.stats()
        x = np.asarray(sol["x"]).ravel()
        M, B, Md, g = (np.asarray(v) for v in self.outputs(x, par))
        return Solution(status=st["return_status"], success=bool(st["success"]), iterations=int(st["iter_count"]),
                        wall_s=wall, values=self.vars.unpack(x), M=M, B=B, M_design=Md, x=x,
                        lam_g=np.asarray(sol["lam_g"]).ravel(), lam_x=np.asarray(sol["lam_x"]).ravel(),
                        violations=self.violated(np.asarray(g).ravel()))

    def violated(self, g: np.ndarray, tol: float = 1e-7) -> list[str]:
        out = []
        for name, i, j in self.g_index:
            lo = np.max(self.lbg[i:j] - g[i:j])
            hi = np.max(g[i:j] - self.ubg[i:j])
            worst = max(lo, hi)
            if worst > tol:
                out.append(f"{name} (by {worst:.2g})")
        return out
