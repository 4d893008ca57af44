"""The design NLP (docs/model.md sections 6, 8): the cycle by multiple shooting, the fixed point as a
constraint, the largest Floquet multiplier minimised through a smooth reformulation.

Decision variables are named blocks of a :class:`~optcycle.layout.Layout`: the plate parameters ``p``
(one without bounds is a fixed variable), the nominal section state ``s`` and shooting unknowns
``cycle.*`` (nodes, event times, sensitivities), the feedback gains ``K`` and ``K_i`` (integral action),
the radius ``gamma`` and the stability formulation's lifted variables. A robust design adds a copy of the
cycle per scenario of the uncertainty set (:mod:`.scenarios`), ``sc<j>.*``: its own orbit and fixed point
(with integral action at the target, with its own corrected parameters ``sc<j>.q``), sharing ``p``,
``K``, ``K_i`` and ``gamma``: the worst copy's radius is what is minimised (an epigraph), and every copy
is valid. Constraints are named families with the problem-file key that sets them.

The numbers a user changes between solves are not baked into the expressions: the target inclination,
the regularisation weights and the stage's limits are NLP parameters (:func:`~.builders.parameter_names`), the bounds are
variable bounds, so one built NLP serves a sweep of targets or of limits with warm starts. Coordinates
are relative to the target position: ``X* = 0``. The orbit and the gains are designed together, in one
NLP: the orbit decides how controllable ``(A, B)`` is.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from ..cycle import Cycle
from ..layout import Layout
from ..plates import LIFTOFF_SEGMENT, Plate
from ..problem import STATE_NAMES, Problem
from ..progress import ipopt_options as ipopt_progress
from ..transcription import Transcription, grids
from .builders import (WARM_OPTIONS, Constraints, Family, closed_loop, cycle_variables, defect_cost, dynamics,
                       gain_variables, ipopt_options, limits, parameter_names, parameter_values, plate_variables, stability, stage,
                       validity, variable_bounds, violated)
from .objectives import OBJECTIVES
from .scenarios import Scenario, scenarios


class StartError(RuntimeError):
    """No starting orbit from the given plate parameters (raised here and by :mod:`.starts`, which builds the
    starts: it lives beside :class:`Start`, so that the NLP does not import the module that builds them)."""


@dataclass
class Start:
    """A starting point: plate, section state, shooting unknowns, gains; and each scenario copy's
    ``(s, w, q)`` (its orbit and corrected parameters) for a robust design."""

    plate: Plate
    s: np.ndarray
    w: np.ndarray
    K: np.ndarray | None = None
    how: str = ""
    K_i: np.ndarray | None = None
    copies: list[tuple[np.ndarray, np.ndarray, np.ndarray | None]] = field(default_factory=list)
    defects: list[np.ndarray] = field(default_factory=list)    # each scenario's first cycle from s* with p*


@dataclass
class Solution:
    status: str
    success: bool
    iterations: int
    wall_s: float
    values: dict[str, np.ndarray]
    M: np.ndarray          # open-loop monodromy dP/ds of the nominal copy (3 x 3)
    B: np.ndarray          # dP/dp for the corrected parameters (3 x nfb)
    M_design: np.ndarray   # the designed map (open loop: the (theta, dtheta) block; feedback: A + B K, augmented)
    x: np.ndarray
    g: np.ndarray
    lam_g: np.ndarray
    lam_x: np.ndarray
    violations: list[str] = field(default_factory=list)
    plate: Plate | None = None
    flight_law: tuple[float, float] = (math.nan, math.nan)     # (dt3, dx3) at the point, s and m
    copies: list[np.ndarray] = field(default_factory=list)     # each scenario copy's designed map
    shot: float = 0.0      # a joint design's share of its corners' start-up cost that is their shot cycles'
    grid: tuple = ()       # the discretisation it is a point of (:func:`grid_key`)

    def event(self, name: str) -> float:
        return float(self.values[f"cycle.{name}"][0])


def grid_key(problem: Problem) -> tuple:
    """The discretisation a solution is a point of: ``(name, nodes, steps)`` of each grid."""
    return tuple((name, g.nodes, g.steps) for name, g in problem.discretisation)


class CycleNLP:
    """The design NLP of one problem, built once, solvable for many targets and starts."""

    def __init__(self, problem: Problem, model: str | None = None, open_loop: bool | None = None,
                 robust: bool | None = None, plate_only: bool = False) -> None:
        """``plate_only`` is the robust plate stage: no gains in the NLP (each copy's designed map is its
        open-loop (theta, dtheta) block, the worst of them minimised), but every copy at the target with its
        own corrected parameters, as the integral action will hold it."""
        self.problem = problem
        self.model = model or problem.model
        self.plate_only = plate_only
        self._how_built = {"model": model, "open_loop": open_loop, "robust": robust, "plate_only": plate_only}
        self.open_loop = (problem.feedback is None if open_loop is None else open_loop) or plate_only
        fb = problem.feedback if plate_only else (None if self.open_loop else problem.feedback)
        self.fb_params: tuple[str, ...] = () if fb is None else tuple(fb.parameters)
        self.integral = None if fb is None else fb.integral
        self.err_idx = [] if self.integral is None else [STATE_NAMES.index(e) for e in self.integral.errors]
        self.objective = OBJECTIVES[problem.design.objective]
        robust = problem.uncertainty is not None if robust is None else robust
        self.scenarios: list[Scenario] = scenarios(problem, self.model, robust)
        grid = grids(problem.discretisation)
        self.cycles = [Cycle(problem, sc.model, sc.obj) for sc in self.scenarios]
        self.trs = [Transcription(c, grid, self.fb_params) for c in self.cycles]
        # a robust plate also keeps each scenario's first cycle from s* with p* close to s* (the defect): the
        # integral action starts from z = 0, so a large first step is a transient that can drop the disk
        self.defect_weight = des_defect = problem.design.defect_weight if plate_only and len(self.scenarios) > 1 else 0.0
        self.trs_defect = [Transcription(c, grid, sensitivities=False) for c in self.cycles[1:]] if des_defect else []
        self.cycle, self.tr = self.cycles[0], self.trs[0]
        des = problem.design
        scales = np.array(des.scales.vector())

        V = self.vars = Layout()
        pv = plate_variables(V, problem)
        th_max = math.radians(problem.limits.max_landing_deg)        # landing angle = theta* (theta+ = theta-)
        s = V.add("s", ca.SX.sym("s", 3), [-th_max, -ca.inf, -ca.inf], [th_max, ca.inf, ca.inf], 0.0)
        w = cycle_variables(V, self.tr, "cycle")
        self.K = self.K_i = None
        if self.open_loop:
            self.S = np.diag(scales[:2])
        else:
            self.K = gain_variables(V, "K", problem, len(self.fb_params), scales)
            if self.integral is not None:
                self.K_i = gain_variables(V, "K_i", problem, len(self.fb_params), scales[self.err_idx])
            self.S = np.diag(np.concatenate([scales, scales[self.err_idx]]))
        lo, hi = self.objective.gamma_bounds(des)
        gamma = V.add("gamma", ca.SX.sym("gamma"), lo, hi, self.objective.gamma_start(1.0, des))
        par = {name: ca.SX.sym(name) for name in parameter_names(problem)}
        C = Constraints()

        # the copies of the cycle: the nominal first, then each scenario's
        self.lifted, maps, outs = [], [], []
        for j in range(len(self.scenarios)):
            Md, Ms, out = self._add_copy(V, C, j, s, w, pv, par, gamma, th_max)
            maps.append((Md, Ms))
            outs.append(out)
        defect = defect_cost(V, C, self.trs_defect, s, pv)[0] if self.trs_defect else None

        # objective; the regularisation weights are NLP parameters (a cold solve starts with weaker ones)
        self.weights = (des.nonnormality, des.gain_weight)
        p = self.cycle.plate(pv)
        effort = p.family.accel2(LIFTOFF_SEGMENT, p) / par["accel"] ** 2
        J = self.objective.cost(gamma, effort, des) + par["w_nonnormal"] * sum(ca.sumsqr(Ms) for _, Ms in maps)
        if defect is not None:
            J = J + self.defect_weight * defect
        if self.K is not None:
            gains = self.K if self.K_i is None else ca.horzcat(self.K, self.K_i)
            J = J + par["w_gain"] * ca.sumsqr(ca.mtimes(gains, self.S) / problem.feedback.max_correction)
        g, self.lbg, self.ubg, self.families = C.build()
        par = ca.vertcat(*par.values())
        self._nlp = {"x": V.x, "p": par, "f": J, "g": g}
        self._opts = ipopt_options(problem)
        if plate_only:
            # started from a design whose plate sits on its bounds: IPOPT must not push it inside (that would
            # open the orbit's equations by the push's size)
            self._opts.update({"ipopt.bound_push": 1e-9, "ipopt.bound_frac": 1e-9})
        self.solver = ca.nlpsol("optcycle", "ipopt", self._nlp, {**self._opts, **ipopt_progress()})
        self._shared: dict[str, ca.Function] = {}          # the warm solver, shared with views
        out0 = outs[0]
        named = {"M": out0["M"], "B": out0["B"][:, :len(self.fb_params)], "Md": maps[0][0], "g": g,
                 "flight_law": ca.vertcat(out0["dt3"], out0["dx3"]),
                 **{f"Md{j}": Md for j, (Md, _) in enumerate(maps[1:], 1)},
                 **{f"M{j}": o["M"] for j, o in enumerate(outs[1:], 1)},
                 **{f"B{j}": o["B"][:, :len(self.fb_params)] for j, o in enumerate(outs[1:], 1)}}
        self.outputs = ca.Function("outputs", [V.x, par], list(named.values()), ["x", "par"], list(named))
        self.lbx, self.ubx = self.bounds(problem)

    def _add_copy(self, V: Layout, C: Constraints, j: int, s: ca.SX, w: ca.SX, pv: ca.SX, par: dict, gamma: ca.SX,
                  th_max: float) -> tuple[ca.SX, ca.SX, dict]:
        """Copy ``j``'s block (the nominal cycle for ``j`` 0, scenario ``j`` otherwise; ``s``, ``w``, ``pv`` the
        nominal copy's section state, orbit and plate): its orbit (at the target where the integral action holds
        it there), validity, stage and limits, and the stability of its designed map (lifted into
        :attr:`lifted`). Returns its designed map, scaled and not, and the transcription's outputs."""
        sc, tr, problem = self.scenarios[j], self.trs[j], self.problem
        pre = "" if j == 0 else f"sc{j}."
        if j == 0:
            s_j, w_j, p_j = s, w, pv
        else:
            s_j = V.add(f"{pre}s", ca.SX.sym(f"{pre}s", 3), [-th_max, -ca.inf, -ca.inf], [th_max, ca.inf, ca.inf])
            w_j = cycle_variables(V, tr, f"{pre}cycle")
            p_j = self._copy_plate(V, pre, pv, s_j - s)
        out = tr.function().call({"s": s_j, "p": p_j, "w": w_j})
        plate_j = self.cycles[j].plate(p_j)
        at_target = j == 0 or self.integral is not None
        dynamics(C, out, s_j, par["theta_target"] if at_target else None, pre)
        validity(C, out, plate_j, par, sc.model, pre)
        out = stage(C, out, plate_j, problem, j == 0)
        limits(C, out, plate_j, par, pre)
        Md = self._designed(out)
        Ms = ca.mtimes([np.linalg.inv(self.S), Md, self.S])
        self.lifted.append(stability(V, C, Ms, gamma, problem, pre))
        return Md, Ms, out

    def _copy_plate(self, V: Layout, pre: str, pv: ca.SX, ds: ca.SX) -> ca.SX:
        """A scenario copy's plate: the shared one with the corrected parameters moved by the feedback law
        at the copy's fixed point; with integral action they are free (``K_i z*`` takes any value)."""
        names = self.cycle.family.names
        idx = [names.index(k) for k in self.fb_params]
        if not idx or (self.K is None and self.integral is None):
            return pv
        if self.integral is not None:
            q = V.add(f"{pre}q", ca.SX.sym(f"{pre}q", len(idx)), -ca.inf, ca.inf)
        else:
            q = pv[idx] + ca.mtimes(self.K, ds)
        entries = ca.vertsplit(pv)
        for k, i in enumerate(idx):
            entries[i] = q[k]
        return ca.vertcat(*entries)

    def _designed(self, out: dict[str, ca.SX]) -> ca.SX:
        """The map whose spectral radius is designed: open loop the (theta, dtheta) block (the position mode
        is neutral); with feedback the closed loop ``A + B K``, augmented with the integrators."""
        if self.open_loop:
            return out["M"][:2, :2]
        return closed_loop(out["M"], out["B"][:, :len(self.fb_params)], self.K, self.K_i, self.err_idx)

    # ----------------------------------------------------------------------------------------
    def initial_vector(self, start: Start) -> np.ndarray:
        """Pack a start; gains from LQR if the start has none; the lifted stability variables initialised
        from each copy's map at the start."""
        values: dict[str, Any] = {"p": start.plate.vector(), "s": start.s,
                                  **self._cycle_blocks(self.tr, "cycle", start.w)}
        for j, (s_j, w_j, q_j) in enumerate(start.copies, 1):
            values[f"sc{j}.s"] = s_j
            values.update(self._cycle_blocks(self.trs[j], f"sc{j}.cycle", w_j))
            if q_j is not None and f"sc{j}.q" in self.vars:
                values[f"sc{j}.q"] = q_j
        if self.K is not None:
            K, K_i = start.K, start.K_i
            if K is None or (self.K_i is not None and K_i is None):
                ev = self.outputs.call({"x": self.vars.pack(values), "par": self._par0})
                K, K_i = self.lqr_gains(np.asarray(ev["M"]), np.asarray(ev["B"]))
            values["K"] = K
            if self.K_i is not None:
                values["K_i"] = K_i
        x = self.vars.pack(values)
        ev = self.outputs.call({"x": x, "par": self._par0})
        maps = self._maps(ev)
        des = self.problem.design
        Ms_all = [np.linalg.solve(self.S, Md @ self.S) for Md in maps]
        bad = [sc for sc, Ms in zip(self.scenarios, Ms_all) if not np.all(np.isfinite(Ms))]
        if bad:
            raise StartError("no orbit of " + ", ".join(f"copy {sc.name} (model {sc.model})" for sc in bad)
                             + " at the starting plate motion: its cycle map is not finite there")
        rho0 = max(float(np.max(np.abs(np.linalg.eigvals(Ms)))) for Ms in Ms_all)
        gamma0 = self.objective.gamma_start(rho0, des)
        values["gamma"] = gamma0
        for lifted, Ms in zip(self.lifted, Ms_all):
            for (name, *_), x0 in zip(lifted.variables, self.objective.start(Ms, gamma0, des)):
                values[name] = x0
        for j, w_d in enumerate(start.defects, 1):
            if j <= len(self.trs_defect):
                values.update(self._cycle_blocks(self.trs_defect[j - 1], f"df{j}.cycle", w_d))
        return self.vars.pack(values)

    def _maps(self, ev: dict) -> list[np.ndarray]:
        """The designed map of every copy, from an evaluation of :attr:`outputs`."""
        return [np.asarray(ev["Md"])] + [np.asarray(ev[f"Md{j}"]) for j in range(1, len(self.scenarios))]

    @property
    def _par0(self) -> np.ndarray:
        return parameter_values(self.problem, 0.0, self.weights)

    def bounds(self, problem: Problem) -> tuple[np.ndarray, np.ndarray]:
        """:func:`variable_bounds` of this NLP's variables, feedback parameters and integrated errors."""
        return variable_bounds(self.vars, problem, self.fb_params, self.err_idx)

    @staticmethod
    def _cycle_blocks(tr: Transcription, prefix: str, w: np.ndarray) -> dict[str, np.ndarray]:
        return {f"{prefix}.{k}": v for k, v in tr.layout.unpack(w).items()}

    def lqr_gains(self, M: np.ndarray, B: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        """A stabilising start for ``K`` (and ``K_i``): discrete LQR on the scaled (augmented) map, clipped to
        the gain bounds."""
        return lqr_gains(self.problem, self.err_idx, M, B)


    def rebuilt(self, problem: Problem) -> "CycleNLP":
        """The same kind of NLP built for another problem (other discretisation, say)."""
        return CycleNLP(problem, **self._how_built)

    def view(self, problem: Problem) -> "CycleNLP":
        """The same NLP for another problem of the same structure: its limits, bounds, gain bound and
        friction are taken from ``problem`` (they are parameters and bounds, not part of the expressions); a problem
        of another structure (:meth:`.Problem.structure`) is a ``ValueError``."""
        import copy

        self.problem.same_structure(problem)
        other = copy.copy(self)
        other.problem = problem
        other.lbx, other.ubx = self.bounds(problem)
        return other

    @property
    def warm_solver(self) -> ca.Function:
        """IPOPT set up to start from a previous solution and its multipliers (built on first use)."""
        if "warm" not in self._shared:
            self._shared["warm"] = ca.nlpsol("optcycle_warm", "ipopt", self._nlp,
                                             {**self._opts, **WARM_OPTIONS, **ipopt_progress()})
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
        try:
            sol = solver(**args)
            st = solver.stats()
        except RuntimeError as exc:               # an evaluation error inside IPOPT: a failed solve, not a crash
            first = next((ln for ln in str(exc).splitlines() if ln.strip() and "Function::call" not in ln), "")
            sol = {"x": x0, "lam_g": np.zeros(len(self.lbg)), "lam_x": np.zeros(len(self.lbx))}
            st = {"return_status": f"Solver_Error ({first.strip()[:120] or 'IPOPT raised an error'})",
                  "success": False, "iter_count": 0}
        wall = time.perf_counter() - t0
        x = np.asarray(sol["x"]).ravel()
        ev = self.outputs.call({"x": x, "par": par})
        M, B, Md, g, fl = (np.asarray(ev[k]) for k in ("M", "B", "Md", "g", "flight_law"))
        values = self.vars.unpack(x)
        g = g.ravel()
        return Solution(status=st["return_status"], success=bool(st["success"]), iterations=int(st["iter_count"]),
                        wall_s=wall, values=values, M=M, B=B, M_design=Md, x=x, g=g,
                        lam_g=np.asarray(sol["lam_g"]).ravel(), lam_x=np.asarray(sol["lam_x"]).ravel(),
                        violations=self.violated(g), plate=self.cycle.plate(values["p"]),
                        flight_law=(float(fl.ravel()[0]), float(fl.ravel()[1])), copies=self._maps(ev)[1:],
                        grid=grid_key(self.problem))

    def gains(self, sol: Solution) -> tuple[np.ndarray | None, np.ndarray | None]:
        """``(K, K_i)`` of a solution (None where the design has none)."""
        K = None if self.K is None else np.asarray(sol.values["K"], float).reshape(self.K.shape, order="F")
        K_i = None if self.K_i is None else np.asarray(sol.values["K_i"], float).reshape(self.K_i.shape, order="F")
        return K, K_i

    def copy_plate(self, sol: Solution, j: int) -> Plate:
        """Scenario copy ``j``'s plate at a solution (its corrected parameters at its fixed point)."""
        p = sol.plate
        if j == 0:
            return p
        if f"sc{j}.q" in sol.values:                 # integral action: the copy's own corrected parameters
            q = sol.values[f"sc{j}.q"]
        elif self.K is None:
            return p
        else:
            K, _ = self.gains(sol)
            q = np.array([p[k] for k in self.fb_params]) + K @ (sol.values[f"sc{j}.s"] - sol.values["s"])
        return p.replace(**{k: float(v) for k, v in zip(self.fb_params, q)})

    def violated(self, g: np.ndarray, tol: float = 1e-7) -> list[str]:
        return [f"{fam.name} (by {worst:.2g})" for fam, worst in violated(self, g, tol)]


def lqr_gains(problem: Problem, err_idx: list[int], M: np.ndarray, B: np.ndarray, rho: float = 1.0
              ) -> tuple[np.ndarray, np.ndarray | None]:
    """Discrete LQR on the scaled (augmented) map, clipped to the gain bounds: a stabilising start. With
    ``rho < 1`` the LQR of the map slowed by ``rho`` (its closed loop has every multiplier inside ``|z| < rho``
    before the clipping)."""
    from scipy.linalg import solve_discrete_are

    kmax, ne, nfb = problem.feedback.max_correction, len(err_idx), B.shape[1]
    scales = np.array(problem.design.scales.vector())
    A, Bf = M, B
    if ne:
        Csel = np.zeros((ne, 3))
        Csel[np.arange(ne), err_idx] = 1.0
        A = np.block([[M, np.zeros((3, ne))], [Csel, np.eye(ne)]])
        Bf = np.vstack([B, np.zeros((ne, nfb))])
    S = np.diag(np.concatenate([scales, scales[err_idx]]))
    As, Bs = np.linalg.solve(S, A @ S) / rho, np.linalg.solve(S, Bf) * kmax / rho
    try:
        P = solve_discrete_are(As, Bs, np.eye(A.shape[0]), np.eye(nfb))
        Ks = -np.linalg.solve(np.eye(nfb) + Bs.T @ P @ Bs, Bs.T @ P @ As)
    except (np.linalg.LinAlgError, ValueError):
        Ks = np.zeros((nfb, A.shape[0]))
    Ks = np.clip(Ks, -0.999, 0.999)                      # |K_ij scale_j| <= max_correction
    Kall = Ks * kmax @ np.linalg.inv(S)
    return Kall[:, :3], (Kall[:, 3:] if ne else None)


__all__ = ["Constraints", "CycleNLP", "Family", "Solution", "Start", "StartError", "WARM_OPTIONS"]
