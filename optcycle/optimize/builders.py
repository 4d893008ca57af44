"""Builder functions of the design NLP: named variables, the cycle's equations, validity, the stage's
limits, stability, and the NLP's parameters. Each takes the variables' :class:`~optcycle.layout.Layout`
and the :class:`Constraints` it adds to; :mod:`optcycle.optimize.nlp` assembles them."""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from typing import Any, Sequence

import casadi as ca
import numpy as np

from ..cycle import DT3_MIN
from ..phases import CONTACT
from ..layout import Layout
from ..plates import LIFTOFF_SEGMENT, LIMITED, SEGMENTS, STAGE_SEGMENTS, Plate, quintic_limits
from ..problem import Problem
from ..transcription import Transcription
from .objectives import OBJECTIVES, Lifted

IPOPT_PRINT_LEVEL = int(os.environ.get("OPTCYCLE_IPOPT_PRINT", "0"))
"""IPOPT's print level (0-12); set OPTCYCLE_IPOPT_PRINT=5 to watch the iterations."""
PARAMETERS = ("theta_target", "w_nonnormal", "w_gain", "speed", "accel", "stroke", "apex", "mu")
"""The NLP's parameters: target (rad), regularisation weights, the stage's limits (SI) and the friction
coefficient the cone is enforced with (``mu (1 - friction_margin)``); then :func:`optional_limits`."""


def optional_limits(problem: Problem) -> dict[str, float]:
    """The optional limits the problem declares (``limits.jerk``, m/s^3), NLP parameters after the others: a
    problem without them builds the NLP it built before they existed."""
    return {} if problem.limits.jerk is None else {"jerk": float(problem.limits.jerk)}


def parameter_names(problem: Problem) -> tuple[str, ...]:
    """The names of the NLP's parameters for this problem, in the order of :func:`parameter_values`."""
    return PARAMETERS + tuple(optional_limits(problem))


def parameter_values(problem: Problem, theta: float, weights: tuple[float, float]) -> np.ndarray:
    """The NLP's parameter vector; ``weights`` are (non-normality, gain)."""
    lim = problem.limits
    return np.array([theta, *weights, lim.speed, lim.accel, lim.stroke, lim.apex,
                     problem.object.mu * (1 - problem.design.friction_margin), *optional_limits(problem).values()],
                    float)


@dataclass
class Family:
    """A named family of constraints: rows ``[start, stop)`` of ``g``, the problem-file key, and whether it is
    structural: an equation that holds at every solution (the orbit, its derivatives, a covariance), never a limit
    that binds (:func:`.explain.active` does not report it)."""

    name: str
    start: int
    stop: int
    key: str
    structural: bool = False


class Constraints:
    """Named constraint families, assembled into ``lbg <= g <= ubg``."""

    def __init__(self) -> None:
        self.items: list[tuple[str, ca.SX, Any, Any, str, bool]] = []

    def eq(self, name: str, expr: ca.SX, key: str = "", structural: bool = True) -> None:
        """An equality family; structural (:class:`Family`) unless it is a requirement of the problem's own that
        a design may have to pay for (``structural=False``: the closed stage, a transition's arrival)."""
        self.items.append((name, ca.vec(expr), 0.0, 0.0, key, structural))

    def ineq(self, name: str, expr: ca.SX, lb: Any, ub: Any, key: str = "") -> None:
        self.items.append((name, ca.vec(expr), lb, ub, key, False))

    def build(self) -> tuple[ca.SX, np.ndarray, np.ndarray, list[Family]]:
        exprs, lbs, ubs, index, i = [], [], [], [], 0
        for name, e, lb, ub, key, structural in self.items:
            n = e.numel()
            if n == 0:
                continue
            exprs.append(e)
            lbs.append(np.broadcast_to(np.asarray(lb, float), (n,)))
            ubs.append(np.broadcast_to(np.asarray(ub, float), (n,)))
            index.append(Family(name, i, i + n, key, structural))
            i += n
        return ca.vertcat(*exprs), np.concatenate(lbs), np.concatenate(ubs), index


def violated(nlp: Any, g: np.ndarray, tol: float = 1e-7) -> list[tuple[Family, float]]:
    """The constraint families of ``nlp`` (its ``families``, ``lbg``, ``ubg``) that ``g`` violates by more than
    ``tol``, each with its worst violation in the constraint's own units: the one violation scan."""
    out = []
    for fam in nlp.families:
        i, j = fam.start, fam.stop
        worst = float(max(np.max(nlp.lbg[i:j] - g[i:j]), np.max(g[i:j] - nlp.ubg[i:j])))
        if worst > tol:
            out.append((fam, worst))
    return out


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


