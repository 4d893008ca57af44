"""Points of the joint robust NLP (:mod:`.joint`): the coordinates its covariances are posed in, its start from a
design, a solution carried into another build of the same problem, and what a solution holds (every copy's orbit,
the gains, the broken chance constraints)."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ..problem import Problem
from ..simulator import Simulator
from .builders import optional_limits
from .gains import FRICTION_ROWS, SIGMAS, SIZES, GainProblem, lyapunov, selector
from .matrices import sym_values, unit
from .nlp import Solution
from .objectives import schur_cohn_start
from .prediction import mixture_median, predicted
from .robust import gain_problem, gains_of
from .transients import law_of, start_values

MEDIANS = ("median_theta", "median_X")
"""The variables of the Monte-Carlo's steady medians of ``|theta - target|`` and ``|X - target|``, in units of
:data:`.gains.SIZES`: the copies' mixture median of the covariances' entries (:func:`.prediction.mixture_median`)."""

DESIGN = (1.0, 0.0, 0.0, 0.0)
"""The weights ``w_cost, w_theta, w_X, w_window`` of a design: its cost."""
SLACK0 = 1e-4
"""Each chance constraint's slack starts here (relative to its limit): a slack on its bound would make the barrier's
gradient ``mu / slack`` huge."""


@dataclass(frozen=True)
class Coordinates:
    """The constant matrices every copy's block uses: the typical sizes the cost and the covariances measure in
    (``T``), the design's scales the certificate is posed in (``typ``), the noise's and the jitter's covariances
    (``Sv``, ``Sj``), the integrators' selector (``Csel``), the landing bound (rad) and the start-up's weights in
    the ``T`` coordinates (``Qe``)."""

    T: np.ndarray
    typ: np.ndarray
    Sv: np.ndarray
    Sj: np.ndarray
    Csel: np.ndarray
    th_max: float
    Qe: np.ndarray

    @property
    def Ti(self) -> np.ndarray:
        return np.diag(1 / self.T)

    @property
    def Sc(self) -> np.ndarray:
        return np.diag(self.typ)


def coordinates(problem: Problem, err_idx: list[int], jitter: tuple[str, ...]) -> Coordinates:
    """The :class:`Coordinates` of a problem whose integrators act on the errors ``err_idx`` and whose timing
    jitter is on ``jitter``."""
    unc, scales = problem.uncertainty, np.array(problem.design.scales.vector())
    size = np.array([SIZES["theta"], SIZES["theta"] * scales[1] / scales[0], SIZES["X"]])
    T = np.concatenate([size, size[err_idx]])
    qe = np.zeros(len(T))
    qe[0], qe[2] = 1 / SIZES["theta"] ** 2, 1 / SIZES["X"] ** 2
    return Coordinates(T=T, typ=np.concatenate([scales, scales[err_idx]]),
                       Sv=np.diag(np.asarray(unc.noise.vector(), float) ** 2),
                       Sj=np.diag([getattr(unc.jitter, k) ** 2 for k in jitter]), Csel=selector(err_idx),
                       th_max=math.radians(problem.limits.max_landing_deg), Qe=np.diag(T) @ np.diag(qe) @ np.diag(T))


@dataclass
class Rounds:
    """The rows' linear data of every copy (:class:`.gains.Rows`), as the NLP's parameters take them."""

    Rs: list[np.ndarray]
    Rp: list[np.ndarray]
    Rj: list[np.ndarray]


class JointPoints:
    """The numeric side of :class:`.joint.JointNLP` (its base): everything here reads the built NLP's layout
    (``vars``), its outputs and its copies, and builds nothing."""

    @property
    def T(self) -> np.ndarray:
        """The typical sizes the covariances are measured in (its :class:`Coordinates`, ``coords``)."""
        return self.coords.T

    @property
    def typ(self) -> np.ndarray:
        """The design's scales the certificate is posed in."""
        return self.coords.typ

    @property
    def Qe(self) -> np.ndarray:
        """The start-up's weights in the ``T`` coordinates."""
        return self.coords.Qe

    def start(self, plate, states: list[np.ndarray], qs: list[np.ndarray], K: np.ndarray | None = None,
              Ki: np.ndarray | None = None, approach: float = 1.0
              ) -> tuple[np.ndarray, Rounds, GainProblem, tuple[np.ndarray, np.ndarray]]:
        """The start from a plate, each copy's fixed point and corrected parameters, and gains (the sequential
        design's, :mod:`.robust`; ``None``: designed here by the gain NLP on these copies): each copy's orbit
        re-simulated for this NLP's sensitivities, its linear data, every covariance, Gramian and certificate at
        their values there, the slacks at what the start breaks; the shot cycles (with :attr:`shots`) the run
        from ``approach`` of the way from each copy's own cycle to the nominal one (:func:`.transients.shoot`).
        Returns ``x0``, the rows' sensitivities, the copies' linear data and the gains."""
        from types import SimpleNamespace

        values: dict[str, Any] = {"p": plate.vector()}
        for j, (s_j, q_j) in enumerate(zip(states, qs)):
            pre = "" if j == 0 else f"sc{j}."
            p_j = plate.replace(**{k: float(v) for k, v in zip(self.fb_params, q_j)})
            rec = Simulator(self.cycles[j]).cycle_map(s_j, p_j)
            w = self.trs[j].initial_w(rec)
            values[f"{pre}s"] = s_j
            values.update({f"{pre}cycle.{k}": v for k, v in self.trs[j].layout.unpack(w).items()})
            if j:
                values[f"{pre}q"] = q_j
        nfb = len(self.fb_params)
        values.update(K=np.zeros((nfb, 3)), K_i=np.zeros((nfb, len(self.err_idx))))
        point = SimpleNamespace(x=self.vars.pack(values), values={k: np.atleast_1d(v) for k, v in values.items()},
                                plate=plate)
        empty = Rounds(*([np.zeros((len(self.rows), w))] * len(self.scenarios) for w in (3, nfb, len(self.jitter))))
        self._par_last = self.parameters(0.0, empty)
        gp = gain_problem(self, point, self.maps(point))
        if K is None:
            K, Ki, _ = gains_of(gp, self.problem, self.err_idx)
        values.update(K=K, K_i=Ki)
        rows = Rounds([c.rows.Rs for c in gp.copies], [c.rows.Rp for c in gp.copies], [c.rows.Rj for c in gp.copies])
        x = self.vars.pack(values)
        ev = self.outputs.call({"x": x, "par": self.parameters(0.0, rows)})
        for j in range(len(self.scenarios)):
            pre = "" if j == 0 else f"sc{j}."
            Acl, W = np.asarray(ev[f"Acl{j}"]), np.asarray(ev[f"W{j}"])
            Ti = np.diag(1 / self.T)
            As = Ti @ Acl @ np.diag(self.T)
            P = lyapunov(As, Ti @ W @ Ti)
            G = lyapunov(As.T, self.Qe)
            Xc = np.linalg.solve(np.diag(self.typ), Acl @ np.diag(self.typ))
            L = schur_cohn_start(Xc, self.problem.design.rho_max, self.problem.design.margin)
            for name, v in zip(("P", "G"), (P, G)):
                values.update(sym_values(f"{pre}{name}", v))
            for (name, *_), v in zip(self._lifted[j].variables, L):
                values[name] = v
            ds0 = np.asarray(states[0]) - np.asarray(states[j])
            r = (np.asarray(qs[j]) - np.asarray(qs[0])) + K @ ds0
            values[f"{pre}z"] = np.linalg.lstsq(Ki, r, rcond=None)[0]
            if j and self.shots:
                law = law_of(self.fb_params, self.integral.errors, K, Ki, states[0], plate)
                rest = 1.0 - approach
                values.update(start_values(Simulator(self.cycles[j]), self.trs_shot[j], law,
                                           np.asarray(states[0]) - rest * ds0, pre, self.shots,
                                           rest * values[f"{pre}z"]))
        if self.medians:
            values.update(self._window_values([np.asarray(ev[f"Acl{j}"]) for j in range(len(self.scenarios))]))
            values.update(self.median_values(values))
        # slacks: what the start breaks of each chance constraint (its value on the orbit plus 3 predicted sd
        # beyond its limit, relative to it), and a little more: a slack on its bound would make the barrier's
        # gradient mu / slack huge
        par = dict(zip(self.param_names, self.parameters(0.0, rows)))          # this problem's limits (a view's own)
        for r in predicted(gp, K, Ki)["rows"]:
            pre = "" if r["copy"] == "nominal" else f"{r['copy']}."
            lim = float(self._limit(par, r["quantity"]))
            excess = (r["value"] + SIGMAS * r["sd"] - lim) / abs(lim)
            values[f"{pre}slack_{r['quantity']}"] = max(excess, 0.0) + SLACK0
        return self.vars.pack(values), rows, gp, (K, Ki)

    def _window_values(self, Acls: list[np.ndarray]) -> dict[str, float]:
        """The window's Gramians (``Xw0``, ``Xw2`` of every copy) of the closed loops ``Acls``."""
        out: dict[str, float] = {}
        T = np.diag(self.T)
        for j, Acl in enumerate(Acls):
            As = np.linalg.solve(T, Acl @ T)
            for i in (0, 2):
                out.update(sym_values(f"{'' if j == 0 else f'sc{j}.'}Xw{i}", lyapunov(As.T, unit(As.shape[0], i))))
        return out

    def point_of(self, sol: Solution, **changes: Any) -> Solution:
        """A solution of another joint NLP of the same problem as a point of this one: the blocks they share kept,
        the others at their start values (``changes``: other fields of the solution)."""
        x = self.vars.pack({k: v for k, v in sol.values.items() if k in self.vars})
        return replace(sol, x=x, values=self.vars.unpack(x), **changes)

    def lift(self, other: "JointPoints", sol: Solution) -> np.ndarray:
        """This NLP's point (with :attr:`medians`) at a solution of ``other`` (the same problem without them): its
        blocks kept, the window's Gramians and the medians computed there."""
        ev = other.outputs.call({"x": sol.x, "par": np.zeros(other._par_syms.numel())})
        values = dict(self.point_of(sol).values)
        values.update(self._window_values([np.asarray(ev[f"Acl{j}"]) for j in range(len(self.scenarios))]))
        values.update(self.median_values(values))
        return self.vars.pack(values)

    def median_values(self, values: dict) -> dict[str, float]:
        """The :data:`MEDIANS` that a point's covariances (its ``values``) give: what their equations hold."""
        sds = [[math.sqrt(max(float(np.ravel(values[f"{'' if j == 0 else f'sc{j}.'}P{i}{i}"])[0]), 0.0))
                for j in range(len(self.scenarios))] for i in (0, 2)]
        return {name: mixture_median(self.shares, sd) for name, sd in zip(MEDIANS, sds)}

    def maps(self, sol: Solution) -> list[tuple[np.ndarray, np.ndarray]]:
        """Every copy's open-loop ``(A_j, B_j)`` at a solution (they depend on no parameter)."""
        par = getattr(self, "_par_last", None)
        if par is None:
            par = np.zeros(self._par_syms.numel())
        ev = self.outputs.call({"x": sol.x, "par": par})
        return [(np.asarray(ev[f"M{j}"]), np.asarray(ev[f"B{j}"])) for j in range(len(self.scenarios))]

    def orbits_of(self, values: dict, plate) -> tuple[list[np.ndarray], list[np.ndarray]]:
        """Every copy's section state and corrected parameters at a solution's ``values`` (the nominal copy's are
        ``plate``'s), as :meth:`start` takes them."""
        states = [np.asarray(values["s" if j == 0 else f"sc{j}.s"], float) for j in range(len(self.scenarios))]
        qs = [np.array([plate[k] for k in self.fb_params])] + [np.asarray(values[f"sc{j}.q"], float)
                                                                for j in range(1, len(self.scenarios))]
        return states, qs

    def gains_of(self, values: dict) -> tuple[np.ndarray, np.ndarray]:
        nfb = len(self.fb_params)
        return (np.asarray(values["K"], float).reshape((nfb, 3), order="F"),
                np.asarray(values["K_i"], float).reshape((nfb, len(self.err_idx)), order="F"))

    def slacks(self, sol: Solution) -> dict[str, float]:
        """The chance constraints the solution breaks: ``copy/quantity -> slack`` (relative to the limit)."""
        out = {}
        for name, v in sol.values.items():
            if "slack_" in name and float(v[0]) > 1e-7:
                pre, _, q = name.partition("slack_")
                out[f"{pre.rstrip('.') or 'nominal'}/{q}"] = float(v[0])
        return out

    @staticmethod
    def _limit(par: dict, name: str) -> Any:
        if name in FRICTION_ROWS:
            return par["mu"]
        if name == "apex":
            return par["apex"]
        if name == "landing_deg":
            return par["max_landing_deg"]
        return par[name.split("_", 1)[1]]

    def parameters(self, theta: float, rows: Rounds, shot: float = 0.0, mix: tuple = DESIGN,
                   approach: float = 1.0) -> np.ndarray:
        """The NLP's parameters at the target ``theta`` (rad) with the rows' sensitivities ``rows``, the share
        ``shot`` of the corners' start-up cost that is their shot cycles', where their run starts (``approach``,
        :data:`.joint.PARAMS`) and the cost's ``mix`` (:data:`DESIGN`, :data:`.joint.FLOORS`)."""
        lim, unc = self.problem.limits, self.problem.uncertainty
        mu = self.problem.object.mu
        head = [theta, lim.speed, lim.accel, lim.stroke, lim.apex, lim.max_landing_deg, mu,
                mu if unc is None else unc.lowest_mu(mu), shot, approach, *mix, *optional_limits(self.problem).values()]
        tail = [np.asarray(R[j], float).ravel(order="F") for j in range(len(self.scenarios)) for R in (rows.Rs, rows.Rp, rows.Rj)]
        return np.concatenate([np.array(head, float), *tail])

    def box(self, x0: np.ndarray, size: float | None) -> tuple[np.ndarray, np.ndarray]:
        """The variable bounds with the plate held within ``size`` times its bounds' widths of where ``x0`` has
        it (a trust region: the rows' sensitivities are a local model); ``None``: the plain bounds."""
        lbx, ubx = self.lbx.copy(), self.ubx.copy()
        if size is not None:
            sl = self.vars.slice("p")
            width = np.where(np.isfinite(ubx[sl] - lbx[sl]), ubx[sl] - lbx[sl], 0.0)
            lbx[sl] = np.maximum(lbx[sl], x0[sl] - size * width)
            ubx[sl] = np.minimum(ubx[sl], x0[sl] + size * width)
        return lbx, ubx

    def at_box(self, x: np.ndarray, size: float, x0: np.ndarray, tol: float = 1e-6) -> bool:
        """Does the plate of the point ``x`` rest on the trust region's edge (not on the problem's own bounds)?"""
        lbx, ubx = self.box(x0, size)
        sl = self.vars.slice("p")
        x = x[sl]
        edge = ((np.abs(x - lbx[sl]) < tol * (1 + np.abs(x))) & (lbx[sl] > self.lbx[sl])) | \
               ((np.abs(ubx[sl] - x) < tol * (1 + np.abs(x))) & (ubx[sl] < self.ubx[sl]))
        return bool(np.any(edge & (lbx[sl] < ubx[sl])))


__all__ = ["JointPoints", "MEDIANS", "Rounds", "SLACK0"]
