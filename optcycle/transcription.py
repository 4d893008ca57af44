"""Multiple shooting of one cycle, and its monodromy with event-time sensitivities.

The cycle map ``P(s; p)`` is written as a square system of shooting equations in the inner
unknowns ``w`` (the node states of the roll and the hop, and the event times ``tau = (t_nmin,
t_liftoff, t_flight)``):

- roll: ``n_roll`` intervals over ``[0, dt1]``, each ``steps`` steps of an explicit 8th-order
  Runge-Kutta method (fixed steps; the simulator's adaptive integration is the independent check);
- hop: ``n_hop`` intervals over ``[0, t_nmin]``, ending where ``N = n_min`` (the friction cone is
  enforced up to there), then one interval to ``t_liftoff``, ending on the lift-off guard ``N = 0``;
- flight: one RK4 step of length ``t_flight`` (exact: the flight field is ballistic), ending on the
  landing guard; then the collision map gives ``s_next``.

``gaps(s, p, w) = 0`` closes the shooting gaps and the three guards. The derivatives of ``s_next``
with respect to ``s`` and ``p`` *through* the closed shooting system, with the event times
moving with the state (the implicit-function form of the saltation terms), are built by the
chain rule from node to node: ``M = dP/ds`` (3 x 3) and ``B = dP/dp`` (3 x 6). The same object
serves the NLP (symbolic) and the analysis (evaluated at the simulator's orbit).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from .cycle import Cycle, Plate
from .physics.plate import quintic
from .problem import PLATE_PARAMS, PhaseGrid

FLIGHT_SAMPLES = 8
"""Points in the plate's return where the NLP keeps the disk above the plate and below the apex."""


@dataclass(frozen=True)
class Grid:
    roll: PhaseGrid
    hop: PhaseGrid


