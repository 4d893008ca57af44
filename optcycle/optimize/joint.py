"""The robust design as one NLP (docs/model.md section 9): the plate ``p*``, the gains ``K``, ``K_i``, every
scenario copy's orbit and corrected parameters, and each copy's covariances, solved together by IPOPT.

Per copy ``j`` (the nominal cycle and the set's corners, :mod:`.scenarios`), with ``A_j = dP/ds``, ``B_j = dP/dp``
on the corrected parameters and ``B_jit`` on the jittered durations (the transcription's exact derivatives,
functions of the copy's own orbit and of ``p*``), the closed loop on the error ``x = (s - s*, z)`` is::

    x+ = A_cl x + G_n n + G_j d,   A_cl = [[A + B K, B K_i], [C, I]],  G_n = [[B K], [C]],  G_j = [[B_jit], [0]]

and the NLP holds, as equality constraints with their own variables (each a symmetric 5 x 5 matrix in scaled
coordinates):

- the covariance ``P_j = A_cl P_j A_cl^T + W_j`` (``W_j`` from the set's noise and jitter): the spreads the
  Monte-Carlo measures, with exact derivatives;
- the certificate: the strict lifted Schur-Cohn conditions (:func:`.objectives.schur_cohn`: the characteristic
  polynomial's coefficients and its reflection coefficients as variables, ``|k| <= 1 - design.margin``) on
  ``A_cl / rho_max``: every copy's radius below ``design.rho_max``. (A Stein-equation certificate with a Cholesky
  factor, tried first, is quartic in its variables and sent IPOPT's steps far off at 10 deg; this one solved.)
- the start-up's Gramian ``G_j = A_cl^T G_j A_cl + Q_e``: a run starts at the nominal fixed point with the
  integrators at zero, while copy ``j`` holds its target at ``K_i z_j = dq_j + K ds0_j``; its summed squared
  errors are ``x0^T G_j x0``, ``x0 = (ds0_j, -z_j)``.

Chance constraints: every limited quantity (:func:`.robust.limited_quantities`: the friction ratios, the plate's
peaks in roll, hop and return, the apex, the landing angle) keeps its mean plus three predicted standard
deviations within its limit, on every copy. The mean is the NLP's own expression (the friction cone with
``mu - 3 sd``, the segment limits with ``limit - 3 sd``); the spread is ``H P H^T`` with the quantity's
sensitivities to the state, the corrections and the jitter (:class:`.gains.Rows`, central differences of the
simulator at the copy's orbit, parameters of the NLP, refreshed between rounds) and the gains and ``P``
variables. Each is elastic (a slack with an exact L1 penalty), so the NLP is feasible wherever the nominal
design is and a set that cannot be held gives the design that breaks it least, by row.

The cost is what :mod:`.gains` minimises, now over the plate too: per copy the variances of ``theta``, ``X`` and
the friction ratios over their typical sizes, plus the start-up over ``uncertainty.monte_carlo.transient``; the
copies weighed as the Monte-Carlo draws the set (:func:`.scenarios.weights`: the nominal 2/3, the corners 1/3).
A steady floor weighs the Monte-Carlo's steady median of its error beside it: the copies' mixture median
(:func:`.prediction.mixture_median`), a variable with its defining equation ``sum_j w_j erf(m / (sqrt 2 sd_j)) = 1/2``.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from ..cycle import Cycle
from ..layout import Layout
from ..plates import LIMITED, STAGE_SEGMENTS
from ..problem import STATE_NAMES, Problem
from ..progress import ipopt_options as ipopt_progress
from ..transcription import Transcription, grids
from .builders import (Constraints, closed_loop, cycle_variables, dynamics, gain_variables, limits,
                       optional_limits, plate_variables, stage, validity)
from .gains import FRICTION_ROWS, SIGMAS, SIZES, STARTUP_WEIGHT, W_ELASTIC
from .nlp import CycleNLP, Solution, grid_key
from .objectives import schur_cohn
from .jointipopt import options
from .jointpoints import DESIGN, MEDIANS, JointPoints, Rounds, coordinates
from .matrices import power, sym_matrix, tri, unit
from .prediction import MEDIAN
from .robust import JITTER, limited_quantities
from .scenarios import scenarios, weights
from .transients import SymbolicLaw, shoot

PARAMS = ("theta_target", "speed", "accel", "stroke", "apex", "max_landing_deg", "mu", "mu_low", "w_shot", "approach",
          "w_cost", "w_theta", "w_X", "w_window")
"""The NLP's scalar parameters: the target (rad), the limits (SI, deg), the friction coefficient and the set's lowest
one (the corners' shot cycles, :mod:`.transients`), the share of the corners' start-up cost that is the shot
cycles' (the rest the linear Gramian's) and where their run starts (``approach``: 0 on the copy's own cycle, 1 on
the nominal one as a Monte-Carlo run does; :func:`.transients.shoot`; both unused without shot cycles), the weights of the cost and of the squared
steady medians of ``|theta - target|`` and ``|X - target|`` (:data:`MEDIANS`) over the squared medians of their typical
sizes (:data:`.jointpoints.DESIGN`, or a steady floor's, :data:`FLOORS`), and the share of the start-up left in the
Monte-Carlo's window that those medians count (0 or 1; with ``medians`` only), then the optional limits the problem declares
(:func:`.builders.optional_limits`). The rows' sensitivities follow them."""


def param_names(problem: Problem) -> tuple[str, ...]:
    """:data:`PARAMS` and the problem's optional limits, in the order of :meth:`JointNLP.parameters`."""
    return PARAMS + tuple(optional_limits(problem))


FLOOR_COST = (1.0, 0.1, 0.01)
"""A steady floor keeps the design's cost beside its error's variance, at these weights in turn, each solve started
from the last (a continuation from the design). Alone, that variance leaves the other gains' directions flat and
IPOPT ran to its iteration limit (rigid 20 deg, 2026-12-17); at 0.01 straight from the design it still did at paper
15 deg (in every trust region down to 1/64 of the bounds), where the steps 1, 0.1, 0.01 solved (266, 952 and 59
iterations). The figure is then at most the last weight times the design's cost above the variance's own local
minimum."""
FLOORS = {"theta_err_deg": (1.0, 0.0), "X_err": (0.0, 1.0)}
"""The weights ``w_theta, w_X`` of a goal's steady floor: the squared steady median of its error (:data:`MEDIANS`;
with the slacks' penalty), beside the design's cost at :data:`FLOOR_COST`."""


@dataclass
class _Shared:
    """The symbols every copy's block of the joint NLP shares (:meth:`JointNLP._add_copy`): the layout and the
    constraints it adds to, the parameters, the nominal copy's plate, orbit and corrections, the gains and the law."""

    V: Layout
    C: Constraints
    par: dict
    pv: Any
    s0: Any
    w0: Any
    K: Any
    Ki: Any
    q0: Any
    law: SymbolicLaw


class JointNLP(JointPoints):
    """The joint robust NLP of one problem (with feedback, integral action and an uncertainty set)."""

    bounds = CycleNLP.bounds
    gains = CycleNLP.gains
    copy_plate = CycleNLP.copy_plate
    violated = CycleNLP.violated

    def __init__(self, problem: Problem, model: str | None = None, shots: int = 0, medians: bool = False) -> None:
        """``shots``: the number of each corner copy's first cycles from the nominal fixed point shot as a run makes
        them (:mod:`.transients`; 0: none), their start-up cost weighed by the parameter ``w_shot``. ``medians``: the weights
        ``w_theta``, ``w_X`` weigh the Monte-Carlo's steady medians (:data:`MEDIANS`, variables with their equations)
        where without it they weigh the set's mean variances (a steady floor's first steps)."""
        self.problem = pb = problem
        self.shots, self.medians = int(shots), medians
        self.model = model or problem.model
        fb, unc, des = pb.feedback, pb.uncertainty, pb.design
        if fb is None or fb.integral is None or unc is None:
            raise ValueError("the joint robust NLP needs feedback with integral action and an uncertainty set")
        self.fb_params = tuple(fb.parameters)
        self.integral = fb.integral
        self.err_idx = [STATE_NAMES.index(e) for e in fb.integral.errors]
        self.plate_only, self.open_loop = False, False
        names = pb.plate.values().keys()
        self.jitter = tuple(k for k in JITTER if getattr(unc.jitter, k) > 0 and k in names)
        dirs = self.fb_params + tuple(k for k in self.jitter if k not in self.fb_params)
        self.jcol = [dirs.index(k) for k in self.jitter]
        nfb = len(self.fb_params)
        self.scenarios = scenarios(pb, self.model, True)
        shares = self.shares = weights(self.scenarios)
        self.window = max(unc.monte_carlo.cycles - unc.monte_carlo.transient, 1)
        grid = grids(pb.discretisation)
        self.cycles = [Cycle(pb, sc.model, sc.obj) for sc in self.scenarios]
        self.trs = [Transcription(c, grid, dirs) for c in self.cycles]
        self.cycle, self.tr = self.cycles[0], self.trs[0]
        self.trs_shot = [None] + [Transcription(c, grid, sensitivities=False) for c in self.cycles[1:]] if shots else []
        self.rows = limited_quantities(pb)
        m = len(self.rows)
        scales = np.array(des.scales.vector())
        co = self.coords = coordinates(pb, self.err_idx, self.jitter)

        V = self.vars = Layout()
        self.param_names = param_names(pb)
        par = {k: ca.SX.sym(k) for k in self.param_names}
        R = [{k: ca.SX.sym(f"{k}{j}", m, w) for k, w in (("Rs", 3), ("Rp", nfb), ("Rj", len(self.jitter)))}
             for j in range(len(self.scenarios))]
        pv = plate_variables(V, pb)
        th_max = co.th_max
        s0 = V.add("s", ca.SX.sym("s", 3), [-th_max, -ca.inf, -ca.inf], [th_max, ca.inf, ca.inf])
        w0 = cycle_variables(V, self.tr, "cycle")
        K = gain_variables(V, "K", pb, nfb, scales)
        Ki = gain_variables(V, "K_i", pb, nfb, scales[self.err_idx])
        self.K, self.K_i = K, Ki
        fam_names = self.cycle.family.names
        self.fb_idx = [fam_names.index(k) for k in self.fb_params]
        C = Constraints()
        cost, slacks, self._lifted, named = 0, [], [], {}
        spread = [[], []]                   # each copy's variances of theta and X over their typical sizes
        q0 = pv[self.fb_idx]
        nc = len(self.scenarios)
        law = SymbolicLaw(pv, self.fb_idx, q0, K, Ki, s0, self.err_idx)
        b = _Shared(V, C, par, pv, s0, w0, K, Ki, q0, law)
        for j, (sc, tr) in enumerate(zip(self.scenarios, self.trs)):
            term, var_j = self._add_copy(b, j, sc, tr, R[j], slacks, named)
            for k in range(2):
                spread[k].append(var_j[k])
            cost = cost + shares[j] * term
        weighed = self._weighed(V, C, shares, spread)
        y = ca.vertcat(ca.vec(K) * np.repeat(scales, nfb), ca.vec(Ki) * np.repeat(scales[self.err_idx], nfb))
        y = y / fb.max_correction
        J = (par["w_cost"] * cost + par["w_theta"] * weighed[0] + par["w_X"] * weighed[1] + 1e-6 * ca.sumsqr(y)
             + W_ELASTIC * ca.sum1(ca.vertcat(*slacks)))
        self.J = J
        g, self.lbg, self.ubg, self.families = C.build()
        self._par_syms = ca.vertcat(*par.values(), *[ca.vec(R[j][k]) for j in range(nc) for k in ("Rs", "Rp", "Rj")])
        self._nlp = {"x": V.x, "p": self._par_syms, "f": J, "g": g}
        self.outputs = ca.Function("joint_outputs", [V.x, self._par_syms], [*named.values(), g, J],
                                   ["x", "par"], [*named, "g", "J"])
        self._opts = options(pb, shots)
        self._solver = None
        self.lbx, self.ubx = self.bounds(pb)
        self._m = m

    def _weighed(self, V: Layout, C: Constraints, shares: Any, spread: list) -> list:
        """The errors' spreads the floor weighs, over their typical sizes: the set's mean variances, or (with
        :attr:`medians`) the Monte-Carlo's steady medians of ``|theta - target|`` and ``|X - target|`` over
        :data:`.prediction.MEDIAN`: the copies' mixture median (:func:`.prediction.mixture_median`), each a variable
        with its defining equation."""
        weighed = [sum(w * v for w, v in zip(shares, var)) for var in spread]
        for k, (name, var) in enumerate(zip(MEDIANS, spread) if self.medians else ()):
            m_ = V.add(name, ca.SX.sym(name), 0.0, ca.inf)
            C.eq(name, sum(w * ca.erf(m_ / ca.sqrt(2 * ca.fmax(v, 1e-12))) for w, v in zip(shares, var)) - 0.5,
                 "uncertainty")
            weighed[k] = (m_ / MEDIAN) ** 2
        return weighed

    def _add_copy(self, b: _Shared, j: int, sc: Any, tr: Transcription, R: dict, slacks: list, named: dict
                  ) -> tuple[Any, tuple[Any, Any]]:
        """Copy ``j``'s block of the NLP (the nominal cycle for ``j`` 0, a corner of the set otherwise): its orbit
        and corrected parameters, its closed loop, covariance, start-up Gramian and certificate
        (:meth:`_spreads`), its start-up (:meth:`_startup`; its first cycles shot, with :attr:`shots`), its chance
        constraints (:meth:`_chance`, slacks appended to ``slacks``) and validity, the window's Gramians (with
        :attr:`medians`, :meth:`_window_spreads`); its outputs into ``named``. Returns its cost term (before its
        share) and its variances of theta and X (over their typical sizes, the window's start-up counted with
        :attr:`medians`)."""
        pb, nfb, pre = self.problem, len(self.fb_params), "" if j == 0 else f"sc{j}."
        s_j, w_j, p_j, q_j = self._copy_point(b, j, tr, pre)
        out = tr.function().call({"s": s_j, "p": p_j, "w": w_j})
        plate_j = self.cycles[j].plate(p_j)
        dynamics(b.C, out, s_j, b.par["theta_target"], pre)
        out = stage(b.C, out, plate_j, pb, j == 0, pre)
        A, B, Bj = out["M"], out["B"][:, :nfb], out["B"][:, self.jcol]
        Acl, W, As, Ps, Gs = self._spreads(b, pre, A, B, Bj)
        P = ca.mtimes([np.diag(self.T), Ps, np.diag(self.T)])
        x0, startup = self._startup(b, j, sc, pre, s_j, q_j, Gs, named)
        eff, fric = self._chance(b, pre, R, P, slacks)
        par_j = {**b.par, "apex": eff["apex"], **{f"mu_{r.split('_')[0]}": eff[r] for r in FRICTION_ROWS if r in eff},
                 **{k: v for k, v in eff.items() if k.split("_")[0] in STAGE_SEGMENTS
                    and k.split("_", 1)[1] in LIMITED}}
        validity(b.C, out, plate_j, par_j, sc.model, pre)
        limits(b.C, out, plate_j, par_j, pre)
        if "landing_deg" in eff:
            lim_th = eff["landing_deg"] * math.pi / 180
            b.C.ineq(f"{pre}landing", ca.vertcat(lim_th - s_j[0], lim_th + s_j[0]), 0.0, ca.inf,
                     "limits.max_landing_deg")
        var_j = self._window_spreads(b, pre, As, Ps, x0)
        named.update({f"M{j}": A, f"B{j}": B, f"Bjit{j}": Bj, f"Acl{j}": Acl, f"W{j}": W,
                      f"flight_law{j}": ca.vertcat(out["dt3"], out["dx3"])})
        unc = pb.uncertainty
        return (P[0, 0] / SIZES["theta"] ** 2 + P[2, 2] / SIZES["X"] ** 2 + fric
                + STARTUP_WEIGHT * startup / max(unc.monte_carlo.transient, 1)), var_j

    def _copy_point(self, b: _Shared, j: int, tr: Transcription, pre: str) -> tuple[Any, Any, Any, Any]:
        """Copy ``j``'s section state, cycle variables, plate and corrected parameters: the nominal copy's, or
        (a corner) its own, its plate the nominal one with its own corrections."""
        if j == 0:
            return b.s0, b.w0, b.pv, b.q0
        th_max, V = self.coords.th_max, b.V
        s_j = V.add(f"{pre}s", ca.SX.sym(f"{pre}s", 3), [-th_max, -ca.inf, -ca.inf], [th_max, ca.inf, ca.inf])
        w_j = cycle_variables(V, tr, f"{pre}cycle")
        q_j = V.add(f"{pre}q", ca.SX.sym(f"{pre}q", len(self.fb_params)))
        entries = ca.vertsplit(b.pv)
        for k, i in enumerate(self.fb_idx):
            entries[i] = q_j[k]
        return s_j, w_j, ca.vertcat(*entries), q_j

    def _spreads(self, b: _Shared, pre: str, A: Any, B: Any, Bj: Any) -> tuple[Any, Any, Any, Any, Any]:
        """A copy's closed loop ``Acl`` and noise ``W``, its loop in the ``T`` coordinates ``As``, its covariance
        ``Ps`` and start-up Gramian ``Gs`` (variables with their Lyapunov equations, in those coordinates) and its
        certificate (the strict lifted Schur-Cohn conditions on the scaled loop, ``|z| < rho_max``)."""
        co, V, C, des, ne = self.coords, b.V, b.C, self.problem.design, len(self.err_idx)
        n = 3 + ne
        Acl = closed_loop(A, B, b.K, b.Ki, self.err_idx)
        Gn = ca.vertcat(ca.mtimes(B, b.K), ca.DM(co.Csel))
        Gj = ca.vertcat(Bj, ca.DM.zeros(ne, len(self.jitter)))
        W = ca.mtimes([Gn, co.Sv, Gn.T]) + ca.mtimes([Gj, co.Sj, Gj.T])
        Ti = co.Ti
        As = ca.mtimes([Ti, Acl, np.diag(self.T)])
        Ps = sym_matrix(V, f"{pre}P", n)
        C.eq(f"{pre}covariance", tri(Ps - ca.mtimes([As, Ps, As.T]) - ca.mtimes([Ti, W, Ti])), "uncertainty")
        Gs = sym_matrix(V, f"{pre}G", n)
        C.eq(f"{pre}gramian", tri(Gs - ca.mtimes([As.T, Gs, As]) - co.Qe), "uncertainty")
        lifted = schur_cohn(ca.mtimes([np.linalg.inv(co.Sc), Acl, co.Sc]), des.rho_max, des.margin, f"{pre}cert_")
        for name, var, lo, hi in lifted.variables:
            V.add(name, var, lo, hi)
        C.eq(f"{pre}certificate", ca.vertcat(*lifted.equalities), "design.rho_max")
        for e, lo, hi in lifted.inequalities:
            C.ineq(f"{pre}certificate_trace", e, lo, hi, "design.rho_max")
        self._lifted.append(lifted)
        return Acl, W, As, Ps, Gs

    def _startup(self, b: _Shared, j: int, sc: Any, pre: str, s_j: Any, q_j: Any, Gs: Any, named: dict
                 ) -> tuple[Any, Any]:
        """A copy's start-up from the nominal fixed point: the integrators' state ``z`` that holds its target (a
        variable with its equation), the error it starts with ``x0`` (over the typical sizes) and its cost, the
        linear Gramian's, blended with its first cycles shot as a run makes them (:mod:`.transients`; a corner,
        with :attr:`shots`)."""
        V, C, par, K, Ki = b.V, b.C, b.par, b.K, b.Ki
        ds0 = b.s0 - s_j
        z = V.add(f"{pre}z", ca.SX.sym(f"{pre}z", len(self.err_idx)))
        C.eq(f"{pre}startup_state", ca.mtimes(Ki.T, ca.mtimes(Ki, z) - (q_j - b.q0) - ca.mtimes(K, ds0)))
        x0 = ca.vertcat(ds0, -z) / self.T
        startup = ca.mtimes([x0.T, Gs, x0])
        if j and self.shots:
            th_tr, shot = shoot(V, C, self.trs_shot[j], self.cycles[j].plate, b.law, self.problem, sc.model, par,
                                lambda m_, z_, s_j=s_j, z=z: ca.vertcat(m_ - s_j, z_ - z) / self.T, Gs, self.Qe,
                                self.coords.th_max, pre, self.shots, (s_j, z))
            named.update({f"shot_theta{j}": th_tr, f"startup_linear{j}": startup, f"startup_shot{j}": shot})
            startup = (1 - par["w_shot"]) * startup + par["w_shot"] * shot
        return x0, startup

    def _chance(self, b: _Shared, pre: str, R: dict, P: Any, slacks: list) -> tuple[dict, Any]:
        """A copy's chance constraints: every limited quantity's limit less 3 predicted sd (``H P H^T`` with the
        rows' sensitivities ``R``, the noise and the jitter), elastic (its slack appended to ``slacks``). Returns
        each row's effective limit and the friction ratios' variances over their typical size."""
        co, V, C, K = self.coords, b.V, b.C, b.K
        RpK = ca.mtimes(R["Rp"], K)
        H = ca.horzcat(R["Rs"] + RpK, ca.mtimes(R["Rp"], b.Ki))
        var = ca.diag(ca.mtimes([H, P, H.T]) + ca.mtimes([RpK, co.Sv, RpK.T])
                      + ca.mtimes([R["Rj"], co.Sj, R["Rj"].T]))
        eff, fric = {}, 0
        for i, (name, key, _) in enumerate(self.rows):
            lim = self._limit(b.par, name)
            sd = ca.sqrt(var[i] + (1e-6 * lim) ** 2)
            sl = V.add(f"{pre}slack_{name}", ca.SX.sym(f"{pre}slack_{name}"), 0.0, ca.inf)
            slacks.append(sl)
            eff[name] = lim - SIGMAS * sd + sl * lim
            C.ineq(f"{pre}chance_{name}", eff[name], 0.0, ca.inf, key)
            if name in FRICTION_ROWS:
                fric = fric + var[i] / SIZES["ratio"] ** 2
        return eff, fric

    def _window_spreads(self, b: _Shared, pre: str, As: Any, Ps: Any, x0: Any) -> tuple[Any, Any]:
        """A copy's variances of theta and X over their typical sizes; with :attr:`medians`, the start-up left in
        the Monte-Carlo's window counted too (``x_T^T X_i x_T`` over the window's cycles, the window's Gramians
        variables with their equations)."""
        n, out = 3 + len(self.err_idx), []
        for i in (0, 2):
            var_i = Ps[i, i]
            if self.medians:
                Xw = sym_matrix(b.V, f"{pre}Xw{i}", n)
                b.C.eq(f"{pre}gramian_window{i}", tri(Xw - ca.mtimes([As.T, Xw, As]) - unit(n, i)), "uncertainty")
                xT = ca.mtimes(power(As, self.problem.uncertainty.monte_carlo.transient), x0)
                var_i = var_i + b.par["w_window"] * ca.mtimes([xT.T, Xw, xT]) / self.window
            out.append(var_i)
        return tuple(out)

    def view(self, problem: Problem) -> "JointNLP":
        """The same NLP (and solver) for another problem of the same structure (:meth:`.Problem.structure`, a
        ``ValueError`` otherwise): its limits and bounds."""
        import copy

        self.problem.same_structure(problem)
        other = copy.copy(self)
        other.problem = problem
        other.lbx, other.ubx = self.bounds(problem)
        if self._solver is None:
            _ = self.solver
        other._solver = self._solver
        return other

    @property
    def solver(self) -> ca.Function:
        if self._solver is None:
            self._solver = ca.nlpsol("optcycle_joint", "ipopt", self._nlp, {**self._opts, **ipopt_progress()})
        return self._solver

    def solve(self, x0: np.ndarray, theta: float, rows: Rounds, box: float | None = None, shot: float = 0.0,
              mix: tuple = DESIGN, approach: float = 1.0) -> Solution:
        """Solve from ``x0`` at the target ``theta`` (rad) with the rows' sensitivities ``rows``, the plate
        inside the trust region ``box`` (:meth:`box`) and the share ``shot`` of the corners' start-up cost that is
        their shot cycles' (with :attr:`shots`; their run from ``approach`` of the way from each copy's own cycle
        to the nominal one, :func:`.transients.shoot`); ``mix`` the cost's (:data:`.jointpoints.DESIGN`, :data:`FLOORS`). One solver
        serves every solve (its exact Hessian is the build's cost): a later round starts from the previous solution at
        IPOPT's small initial barrier."""
        par = self._par_last = self.parameters(theta, rows, shot, mix, approach)
        lbx, ubx = self.box(x0, box)
        args = {"x0": x0, "p": par, "lbx": lbx, "ubx": ubx, "lbg": self.lbg, "ubg": self.ubg}
        solver = self.solver
        t0 = time.perf_counter()
        try:
            sol = solver(**args)
            st = solver.stats()
        except RuntimeError as exc:
            sol = {"x": x0, "lam_g": np.zeros(len(self.lbg)), "lam_x": np.zeros(len(self.lbx))}
            st = {"return_status": f"Solver_Error ({str(exc).splitlines()[0][:120]})", "success": False,
                  "iter_count": 0}
        wall = time.perf_counter() - t0
        x = np.asarray(sol["x"]).ravel()
        ev = self.outputs.call({"x": x, "par": par})
        values = self.vars.unpack(x)
        g = np.asarray(ev["g"]).ravel()
        M, B = np.asarray(ev["M0"]), np.asarray(ev["B0"])
        fl = np.asarray(ev["flight_law0"]).ravel()
        nc = len(self.scenarios)
        return Solution(status=st["return_status"], success=st["return_status"] == "Solve_Succeeded",
                        iterations=int(st["iter_count"]), wall_s=wall, values=values, M=M, B=B,
                        M_design=np.asarray(ev["Acl0"]), x=x, g=g, lam_g=np.asarray(sol["lam_g"]).ravel(),
                        lam_x=np.asarray(sol["lam_x"]).ravel(), violations=self.violated(g),
                        plate=self.cycle.plate(values["p"]), flight_law=(float(fl[0]), float(fl[1])),
                        copies=[np.asarray(ev[f"Acl{j}"]) for j in range(1, nc)], grid=grid_key(self.problem))