def gain_variables(V: Layout, name: str, problem: Problem, nfb: int, scales: np.ndarray) -> ca.SX:
    """A gain (nfb x len(scales), column-major) with ``|K_ij| <= max_correction / scale_j``."""
    n = len(scales)
    K_vec = ca.SX.sym(name, nfb * n)
    kb = np.tile(problem.feedback.max_correction / np.asarray(scales), (nfb, 1)).ravel(order="F")
    V.add(name, K_vec, -kb, kb, 0.0)
    return ca.reshape(K_vec, nfb, n)


DEFECT_SCALE = (math.radians(1.0), math.radians(10.0))
"""The first-cycle defect of a scenario is measured in degrees and ten degrees per second."""


def defect_cost(V: Layout, C: Constraints, trs: list[Transcription], s: ca.SX, p: ca.SX
                ) -> tuple[ca.SX, list[ca.SX]]:
    """Each scenario's first cycle from the nominal fixed point ``s`` with the nominal plate ``p`` (its own
    shooting, ``df<j>.cycle``): the mean over scenarios of its squared defect ``P_j(s, p) - s`` in
    :data:`DEFECT_SCALE` (theta, dtheta). A run starts on the nominal cycle with the integrators at zero, so a
    large first step is a transient that can drop the disk; ``design.defect_weight`` weighs it. Returns the cost
    and each scenario's defect ``(theta, dtheta)``, rad and rad/s."""
    defects = []
    for j, tr in enumerate(trs, 1):
        out = tr.function().call({"s": s, "p": p, "w": cycle_variables(V, tr, f"df{j}.cycle")})
        C.eq(f"df{j}.shooting", out["gaps"])
        defects.append(out["s_next"][:2] - s[:2])
    return sum(ca.sumsqr(d / np.array(DEFECT_SCALE)) for d in defects) / max(len(defects), 1), defects


def closed_loop(M: ca.SX, B: ca.SX, K: ca.SX, K_i: ca.SX | None, err_idx: list[int]) -> ca.SX:
    """``A + B K``; with integral action the augmented map on ``(s, z)``, ``z+ = z + C (s - s*)``::

        [[A + B K, B K_i],
         [C,       I    ]]
    """
    A = M + ca.mtimes(B, K)
    if K_i is None:
        return A
    from .gains import selector
    return ca.vertcat(ca.horzcat(A, ca.mtimes(B, K_i)), ca.horzcat(ca.DM(selector(err_idx)), ca.DM.eye(len(err_idx))))


def dynamics(C: Constraints, out: dict[str, ca.SX], s: ca.SX, theta_target: ca.SX | None, pre: str = "") -> None:
    """Shooting gaps and guards, the lifted sensitivities' equations, periodicity ``P(s) = s`` (zero drift), the
    target ``(theta*, 0)`` (a copy without integral action has its fixed point where the parameter error puts it:
    ``theta_target`` None)."""
    C.eq(f"{pre}shooting", out["gaps"])
    C.eq(f"{pre}sensitivities", out["sensitivities"])
    C.eq(f"{pre}periodicity", out["s_next"] - s)
    if theta_target is not None:
        C.eq(f"{pre}target", ca.vertcat(s[0] - theta_target, s[2]), "target.theta_deg")


def validity(C: Constraints, out: dict[str, ca.SX], p: Plate, par: dict[str, ca.SX], model: str,
             pre: str = "") -> None:
    """N >= 0 in contact, the friction cone (with its margin) where checked, the disk above the plate and
    below the apex limit in flight, the plate's return not too short, the events inside the hop. ``par`` may
    hold a phase's own friction coefficient as ``mu_<phase>`` (a chance constraint's, :mod:`.joint`)."""
    for ph in CONTACT:
        mu = par.get(f"mu_{ph.name}", par["mu"])
        N, f = out[f"N_{ph.name}"], out[f"f_{ph.name}"]
        if ph.friction:
            C.ineq(f"{pre}normal_{ph.name}", N, 0.0, ca.inf)
            C.ineq(f"{pre}friction_{ph.name}", (mu * N) ** 2 - f**2, 0.0, ca.inf, "object.mu")
        else:
            C.ineq(f"{pre}normal_{ph.name}", N[:-1], 0.0, ca.inf)       # N = 0 at lift-off by the guard
    C.ineq(f"{pre}clearance", out["clearance"], 0.0, ca.inf)
    C.ineq(f"{pre}apex", out["heights"] - par["apex"], -ca.inf, 0.0, "limits.apex")
    C.ineq(f"{pre}dt3", out["dt3"], DT3_MIN, ca.inf)
    T_hop = p.segment(LIFTOFF_SEGMENT).T
    C.ineq(f"{pre}event_order", ca.vertcat(out["t_liftoff"] - out["t_nmin"], T_hop - out["t_liftoff"]), 0.0, ca.inf)
    if model == "rigid":
        C.ineq(f"{pre}liftoff_gap_accel", out["gap_accel"], 0.0, ca.inf)


