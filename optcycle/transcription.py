"""Multiple shooting of one cycle, and its monodromy with event-time sensitivities.

The cycle map ``P(s; p)`` is written as a square system of shooting equations in the inner unknowns
``w`` (a :class:`~optcycle.layout.Layout`: the node states of each contact phase of
:data:`optcycle.phases.PHASES`, the event times, the lifted sensitivities):

- each contact phase: ``nodes`` intervals from its start to its end (the segment's end, or an event
  time that is an unknown with its guard as an equation), each ``steps`` steps of an explicit
  8th-order Runge-Kutta method (fixed steps; the simulator's adaptive integration is the independent
  check);
- the flight: one RK4 step of length ``t_flight`` (exact: the flight field is ballistic), ending on
  the landing guard; then the collision map gives ``s_next``.

``gaps(s, p, w) = 0`` closes the shooting gaps and the guards, ``sensitivities(s, p, w) = 0`` the lifted
sensitivities' equations (the discrete variational equation, node to node). The derivatives of ``s_next`` with
respect to ``s`` and the plate parameters *through* the closed shooting system, with the event times
moving with the state (the implicit-function form of the saltation terms), are built by the chain
rule from node to node: ``M = dP/ds`` (3 x 3) and ``B = dP/dp`` (3 x len(directions)).

:meth:`Transcription.function` exports everything as one ``casadi.Function`` of ``(s, p, w)``, which
the NLP calls with its own variables (once per scenario) and the analysis evaluates at the
simulator's orbit.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from . import rk8
from .cycle import Cycle
from .phases import CONTACT, EVENTS
from .layout import Layout
from .plates import LIFTOFF_SEGMENT, motion
from .problem import DiscretisationSpec, PhaseGrid

FLIGHT_SAMPLES = 8
"""Points in the plate's return where the NLP keeps the disk above the plate and below the apex."""
SAMPLE_STAGES = (6, 9, 10)
"""Stages (c = 0.25, 0.6, 0.857) whose values sample the contact forces inside each step."""
EVENT_LB = {"t_nmin": 1e-6, "t_liftoff": 1e-6, "t_flight": 1e-3}
"""Lower bounds of the event times, s."""
OUTPUTS = (("gaps", "sensitivities", "s_next", "M", "B", "dtau", "dt3", "dx3", "clearance", "heights", "gap_accel")
           + tuple(f"{k}_{ph.name}" for ph in CONTACT for k in ("N", "f")) + EVENTS)


