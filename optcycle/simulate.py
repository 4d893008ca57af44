"""Event-located simulation of cycles: the independent check of every design.

The vector fields, guards and resets come from :class:`optcycle.cycle.Cycle` (the same CasADi
expressions the NLP uses); what is independent of the NLP is the integration (scipy's adaptive
DOP853 with dense output) and the event location (scipy's root finding of the guards on the
dense output, to about machine precision in time).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from .cycle import Cycle, FeedbackLaw, Plate, contact_plate, flight_plate

FLIGHT_MAX_S = 10.0
"""Longest flight searched for a landing, s."""


class PhaseError(RuntimeError):
    """A cycle that cannot go on (no lift-off, no landing, the plate cannot return in time)."""


@dataclass
class Trace:
    """Samples of one cycle in time (for plots): time from the cycle's start, s."""

    t: np.ndarray
    phase: np.ndarray          # 0 roll, 1 hop, 2 flight
    theta: np.ndarray
    dtheta: np.ndarray
    plate_x: np.ndarray        # plate displacement from the cycle's start, m
    plate_y: np.ndarray        # plate height above y1, m
    centre_x: np.ndarray       # disk centre, world, m
    centre_y: np.ndarray       # disk centre height above y1, m
    normal: np.ndarray         # N during contact, nan in flight, N
    friction: np.ndarray       # f during contact, nan in flight, N


@dataclass
class CycleRecord:
    """One simulated cycle: its start and end on the section, events and physics checks."""

    s0: np.ndarray
    plate: Plate
    s1: np.ndarray
    t_liftoff: float
    t_flight: float
    t_nmin: float                    # hop time where N falls to n_min (friction checked until then)
    dt3: float
    dx3: float
    min_normal_force: float          # N, over both contact phases
    max_friction_ratio: float        # |f|/N where N >= n_min
    roll_friction_ratio: float       # |f|/N over the roll (the mu the roll needs)
    slip_window_s: float             # time before lift-off with |f| > mu N
    min_clearance: float             # m, smallest gap between disk and plate in flight
    apex: float                      # m, highest point of the disk's lowest point above y1
    liftoff_gap_accel: float         # m/s^2, gap's second derivative just after lift-off
    violations: list[str] = field(default_factory=list)
    trace: Trace | None = None
    dense: tuple | None = field(default=None, repr=False)   # (roll, hop, flight) dense solutions

    def summary(self) -> dict:
        """Events and physics checks of the cycle (SI units), for JSON output."""
        keys = ("t_liftoff", "t_flight", "dt3", "t_nmin", "min_normal_force", "max_friction_ratio",
                "roll_friction_ratio", "slip_window_s", "min_clearance", "apex", "liftoff_gap_accel")
        return {**{k: float(getattr(self, k)) for k in keys}, "violations": list(self.violations)}


@dataclass
class Simulation:
    records: list[CycleRecord]
    stopped: str | None = None       # why the run ended early, if it did

    @property
    def states(self) -> np.ndarray:
        """Section states ``s_0 .. s_K`` (rad, rad/s, m)."""
        if not self.records:
            return np.zeros((0, 3))
        return np.array([self.records[0].s0] + [r.s1 for r in self.records])

    @property
    def plate_starts(self) -> np.ndarray:
        """Plate horizontal position at the start of each cycle relative to the first, m."""
        xs = [0.0]
        for r in self.records:
            xs.append(xs[-1] + r.plate.dx1 + r.plate.dx2 + r.dx3)
        return np.array(xs)


class Numeric:
    """Fast numerical evaluation of a ``casadi.Function`` with dense inputs (CasADi's buffer API:
    no per-call conversions, about 1 us a call instead of about 40 us)."""

    def __init__(self, fn) -> None:
        self.fn = fn
        self._args = [np.zeros(fn.nnz_in(i)) for i in range(fn.n_in())]
        self._res = [np.zeros(fn.nnz_out(i)) for i in range(fn.n_out())]
        self._buf, self._trigger = fn.buffer()
        for i, a in enumerate(self._args):
            self._buf.set_arg(i, memoryview(a))
        for i, r in enumerate(self._res):
            self._buf.set_res(i, memoryview(r))

    def __call__(self, *args) -> list[np.ndarray]:
        for a, v in zip(self._args, args):
            a[:] = v
        self._trigger()
        return [r.copy() for r in self._res]


