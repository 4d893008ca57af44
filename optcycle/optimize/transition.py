"""The multi-cycle NLP of a transition (issue 17 items 4, 5): ``N`` cycles of the plate, each with its own
parameters ``p_k``, that take the disk from a given section state ``s_0`` (a designed cycle's fixed point,
or the disk at rest) to another design's fixed point ``s_N = s_B``.

Per cycle ``k`` the NLP holds ``p_k`` (inside the problem's ``bounds``; a parameter without bounds fixed, ``alpha``
free for the re-centred stage), the section state ``s_k`` and one shooting transcription
(:class:`~optcycle.transcription.Transcription`, without sensitivities: nothing here is a monodromy). Its
constraints are the cycle NLP's own builders (:mod:`.builders`): the shooting gaps and guards, the chain
``s_{k+1} = P(s_k; p_k)``, ``validity`` (normal force, the friction cone with ``mu (1 - friction_margin)``,
clearance, apex, ``dt3``, event order, the rigid lift-off), ``stage`` (each return re-centres the stage) and
``limits`` (speed, acceleration, stroke, jerk of roll, hop and return), each limit backed off by
:data:`LIMIT_MARGIN` for the tracking corrections. The cost keeps the plate near a reference schedule
(``sum |(p_k - p_ref,k) / width|^2``, the widths those of the bounds), plus :data:`SMOOTH` times the change
from cycle to cycle. States are relative to the end design's target position.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..cycle import Cycle
from ..layout import Layout
from ..plates import Plate
from ..problem import Problem
from ..simulator import PhaseError, Simulator
from ..transcription import Transcription, grids
from .builders import Constraints, ipopt_options, limits, parameter_names, parameter_values, stage, validity

LIMIT_MARGIN = 0.05
"""The plan keeps its speed, acceleration and jerk this fraction inside the limits (room for the tracking law)."""
SMOOTH = 1.0
"""Weight of the plate's change from one cycle to the next, against its distance from the reference."""


@dataclass
class Plan:
    """A solved (or failed) plan: IPOPT's status, the plates ``p_0 .. p_{N-1}``, the section states
    ``s_0 .. s_N`` (relative to the end target), each cycle's return duration ``dt3`` (s)."""

    status: str
    success: bool
    iterations: int
    wall_s: float
    plates: list[Plate]
    states: np.ndarray
    dt3: np.ndarray