def grids(d: DiscretisationSpec) -> dict[str, PhaseGrid]:
    """Shooting grid of each contact phase (its ``grid``, :data:`optcycle.phases.PHASES`): the problem's grid of each
    plate segment (``discretisation.roll``, ``.hop``); the tail (from ``N = n_min`` to lift-off, tens of
    microseconds) in one interval of half the lift-off segment's steps."""
    lift = getattr(d, LIFTOFF_SEGMENT)
    return {**dict(d), "tail": PhaseGrid(nodes=1, steps=max(2, lift.steps // 2))}


def _rk(ode, q, t0, h, steps: int, p):
    """``steps`` fixed steps of the explicit 8th-order Runge-Kutta method on ``ode(q, t, p)``.

    Returns the end state and samples ``(state, time)`` at the stages :data:`SAMPLE_STAGES` and every
    step's start (the stage values approximate the solution at the stage times; they serve the validity
    constraints, which the simulator then checks on the exact solution)."""
    A, b, c = rk8.A, rk8.B, rk8.C
    samples = []
    for i in range(steps):
        t = t0 + i * h
        ks = []
        for j in range(len(b)):
            qj = q
            for l, a in A[j].items():
                qj = qj + (h * a) * ks[l]
            ks.append(ode(qj, t + c[j] * h, p))
            if j in SAMPLE_STAGES:
                samples.append((qj, t + c[j] * h))
        samples.append((q, t))
        q = q + h * sum(b[j] * ks[j] for j in range(len(b)) if b[j] != 0.0)
    return q, samples


def _rk4_step(f, y, h):
    k1 = f(y)
    k2 = f(y + h / 2 * k1)
    k3 = f(y + h / 2 * k2)
    k4 = f(y + h * k3)
    return y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


class Transcription:
    """Symbolic shooting system of one cycle: unknowns, equations, outputs and sensitivities.

    Symbols: ``s`` (3), ``p`` (the plate family's parameters), ``w`` (:attr:`layout`: nodes, event
    times, lifted sensitivities). ``M = dP/ds`` and ``B = dP/dp`` for the plate parameters named in
    ``directions``."""

    def __init__(self, cycle: Cycle, grid: dict[str, PhaseGrid], directions: tuple[str, ...] = (),
                 sensitivities: bool = True) -> None:
        """``sensitivities=False``: the cycle alone (no monodromy; ``M``, ``B`` empty), for a copy whose
        stability is not designed (a one-cycle transient)."""
        self.cycle, self.grid, self.directions = cycle, grid, tuple(directions)
        fam = cycle.family
        s, pv = ca.SX.sym("s", 3), ca.SX.sym("p", len(fam.names))
        p = cycle.plate(pv)
        ev = {name: ca.SX.sym(name) for name in EVENTS}
        self.s, self.p = s, pv
        L = self.layout = Layout()

        # --- contact phases: shooting gaps, force samples, guards --------------------------------------
        gaps, guards, node_maps, out = [], [], [], {}
        q = s[:2]
        for ph in CONTACT:
            g = grid[ph.grid]
            t0 = ev[ph.start] if ph.start else 0.0
            t1 = cycle.duration(ph, p) if ph.end == "segment_end" else ev[ph.end]
            h_int = (t1 - t0) / g.nodes
            ode, forces = cycle.ode[ph.segment], cycle.forces[ph.segment]
            Ns, fs = [], []
            for i in range(g.nodes):
                node = L.add(f"{ph.name}.node{i + 1}", ca.SX.sym(f"{ph.name}{i + 1}", 2))
                q_end, samples = _rk(ode, q, t0 + i * h_int, h_int / g.steps, g.steps, pv)
                gaps.append(node - q_end)
                node_maps.append((node, q_end))
                for qs, ts in samples + ([(node, t1)] if i == g.nodes - 1 else []):
                    N, f = forces(qs, ts, pv)
                    Ns.append(N)
                    fs.append(f)
                q = node
            out[f"N_{ph.name}"], out[f"f_{ph.name}"] = ca.vertcat(*Ns), ca.vertcat(*fs)
            if ph.end != "segment_end":
                guards.append(cycle.guards[ph.end](q, t1, pv))
        for name in EVENTS:
            L.add(name, ev[name], lb=EVENT_LB[name], x0=0.0)
        t_lo, t_fl = ev["t_liftoff"], ev["t_flight"]

        # --- flight and collision ----------------------------------------------------------------------
        y_lo = cycle.liftoff_state(s, q, t_lo, p)
        y_land = _rk4_step(cycle.flight, y_lo, t_fl)
        guards.append(cycle.landing_gap(y_land))
        s_next = cycle.section_after(y_land)
        dt3, dx3 = cycle.flight_law(y_lo, t_lo, t_fl, p)
        clear, heights = [], []
        T_hop = p.segment(LIFTOFF_SEGMENT).T
        ret = cycle.return_motion(dt3, dx3, p)
        _, y_end = cycle.segment_start(LIFTOFF_SEGMENT, p)
        y_end = y_end + p.hop_rise
        for j in range(1, FLIGHT_SAMPLES + 1):
            sigma = dt3 * j / (FLIGHT_SAMPLES + 1)                # time into the plate's return
            yj = _rk4_step(cycle.flight, y_lo, T_hop - t_lo + sigma)
            cy = cycle.centre_rates(yj)[0][1] - cycle.dyn.r - cycle.y1
            (_, y_ret), _, _ = motion(ret, sigma)
            clear.append(cy - (y_end + y_ret))
            heights.append(cy)
        out.update(s_next=s_next, dt3=dt3, dx3=dx3, clearance=ca.vertcat(*clear), heights=ca.vertcat(*heights),
                   gap_accel=cycle.liftoff_gap_accel(y_lo, t_lo, p), **ev)

        # --- sensitivities -----------------------------------------------------------------------------
        if sensitivities:
            M, B, dtau, sens, sens_gaps, sens_rhs = self._sensitivities(node_maps, ca.vertcat(*guards), s_next, ev)
        else:
            M, B, dtau, sens, sens_gaps, sens_rhs = ca.SX(3, 3), ca.SX(3, len(directions)), ca.SX(3, 3), [], [], []
        for i, phi in enumerate(sens):
            L.add(f"sens{i + 1}", phi)
        out.update(gaps=ca.vertcat(*gaps, *guards), sensitivities=ca.vertcat(*sens_gaps), M=M, B=B, dtau=dtau)
        self.out = out
        self.w = L.x
        self.n_nodes = len(node_maps)
        self._sens_fn = ca.Function("sens_rhs", [s, pv, self.w], [ca.vertcat(*sens_rhs)])
        self._sens_slice = slice(L.slice("sens1").start, L.size) if sens else slice(L.size, L.size)

    def _sensitivities(self, node_maps, guards, s_next, ev):
        """``dP/ds`` and ``dP/dp`` through the closed shooting system, event times included.

        Directions: ``s`` (3), the plate parameters in :attr:`directions`, the event times. The
        sensitivities of the node states are lifted: each node has a 2 x k matrix of unknowns, one
        column per direction it depends on, tied to its predecessor's by the interval map's Jacobian
        (the discrete variational equation). Every equation stays local, so the NLP's Hessian stays
        sparse and cheap."""
        names = self.cycle.family.names
        dirs = ca.vertsplit(self.s) + [self.p[names.index(n)] for n in self.directions] + [ev[n] for n in EVENTS]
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
        k = nb - len(EVENTS)
        dtau = -ca.solve(Dg[:, k:], Dg[:, :k])          # the guards stay zero
        D = Ds[:, :k] + ca.mtimes(Ds[:, k:], dtau)
        return D[:, :3], D[:, 3:k], dtau, sens, sens_gaps, sens_rhs

    def function(self) -> ca.Function:
        """``(s, p, w) ->`` every output of :data:`OUTPUTS`, by name, as one CasADi function."""
        return ca.Function("cycle_shooting", [self.s, self.p, self.w], [self.out[k] for k in OUTPUTS],
                           ["s", "p", "w"], list(OUTPUTS))

    def node_times(self, rec) -> list[tuple[str, float]]:
        """(phase, time in its segment) of every node, in the order of ``w``, for a simulated cycle."""
        out = []
        for ph in CONTACT:
            g = self.grid[ph.grid]
            t0 = rec.events[ph.start] if ph.start else 0.0
            t1 = float(rec.plate.segment(ph.segment).T) if ph.end == "segment_end" else rec.events[ph.end]
            out += [(ph.name, t0 + (t1 - t0) * (i + 1) / g.nodes) for i in range(g.nodes)]
        return out

    def initial_w(self, rec) -> np.ndarray:
        """``w`` from a simulated cycle (a :class:`optcycle.simulator.CycleRecord` with dense output)."""
        L = self.layout
        values = {}
        counts: dict[str, int] = {}
        for phase, t in self.node_times(rec):
            counts[phase] = counts.get(phase, 0) + 1
            values[f"{phase}.node{counts[phase]}"] = rec.dense[phase](t)
        values.update({name: rec.events[name] for name in EVENTS})
        w = L.pack(values)
        return self.complete_sensitivities(np.asarray(rec.s0, float), rec.plate.vector(), w)

    def complete_sensitivities(self, s: np.ndarray, p: np.ndarray, w: np.ndarray) -> np.ndarray:
        """``w`` with its lifted sensitivities consistent with its nodes (exact after one sweep per node:
        each node's sensitivity depends only on its predecessors')."""
        w = np.array(w, float)
        for _ in range(self.n_nodes):
            w[self._sens_slice] = np.asarray(self._sens_fn(s, p, w)).ravel()
        return w


__all__ = ["FLIGHT_SAMPLES", "OUTPUTS", "Transcription", "grids"]