def stage(C: Constraints, out: dict[str, ca.SX], p: Plate, problem: Problem, nominal: bool, pre: str = ""
          ) -> dict[str, ca.SX]:
    """The stage's closure (the nominal copy's net travel zero) and re-centring (each return brings the stage
    back: the return's stroke is minus the cycle's travel); returns the cycle's outputs with that return."""
    if problem.stage.recentre or (nominal and problem.stage.closed):
        if nominal and problem.stage.closed:
            C.eq(f"{pre}stage_closed", p.travel() + out["dx3"], "stage.closed", structural=False)
        out = {**out, "dx3": -p.travel()}
    return out


def limits(C: Constraints, out: dict[str, ca.SX], p: Plate, par: dict[str, ca.SX], pre: str = "") -> None:
    """The stage's speed, acceleration, stroke and (where ``par`` has ``jerk``) jerk in every plate motion of
    the cycle: the family's roll and hop, and the flight law's return (a straight quintic), each up to and
    including its ends, so the joints between segments and between cycles are inside too. ``par`` may hold a
    segment's own limit as ``<segment>_<quantity>`` (a chance constraint's, :mod:`.joint`)."""
    quantities = tuple(q for q in LIMITED if q in par)

    def lim(seg):
        return {q: par.get(f"{seg}_{q}", par[q]) for q in quantities}
    rows = {seg: p.family.limits(seg, p, **lim(seg)) for seg in SEGMENTS}
    rows["return"] = quintic_limits(out["dt3"], out["dx3"], -p.hop_rise, **lim("return"))
    for seg in STAGE_SEGMENTS:
        for q in quantities:
            C.ineq(f"{pre}{seg}_{q}", ca.vertcat(*[e for name, e in rows[seg] if name == q]), -ca.inf, 0.0,
                   f"limits.{q}")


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


def variable_bounds(V: Layout, problem: Problem, fb_params: tuple[str, ...] = (),
                    err_idx: Sequence[int] = ()) -> tuple[np.ndarray, np.ndarray]:
    """Variable bounds of the layout ``V`` for a problem: its plate bounds (a parameter without bounds fixed at its
    value; alpha free for a closed stage), the landing limit on every copy's ``theta*``, the gain bounds (of the
    feedback parameters ``fb_params`` and the integrated errors ``err_idx``), and each copy's corrected parameters
    inside their bounds."""
    lb, ub = V.stacked("lb"), V.stacked("ub")
    values = problem.plate.values()
    bounds = dict(problem.bounds)
    if problem.stage.closed and "alpha" in values and "alpha" not in bounds:
        bounds["alpha"] = (-problem.limits.stroke, problem.limits.stroke)      # free for the closure
    sl = V.slice("p")
    lb[sl] = [bounds[k][0] if k in bounds else v for k, v in values.items()]
    ub[sl] = [bounds[k][1] if k in bounds else v for k, v in values.items()]
    th_max = math.radians(problem.limits.max_landing_deg)
    for name in ["s"] + [n for n in V if n.endswith(".s")]:
        lb[V.slice(name).start], ub[V.slice(name).start] = -th_max, th_max
    scales = np.array(problem.design.scales.vector())
    for name, sc in (("K", scales), ("K_i", scales[list(err_idx)])):
        if name in V:
            kb = np.tile(problem.feedback.max_correction / sc, (len(fb_params), 1)).ravel(order="F")
            lb[V.slice(name)], ub[V.slice(name)] = -kb, kb
    for name in [n for n in V if n.endswith(".q")]:
        lb[V.slice(name)] = [bounds[k][0] if k in bounds else -np.inf for k in fb_params]
        ub[V.slice(name)] = [bounds[k][1] if k in bounds else np.inf for k in fb_params]
    return lb, ub