class TransitionNLP:
    """``N`` chained cycles of one problem from a fixed ``s_0`` to a fixed ``s_N``; built once per ``N``."""

    def __init__(self, problem: Problem, cycles: int, model: str | None = None) -> None:
        self.problem, self.N = problem, int(cycles)
        self.cycle = Cycle(problem, model or problem.model)
        self.tr = Transcription(self.cycle, grids(problem.discretisation), sensitivities=False)
        fn = self.tr.function()
        names = self.cycle.family.names
        V = self.vars = Layout()
        par = {k: ca.SX.sym(k) for k in parameter_names(problem)}
        ends = ca.SX.sym("ends", 6)                               # s_0 and s_N
        ref = ca.SX.sym("ref", len(names), self.N)                # the reference plates, one column per cycle
        C = Constraints()
        s = ends[:3]
        width = np.array([hi - lo if hi > lo else 1.0 for lo, hi in (self._bounds(k, 0.0) for k in names)])
        cost, prev, dts = 0, None, []
        for k in range(self.N):
            pk = V.add(f"p{k}", ca.SX.sym(f"p{k}", len(names)))
            wk = V.add(f"w{k}", ca.SX.sym(f"w{k}", self.tr.w.numel()))
            out = fn.call({"s": s, "p": pk, "w": wk})
            plate = self.cycle.plate(pk)
            dts.append(out["dt3"])
            C.eq(f"c{k}.shooting", out["gaps"])
            validity(C, out, plate, par, self.cycle.model, f"c{k}.")
            limits(C, stage(C, out, plate, problem, False, f"c{k}."), plate, par, f"c{k}.")
            cost = cost + ca.sumsqr((pk - ref[:, k]) / width)
            if prev is not None:
                cost = cost + SMOOTH * ca.sumsqr((pk - prev) / width)
            prev = pk
            if k < self.N - 1:
                s = V.add(f"s{k + 1}", ca.SX.sym(f"s{k + 1}", 3))
                C.eq(f"c{k}.chain", out["s_next"] - s)
            else:
                C.eq("arrival", out["s_next"] - ends[3:], "the end design's fixed point", structural=False)
        g, self.lbg, self.ubg, self.families = C.build()
        self._par = ca.vertcat(*par.values(), ends, ca.vec(ref))
        opts = {**ipopt_options(problem), "ipopt.max_iter": max(problem.design.max_iter, 500)}
        self.solver = ca.nlpsol("optcycle_transition", "ipopt", {"x": V.x, "p": self._par, "f": cost, "g": g}, opts)
        self.dt3_fn = ca.Function("plan_dt3", [V.x, self._par], [ca.vertcat(*dts)])

    def _bounds(self, name: str, value: float) -> tuple[float, float]:
        pb = self.problem
        if name in pb.bounds:
            return tuple(pb.bounds[name])
        if name == "alpha" and pb.stage.closed:
            return (-pb.limits.stroke, pb.limits.stroke)
        return (value, value)

    def parameters(self, s0: np.ndarray, sN: np.ndarray, ref: list[Plate]) -> np.ndarray:
        """The NLP's parameter vector: the problem's limits backed off by :data:`LIMIT_MARGIN`, the ends, the
        reference plates."""
        pb = self.problem
        lim = pb.limits
        tight = pb.with_changes(limits={**lim.model_dump(), "speed": lim.speed * (1 - LIMIT_MARGIN),
                                        "accel": lim.accel * (1 - LIMIT_MARGIN),
                                        **({} if lim.jerk is None else {"jerk": lim.jerk * (1 - LIMIT_MARGIN)})})
        base = parameter_values(tight, 0.0, (0.0, 0.0))
        R = np.column_stack([p.vector() for p in ref])
        return np.concatenate([base, s0, sN, R.ravel(order="F")])

    def initial_guess(self, sim: Simulator, s0: np.ndarray, sN: np.ndarray, ref: list[Plate]) -> np.ndarray:
        """States on the straight line from ``s_0`` to ``s_N``, each cycle's nodes from one simulated cycle of
        its reference plate from that state (or, where that cycle cannot be simulated, from ``s_N``)."""
        values: dict[str, np.ndarray] = {}
        for k, p in enumerate(ref):
            sk = s0 + (sN - s0) * k / self.N
            try:
                rec = sim.cycle_map(sk, p, strict=False)
            except PhaseError:
                rec = sim.cycle_map(sN, ref[-1], strict=False)
            values[f"p{k}"], values[f"w{k}"] = p.vector(), self.tr.initial_w(rec)
            if k:
                values[f"s{k}"] = sk
        return self.vars.pack(values)

    def solve(self, s0: np.ndarray, sN: np.ndarray, ref: list[Plate], x0: np.ndarray) -> Plan:
        """Solve from ``x0``; a failed solve is a :class:`Plan` with ``success`` False and IPOPT's status."""
        lbx, ubx = self.vars.stacked("lb"), self.vars.stacked("ub")
        names = self.cycle.family.names
        for k in range(self.N):
            sl = self.vars.slice(f"p{k}")
            b = [self._bounds(n, float(ref[-1][n])) for n in names]
            lbx[sl], ubx[sl] = [lo for lo, _ in b], [hi for _, hi in b]
        x0 = np.clip(x0, lbx, ubx)
        par = self.parameters(s0, sN, ref)
        t0 = time.perf_counter()
        try:
            sol = self.solver(x0=x0, p=par, lbx=lbx, ubx=ubx, lbg=self.lbg, ubg=self.ubg)
            st = self.solver.stats()
            status, ok, it = st["return_status"], bool(st["success"]), int(st["iter_count"])
            x = np.asarray(sol["x"]).ravel()
        except RuntimeError as exc:                  # an evaluation error inside IPOPT: a failed plan
            status, ok, it, x = f"Solver_Error ({str(exc).splitlines()[0][:100]})", False, 0, x0
        wall = time.perf_counter() - t0
        v = self.vars.unpack(x)
        plates = [self.cycle.plate(v[f"p{k}"].tolist()) for k in range(self.N)]
        states = np.array([s0] + [v[f"s{k}"] for k in range(1, self.N)] + [sN])
        dt3 = np.asarray(self.dt3_fn(x, par)).ravel()
        return Plan(status, ok, it, wall, plates, states, dt3)


def reference(start: Plate, end: Plate, cycles: int) -> list[Plate]:
    """The reference schedule: the plate interpolated linearly from ``start`` to ``end`` over the cycles
    (``start`` itself where there is no start design: the end plate throughout)."""
    out = []
    for k in range(cycles):
        a = (k + 1) / cycles
        out.append(end.replace(**{n: (1 - a) * float(start[n]) + a * float(end[n]) for n in end}))
    return out


__all__ = ["LIMIT_MARGIN", "Plan", "TransitionNLP", "reference"]