def _tableau() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Butcher tableau of the 8th-order Dormand-Prince method (DOP853's 12-stage solution)."""
    from scipy.integrate._ivp import dop853_coefficients as d
    n = d.N_STAGES
    return d.A[:n, :n], d.B, d.C[:n]


TABLEAU = _tableau()
SAMPLE_STAGES = (6, 9, 10)
"""Stages (c = 0.25, 0.6, 0.857) whose values sample the contact forces inside each step."""


def _rk(ode, q, t0, h, steps: int, pl):
    """``steps`` fixed steps of the explicit 8th-order Runge-Kutta method on ``ode(q, t, pl)``.

    Returns the end state and samples ``(state, time)`` at every step's start and at its stages
    (the stage values approximate the solution at the stage times; they serve the validity
    constraints, which the simulator then checks on the exact solution)."""
    A, b, c = TABLEAU
    samples = []
    for i in range(steps):
        t = t0 + i * h
        ks = []
        for j in range(len(b)):
            qj = q
            for l in range(j):
                if A[j, l] != 0.0:
                    qj = qj + (h * A[j, l]) * ks[l]
            ks.append(ode(qj, t + c[j] * h, pl))
            if j in SAMPLE_STAGES:
                samples.append((qj, t + c[j] * h))
        samples.append((q, t))
        q = q + h * sum(float(b[j]) * ks[j] for j in range(len(b)) if b[j] != 0.0)
    return q, samples


def _rk4_step(f, y, h):
    k1 = f(y)
    k2 = f(y + h / 2 * k1)
    k3 = f(y + h / 2 * k2)
    k4 = f(y + h * k3)
    return y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


class Transcription:
    """Symbolic shooting system of one cycle: unknowns, equations, outputs and sensitivities.

    Symbols: ``s`` (3), ``p`` (6, :data:`optcycle.problem.PLATE_PARAMS` order), ``w`` (inner
    unknowns: node states, event times, lifted sensitivities). ``M = dP/ds`` (3 x 3) and
    ``B = dP/dp`` for the plate parameters named in ``params`` (3 x len(params)).
    """

    def __init__(self, cycle: Cycle, grid: Grid, params: tuple[str, ...] = PLATE_PARAMS) -> None:
        self.cycle, self.grid, self.params = cycle, grid, tuple(params)
        ode = cycle.ode
        s, pv = ca.SX.sym("s", 3), ca.SX.sym("p", 6)
        p = Plate(*ca.vertsplit(pv))
        t_n, t_lo, t_fl = ca.SX.sym("t_nmin"), ca.SX.sym("t_liftoff"), ca.SX.sym("t_flight")
        self.s, self.p, self.tau = s, pv, ca.vertcat(t_n, t_lo, t_fl)
        n_min = cycle.n_min

        # --- shooting gaps and contact samples -------------------------------------------------
        # roll over [0, dt1]; hop until N = n_min (where the friction cone stops being checked);
        # its tail until lift-off (N = 0)
        phases = (("roll", grid.roll, 0.0, p.dt1), ("hop", grid.hop, 0.0, t_n), ("tail", PhaseGrid(nodes=1, steps=max(2, grid.hop.steps // 2)), t_n, t_lo - t_n))
        gaps, guards, node_maps, nodes_all = [], [], [], []   # node_maps: (node symbol, its expression)
        self.samples: dict[str, tuple[ca.SX, ca.SX]] = {}
        q = s[:2]
        for phase, g, t0, T in phases:
            pl = ca.vertcat(*Cycle.phase_plate_args("roll" if phase == "roll" else "hop", p))
            h_int = T / g.nodes
            Ns, fs = [], []
            for i in range(g.nodes):
                node = ca.SX.sym(f"{phase}{i + 1}", 2)
                q_end, samples = _rk(ode, q, t0 + i * h_int, h_int / g.steps, g.steps, pl)
                gaps.append(node - q_end)
                node_maps.append((node, q_end))
                nodes_all.append(node)
                for qs, ts in samples + ([(node, t0 + T)] if i == g.nodes - 1 else []):
                    N, f = cycle.forces(qs, ts, pl)
                    Ns.append(N)
                    fs.append(f)
                q = node
            self.samples[phase] = (ca.vertcat(*Ns), ca.vertcat(*fs))
            if phase == "hop":
                guards.append(cycle.forces(q, t_n, pl)[0] - n_min)
        q_lo = q
        pl_hop = ca.vertcat(*Cycle.phase_plate_args("hop", p))
        N_lo = cycle.forces(q_lo, t_lo, pl_hop)[0]
        self.q_lo = q_lo

        # --- flight and collision ------------------------------------------------------------------
        y_lo = cycle.liftoff_state(s, q_lo, t_lo, p)
        y_land = _rk4_step(cycle.flight, y_lo, t_fl)
        land = cycle.landing_gap(y_land)
        s_next = cycle.section_after(y_land)
        guards += [N_lo, land]

        dt3 = t_lo + t_fl - p.dt2
        c_lo, cv_lo, _ = cycle.centre_rates(y_lo)
        dx3 = cv_lo[0] * dt3 + p.alpha
        clear, heights = [], []
        for j in range(1, FLIGHT_SAMPLES + 1):
            sigma = dt3 * j / (FLIGHT_SAMPLES + 1)                # time into the plate's return
            yj = _rk4_step(cycle.flight, y_lo, p.dt2 - t_lo + sigma)
            cy = cycle.centre_rates(yj)[0][1] - cycle.dyn.r - cycle.y1
            clear.append(cy - (p.dy2 - quintic(sigma, dt3, p.dy2)[0]))
            heights.append(cy)

        self.s_next = s_next
        self.clearance = ca.vertcat(*clear)
        self.heights = ca.vertcat(*heights)
        self.dt3, self.dx3 = dt3, dx3
        self.y_lo = y_lo
        self.n_nodes = len(nodes_all)
        self.M, self.B = self._sensitivities(node_maps, ca.vertcat(*guards), s_next)
        self.w = ca.vertcat(*nodes_all, self.tau, self.sens)
        self.gaps = ca.vertcat(*gaps, *guards, self.sens_gaps)
        self.n_states = 2 * self.n_nodes + 3                 # nodes and event times; the rest is sens
        self._sens_fn = ca.Function("sens_rhs", [self.s, self.p, self.w], [self._sens_rhs])

    def _sensitivities(self, node_maps, guards, s_next):
        """``dP/ds`` and ``dP/dp`` through the closed shooting system, event times included.

        Directions: ``s`` (3), the plate parameters in :attr:`params`, ``tau`` (3). The
        sensitivities of the node states are lifted: each node has a 2 x k matrix of unknowns, one
        column per direction it depends on, tied to its predecessor's by the interval map's
        Jacobian (the discrete variational equation). Every equation stays local, so the NLP's
        Hessian stays sparse and cheap.
        """
        cols = [PLATE_PARAMS.index(n) for n in self.params]
        dirs = ca.vertsplit(self.s) + [self.p[i] for i in cols] + ca.vertsplit(self.tau)
        nb = len(dirs)
        known: list[tuple[ca.SX, ca.SX]] = []          # (node symbol, its full-width sensitivity)
        sens, sens_gaps, sens_rhs = [], [], []

        def total(expr):
            d = ca.SX(expr.numel(), nb)
            for j, sym in enumerate(dirs):
                if ca.depends_on(expr, sym):
                    d[:, j] = d[:, j] + ca.jacobian(expr, sym)
            for sym, Phi in known:
                if ca.depends_on(expr, sym):
                    d = d + ca.mtimes(ca.jacobian(expr, sym), Phi)
            return d

        for node, expr in node_maps:
            rhs = total(expr)
            used = [j for j in range(nb) if rhs[:, j].nnz() > 0]
            phi = ca.SX.sym(f"sens{len(sens) + 1}", 2 * len(used))
            Phi = ca.SX(2, nb)
            Phi[:, used] = ca.reshape(phi, 2, len(used))
            sens.append(phi)
            sens_gaps.append(ca.vec(ca.reshape(phi, 2, len(used)) - rhs[:, used]))
            sens_rhs.append(ca.vec(rhs[:, used]))
            known.append((node, Phi))
        Dg, Ds = total(guards), total(s_next)
        k = nb - 3                                      # the last three directions are the event times
        # guards stay zero: Dg[:, :k] + Dg[:, k:] dtau = 0
        dtau = -ca.solve(Dg[:, k:], Dg[:, :k])
        D = Ds[:, :k] + ca.mtimes(Ds[:, k:], dtau)
        self.dtau = dtau
        self.sens = ca.vertcat(*sens)
        self.sens_gaps = ca.vertcat(*sens_gaps)
        self._sens_rhs = ca.vertcat(*sens_rhs)
        return D[:, :3], D[:, 3:k]

    def function(self) -> ca.Function:
        """``(s, p, w) -> (gaps, s_next, M, B, dtau)`` as one CasADi function."""
        return ca.Function("cycle_shooting", [self.s, self.p, self.w],
                           [self.gaps, self.s_next, self.M, self.B, self.dtau],
                           ["s", "p", "w"], ["gaps", "s_next", "M", "B", "dtau"])

    def node_times(self, dt1: float, t_n: float, t_lo: float) -> list[tuple[str, float]]:
        """(phase, time from the phase's start) of every node, in the order of ``w``."""
        g = self.grid
        return ([("roll", dt1 * (i + 1) / g.roll.nodes) for i in range(g.roll.nodes)]
                + [("hop", t_n * (i + 1) / g.hop.nodes) for i in range(g.hop.nodes)] + [("hop", t_lo)])

    def initial_w(self, rec) -> np.ndarray:
        """``w`` from a simulated cycle (a :class:`optcycle.simulate.CycleRecord` with dense output)."""
        dense = dict(zip(("roll", "hop"), rec.dense[:2]))
        times = self.node_times(float(rec.plate.dt1), rec.t_nmin, rec.t_liftoff)
        nodes = [dense[phase](t) for phase, t in times]
        w = np.concatenate(nodes + [[rec.t_nmin, rec.t_liftoff, rec.t_flight], np.zeros(self.sens.numel())])
        return self.complete_sensitivities(np.asarray(rec.s0, float), np.array(rec.plate, float), w)

    def complete_sensitivities(self, s: np.ndarray, p: np.ndarray, w: np.ndarray) -> np.ndarray:
        """``w`` with its lifted sensitivities consistent with its nodes (exact after one sweep per
        node: each node's sensitivity depends only on its predecessors')."""
        w = np.array(w, float)
        k = self.n_states
        for _ in range(self.n_nodes):
            w[k:] = np.asarray(self._sens_fn(s, p, w)).ravel()
        return w


__all__ = ["Grid", "Transcription", "FLIGHT_SAMPLES"]