class Simulator:
    """Simulates cycles of a :class:`Cycle` with scipy's event-locating integrator."""

    def __init__(self, cycle: Cycle, rtol: float | None = None, atol: float | None = None) -> None:
        self.cycle = cycle
        sim = cycle.problem.simulation
        self.rtol = rtol if rtol is not None else sim.rtol
        self.atol = atol if atol is not None else sim.atol
        self.mu = cycle.dyn.mu
        self._maps: dict[tuple[int, int], Callable] = {}
        self._ode, self._forces1 = Numeric(cycle.ode), Numeric(cycle.forces)
        self._flight, self._gap = Numeric(cycle.flight), Numeric(cycle.landing_gap)

    # --- helpers ---------------------------------------------------------------------------
    def _mapped(self, fn, n: int):
        key = (id(fn), n)
        if key not in self._maps:
            self._maps[key] = fn.map(n)
        return self._maps[key]

    def _forces(self, q: np.ndarray, t: np.ndarray, pl: list[float]) -> tuple[np.ndarray, np.ndarray]:
        n = t.size
        N, f = self._mapped(self.cycle.forces, n)(q, t[None, :], np.tile(np.reshape(pl, (3, 1)), (1, n)))
        return np.asarray(N).ravel(), np.asarray(f).ravel()

    def _contact(self, phase: str, q0: np.ndarray, p: Plate, t_end: float, event: bool):
        pl = [float(v) for v in Cycle.phase_plate_args(phase, p)]
        ode, forces = self._ode, self._forces1

        def rhs(t, q):
            return ode(q, t, pl)[0]

        events = None
        if event:
            def liftoff(t, q):
                return float(forces(q, t, pl)[0][0])
            liftoff.terminal, liftoff.direction = True, -1
            events = [liftoff]
        # steps no longer than 1/40 of the phase, so the guard's sign change cannot be stepped over
        # (a disk at rest upright has a zero vector field and the integrator would take one step)
        sol = solve_ivp(rhs, (0.0, t_end), q0, method="DOP853", rtol=self.rtol, atol=self.atol,
                        dense_output=True, events=events, max_step=t_end / 40 if event else np.inf)
        if not sol.success:
            raise PhaseError(f"{phase}: integration failed ({sol.message})")
        return sol, pl

    # --- one cycle --------------------------------------------------------------------------
    def cycle_map(self, s0, p: Plate, trace: bool = False, strict: bool = True) -> CycleRecord:
        """Simulate one cycle from the section state ``s0 = (theta, dtheta, X)`` with plate ``p``.

        With ``strict=False`` a landing outside the collision map's domain is reported as a
        violation instead of ending the cycle (for initial guesses only)."""
        cyc, dyn = self.cycle, self.cycle.dyn
        s0 = np.asarray(s0, float)
        viol: list[str] = []
        n_min = cyc.n_min

        # roll
        roll, pl_r = self._contact("roll", s0[:2], p, float(p.dt1), event=False)
        t_r = np.linspace(0.0, float(p.dt1), 241)
        q_r = roll.sol(t_r)
        N_r, f_r = self._forces(q_r, t_r, pl_r)
        q1 = roll.y[:, -1]

        # hop, until the normal force vanishes
        N_start = float(cyc.forces(q1, 0.0, Cycle.phase_plate_args("hop", p))[0])
        if N_start <= 0:
            raise PhaseError("hop: the normal force is not positive when the hop starts")
        hop, pl_h = self._contact("hop", q1, p, float(p.dt2), event=True)
        if hop.t_events[0].size == 0:
            raise PhaseError(f"hop: no lift-off within dt2 = {float(p.dt2):.4g} s (the plate never "
                             "decelerates faster than gravity)")
        t_lo = float(hop.t_events[0][0])
        q_lo = hop.y_events[0][0]
        t_h = np.linspace(0.0, t_lo, 241)
        q_h = hop.sol(t_h)
        N_h, f_h = self._forces(q_h, t_h, pl_h)

        # the friction cone is checked down to N = n_min: include that instant exactly
        t_n = self._hop_root(hop, pl_h, t_h, N_h - n_min)
        if t_n is None:
            raise PhaseError(f"hop: the normal force is below n_min = {n_min:.3g} N from the start")
        N_n, f_n = self._forces(hop.sol(np.array([t_n])), np.array([t_n]), pl_h)
        N_all = np.concatenate([N_r, N_h[:-1], N_n])
        f_all = np.concatenate([f_r, f_h[:-1], f_n])
        if N_all.min() < 0:
            viol.append(f"negative normal force in contact (min {N_all.min():.3g} N)")
        cone = N_all >= n_min * (1 - 1e-9)
        ratio = np.abs(f_all[cone]) / N_all[cone]
        max_ratio = float(ratio.max()) if ratio.size else 0.0
        roll_ratio = float(np.max(np.abs(f_r) / np.maximum(N_r, 1e-300)))
        if max_ratio > self.mu:
            viol.append(f"slip: |f|/N reaches {max_ratio:.3g} > mu = {self.mu:g} where N >= n_min")
        slip_window = self._slip_window(hop, pl_h, t_h, N_h, f_h, t_lo)

        # lift-off, flight until the disk's lowest point reaches y1
        y_lo = np.asarray(cyc.liftoff_state(s0, q_lo, t_lo, p)).ravel()
        fl, gap = self._flight, self._gap

        def landing(t, y):
            return float(gap(y)[0][0])
        landing.terminal, landing.direction = True, -1
        flight = solve_ivp(lambda t, y: fl(y)[0], (0.0, FLIGHT_MAX_S), y_lo,
                           method="DOP853", rtol=self.rtol, atol=self.atol, dense_output=True,
                           events=[landing])
        if flight.t_events[0].size == 0:
            raise PhaseError(f"flight: no landing within {FLIGHT_MAX_S} s")
        t_fl = float(flight.t_events[0][0])
        y_land = flight.y_events[0][0]
        dt3 = t_lo + t_fl - float(p.dt2)
        if dt3 <= 0:
            raise PhaseError(f"flight: the disk lands {-dt3:.3g} s before the hop ends (dt3 <= 0)")
        c_lo, cv_lo, ca_lo = (np.asarray(v).ravel() for v in cyc.centre_rates(y_lo))
        dx3 = float(cv_lo[0]) * dt3 + float(p.alpha)
        _, _, (_, ay_lo) = contact_plate("hop", t_lo, p)
        gap_acc = float(ca_lo[1] - ay_lo)
        if gap_acc < -1e-9 * dyn.g:
            viol.append(f"re-contact: the gap closes right after lift-off (gap'' = {gap_acc:.3g} m/s^2)")

        t_f = np.linspace(0.0, t_fl, 401)
        y_f = flight.sol(t_f)
        cy = np.asarray(self._mapped(cyc.centre_rates, t_f.size)(y_f)[0]).T
        plate_f = np.array(flight_plate(t_f, t_lo, dt3, dx3, p)).T
        clear = cy[:, 1] - dyn.r - (cyc.y1 + plate_f[:, 1])
        min_clear = float(clear[1:-1].min())
        if min_clear < -1e-9:
            viol.append(f"the disk hits the plate early in flight (gap {min_clear:.3g} m)")
        apex = float((cy[:, 1] - dyn.r - cyc.y1).max())
        if abs(y_land[0]) >= math.pi / 2 and not strict:
            viol.append(f"landing at theta = {math.degrees(y_land[0]):.1f} deg, outside the collision map's domain")
        elif abs(y_land[0]) >= math.pi / 2:
            raise PhaseError(f"collision: the disk lands at theta = {math.degrees(y_land[0]):.1f} deg; "
                             "the collision map needs |theta| < 90 deg")

        s1 = np.asarray(cyc.section_after(y_land)).ravel()
        rec = CycleRecord(s0=s0, plate=p, s1=s1, t_liftoff=t_lo, t_flight=t_fl, t_nmin=t_n, dt3=dt3, dx3=dx3,
                          min_normal_force=float(N_all.min()), max_friction_ratio=max_ratio,
                          roll_friction_ratio=roll_ratio, slip_window_s=slip_window,
                          min_clearance=min_clear, apex=apex, liftoff_gap_accel=gap_acc, violations=viol,
                          dense=(roll.sol, hop.sol, flight.sol))
        if trace:
            rec.trace = self._trace(s0, p, t_r, q_r, N_r, f_r, t_h, q_h, N_h, f_h, t_f, y_f, cy, plate_f)
        return rec

    def _hop_root(self, hop, pl, t_h, h: np.ndarray, margin=None) -> float | None:
        """Last time in the hop where the sampled function ``h`` (given also as ``margin(q, N, f)``)
        crosses from >= 0 to < 0, refined on the dense output; None if it never is >= 0."""
        ok = np.nonzero(h >= 0)[0]
        if ok.size == 0:
            return None
        i = int(ok[-1])
        if i + 1 >= t_h.size:
            return float(t_h[-1])
        margin = margin or (lambda N, f: N - self.cycle.n_min)

        def fn(t):
            N, f = self._forces1(hop.sol(t), t, pl)
            return margin(float(N[0]), float(f[0]))
        if fn(t_h[i + 1]) >= 0:
            return float(t_h[i + 1])
        return float(brentq(fn, t_h[i], t_h[i + 1], xtol=1e-15, rtol=4 * np.finfo(float).eps))

    def _slip_window(self, hop, pl, t_h, N_h, f_h, t_lo) -> float:
        """Length of the interval before lift-off where the friction cone does not hold, s."""
        h = self.mu * N_h - np.abs(f_h)
        h[-1] = -abs(f_h[-1])                          # N = 0 at lift-off exactly
        if h[-1] >= 0:
            return 0.0
        t_s = self._hop_root(hop, pl, t_h, h, margin=lambda N, f: self.mu * N - abs(f))
        return float(t_lo - t_s) if t_s is not None else t_lo

    def _trace(self, s0, p, t_r, q_r, N_r, f_r, t_h, q_h, N_h, f_h, t_f, y_f, cy, plate_f) -> Trace:
        dyn = self.cycle.dyn
        pr = np.array([[float(v) for v in contact_plate("roll", t, p)[0]] for t in t_r])
        ph = np.array([[float(v) for v in contact_plate("hop", t, p)[0]] for t in t_h])
        Xr = s0[2] + pr[:, 0] + dyn.r * (q_r[0] - s0[0])
        Xh = s0[2] + ph[:, 0] + dyn.r * (q_h[0] - s0[0])
        nan = np.full(t_f.size, np.nan)
        return Trace(
            t=np.concatenate([t_r, p.dt1 + t_h, p.dt1 + t_h[-1] + t_f]),
            phase=np.concatenate([np.zeros(t_r.size), np.ones(t_h.size), np.full(t_f.size, 2)]).astype(int),
            theta=np.concatenate([q_r[0], q_h[0], y_f[0]]),
            dtheta=np.concatenate([q_r[1], q_h[1], y_f[1]]),
            plate_x=np.concatenate([pr[:, 0], ph[:, 0], plate_f[:, 0]]),
            plate_y=np.concatenate([pr[:, 1], ph[:, 1], plate_f[:, 1]]),
            centre_x=np.concatenate([Xr, Xh, cy[:, 0]]),
            centre_y=np.concatenate([np.full(t_r.size, dyn.r), ph[:, 1] + dyn.r, cy[:, 1] - self.cycle.y1]),
            normal=np.concatenate([N_r, N_h, nan]),
            friction=np.concatenate([f_r, f_h, nan]),
        )

    # --- many cycles ------------------------------------------------------------------------
    def run(self, s0, p: Plate, cycles: int, feedback: FeedbackLaw | None = None,
            trace: bool = False, progress: Callable[[int], None] | None = None) -> Simulation:
        """Simulate ``cycles`` cycles from ``s0``; with ``feedback`` each cycle's plate is corrected.

        A cycle that cannot go on ends the run; the reason is in ``Simulation.stopped``.
        """
        records: list[CycleRecord] = []
        s = np.asarray(s0, float)
        for k in range(cycles):
            pk = feedback.plate(s) if feedback is not None else p
            try:
                rec = self.cycle_map(s, pk, trace=trace)
            except PhaseError as exc:
                return Simulation(records, stopped=f"cycle {k + 1}: {exc}")
            records.append(rec)
            s = rec.s1
            if progress is not None:
                progress(k + 1)
        return Simulation(records)
