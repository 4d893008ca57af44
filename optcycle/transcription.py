"""Multiple shooting of one cycle, and its monodromy with event-time sensitivities.

The cycle map ``P(s; p)`` is written as a square system of shooting equations in the inner
unknowns ``w`` (the node states of the roll and the hop, the lift-off time and the flight time):

- roll: ``n_roll`` intervals over ``[0, dt1]``, each ``steps`` RK4 steps;
- hop: ``n_hop`` intervals over ``[0, t_liftoff]``, ending on the lift-off guard ``N = 0``;
- flight: one RK4 step of length ``t_flight`` (exact: the flight field is ballistic), ending on the
  landing guard; then the collision map gives ``s_next``.

``gaps(s, p, w) = 0`` closes the shooting gaps and the two guards. The derivatives of ``s_next``
with respect to ``s`` and ``p`` *through* the closed shooting system, with the event times
moving with the state (the implicit-function form of the saltation terms), are built by the
chain rule from node to node: ``M = dP/ds`` (3 x 3) and ``B = dP/dp`` (3 x 6). The same object
serves the NLP (symbolic) and the analysis (evaluated at the simulator's orbit).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from .cycle import Cycle, Plate
from .physics.plate import quintic
from .problem import PhaseGrid

FLIGHT_SAMPLES = 8
"""Points in the plate's return where the NLP keeps the disk above the plate and below the apex."""


@dataclass(frozen=True)
class Grid:
    roll: PhaseGrid
    hop: PhaseGrid
    samples_per_interval: int = 8


def _rk4(ode, q, t0, h, steps: int, pl, every: int):
    """``steps`` RK4 steps of ``ode(q, t, pl)``; returns the end state and samples every ``every`` steps."""
    samples = []
    t = t0
    for i in range(steps):
        k1 = ode(q, t, pl)
        k2 = ode(q + h / 2 * k1, t + h / 2, pl)
        k3 = ode(q + h / 2 * k2, t + h / 2, pl)
        k4 = ode(q + h * k3, t + h, pl)
        q = q + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        t = t + h
        if (i + 1) % every == 0 and i + 1 < steps:
            samples.append((q, t))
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
    unknowns). Named parts of ``w`` are in :attr:`slices`.
    """

    def __init__(self, cycle: Cycle, grid: Grid) -> None:
        self.cycle, self.grid = cycle, grid
        ode = cycle.ode
        s, pv = ca.SX.sym("s", 3), ca.SX.sym("p", 6)
        p = Plate(*ca.vertsplit(pv))
        t_lo, t_fl = ca.SX.sym("t_liftoff"), ca.SX.sym("t_flight")
        roll_nodes = [ca.SX.sym(f"roll{i + 1}", 2) for i in range(grid.roll.nodes)]
        hop_nodes = [ca.SX.sym(f"hop{i + 1}", 2) for i in range(grid.hop.nodes)]
        self.s, self.p, self.t_lo, self.t_fl = s, pv, t_lo, t_fl

        # --- shooting gaps and contact samples -------------------------------------------------
        gaps, node_maps = [], []              # node_maps: (node symbol, expression it must equal)
        N_samples, f_samples = [], []
        q = s[:2]
        for phase, nodes, T, g in (("roll", roll_nodes, p.dt1, grid.roll), ("hop", hop_nodes, t_lo, grid.hop)):
            pl = ca.vertcat(*Cycle.phase_plate_args(phase, p))
            h_int = T / g.nodes
            every = max(1, g.steps // grid.samples_per_interval)
            for i, node in enumerate(nodes):
                q_end, samples = _rk4(ode, q, i * h_int, h_int / g.steps, g.steps, pl, every)
                gaps.append(node - q_end)
                node_maps.append((node, q_end))
                for qs, ts in [(q, i * h_int)] + samples:
                    N, f = cycle.forces(qs, ts, pl)
                    N_samples.append(N)
                    f_samples.append(f)
                q = node
        q_lo = q
        pl_hop = ca.vertcat(*Cycle.phase_plate_args("hop", p))
        N_lo = cycle.forces(q_lo, t_lo, pl_hop)[0]

        # --- flight and collision ------------------------------------------------------------------
        y_lo = cycle.liftoff_state(s, q_lo, t_lo, p)
        y_land = _rk4_step(cycle.flight, y_lo, t_fl)
        land = cycle.landing_gap(y_land)
        s_next = cycle.section_after(y_land)
        gaps += [N_lo, land]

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

        self.w = ca.vertcat(*roll_nodes, *hop_nodes, t_lo, t_fl)
        self.gaps = ca.vertcat(*gaps)
        self.s_next = s_next
        self.N_samples, self.f_samples = ca.vertcat(*N_samples), ca.vertcat(*f_samples)
        self.N_liftoff_side = N_lo
        self.clearance = ca.vertcat(*clear)
        self.heights = ca.vertcat(*heights)
        self.dt3, self.dx3 = dt3, dx3
        self.roll_nodes, self.hop_nodes = roll_nodes, hop_nodes
        self.M, self.B = self._sensitivities(node_maps, ca.vertcat(N_lo, land), s_next)

    def _sensitivities(self, node_maps, guards, s_next):
        """``dP/ds`` and ``dP/dp`` through the closed shooting system, event times included."""
        base = ca.vertcat(self.s, self.p, self.t_lo, self.t_fl)         # independent directions
        nb = base.numel()
        seeds = {"s": (self.s, ca.horzcat(ca.SX.eye(3), ca.SX(3, nb - 3))),
                 "p": (self.p, ca.horzcat(ca.SX(6, 3), ca.SX.eye(6), ca.SX(6, 2))),
                 "t": (ca.vertcat(self.t_lo, self.t_fl), ca.horzcat(ca.SX(2, 9), ca.SX.eye(2)))}
        D_nodes: list[tuple[ca.SX, ca.SX]] = []

        def total(expr):
            d = ca.SX(expr.numel(), nb)
            for sym, D in list(seeds.values()) + D_nodes:
                d = d + ca.mtimes(ca.jacobian(expr, sym), D)
            return d

        for node, expr in node_maps:
            D_nodes.append((node, total(expr)))
        Dg, Ds = total(guards), total(s_next)
        # guards stay zero: Dg[:, :9] + Dg[:, 9:] dtau = 0
        dtau = -ca.solve(Dg[:, 9:], Dg[:, :9])
        D = Ds[:, :9] + ca.mtimes(Ds[:, 9:], dtau)
        self.dtau = dtau
        return D[:, :3], D[:, 3:9]

    def function(self) -> ca.Function:
        """``(s, p, w) -> (gaps, s_next, M, B, dtau)`` as one CasADi function."""
        return ca.Function("cycle_shooting", [self.s, self.p, self.w],
                           [self.gaps, self.s_next, self.M, self.B, self.dtau],
                           ["s", "p", "w"], ["gaps", "s_next", "M", "B", "dtau"])

    def node_times(self, dt1: float, t_lo: float) -> tuple[list[float], list[float]]:
        """Times (from each phase's start) of the roll and hop nodes, for initial guesses."""
        g = self.grid
        return ([dt1 * (i + 1) / g.roll.nodes for i in range(g.roll.nodes)],
                [t_lo * (i + 1) / g.hop.nodes for i in range(g.hop.nodes)])


__all__ = ["Grid", "Transcription", "FLIGHT_SAMPLES"]
