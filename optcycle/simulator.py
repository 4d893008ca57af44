"""Event-located simulation of cycles: the independent check of every design.

The phases, vector fields, guards and resets come from :mod:`optcycle.cycle` (the same CasADi
expressions the NLP uses); what is independent of the NLP is the integration (adaptive DOP853 with
dense output: :mod:`optcycle.integrate`, whose steps run in compiled CasADi, or scipy's ``solve_ivp``,
see :data:`INTEGRATOR`) and the event location (root finding of the guards on the dense output).
Work is bounded whatever the numbers: plate parameters are checked against their physical domain
before a cycle, each phase has a cap on right-hand-side evaluations, and the flight a cap on its duration;
a cycle that cannot go on raises :class:`PhaseError` with a reason.
"""

from __future__ import annotations

import math
from typing import Any, Callable

import casadi as ca
import numpy as np

from . import plates
from .cycle import Cycle
from .phases import CONTACT, Contact
from .integrate import DOP853, WorkLimit
from .plates import Plate
from .simrecords import CycleRecord, PhaseError, Simulation, Trace

INTEGRATOR = "dop853"
"""The simulators' integration engine: ``"dop853"`` (:mod:`optcycle.integrate`: the same method, error control,
dense output and event location as scipy's, its integration about ten times faster) or ``"scipy"``
(``solve_ivp``, the reference the tests compare with). A simulator reads it when built; its ``integrator``
attribute overrides it."""
FLIGHT_MAX_S = 10.0
"""Longest flight searched for a landing, s."""
MAX_RHS = 200_000
"""Right-hand-side evaluations allowed per phase (about a second): beyond, the cycle stops."""
SAMPLES = 241
"""Force samples per contact phase (the friction cone's worst point is then refined)."""
EVENT_STEPS = 40
"""An event phase takes steps of at most 1/40 of its segment, so a guard crossing cannot be stepped over
(a disk at rest upright has a zero vector field, and the integrator would take one step)."""
NO_EVENT = {
    "t_nmin": "no lift-off: the normal force never falls to n_min = {n_min:.3g} N within the hop (the plate never "
              "decelerates faster than gravity)",
    "t_liftoff": "no lift-off within the hop (the normal force stays positive)",
}
CROSSED_AT_START = {
    "t_nmin": "the normal force is below n_min = {n_min:.3g} N when the hop starts",
    "t_liftoff": "the normal force is not positive when the hop's tail starts",
}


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


class _Budget:
    """Counts right-hand-side evaluations of one phase and stops a runaway integration."""

    def __init__(self, what: str) -> None:
        self.what, self.n = what, 0

    def tick(self) -> None:
        self.n += 1
        if self.n > MAX_RHS:
            raise PhaseError(f"{self.what}: more than {MAX_RHS} right-hand-side evaluations (the integration does "
                             "not advance: absurd plate parameters or a diverging state)")


class Simulator:
    """Simulates cycles of a :class:`Cycle` with an event-locating DOP853 (:data:`INTEGRATOR`)."""

    def __init__(self, cycle: Cycle, rtol: float | None = None, atol: float | None = None,
                 samples: int = SAMPLES) -> None:
        self.cycle = cycle
        self.samples = samples
        sim = cycle.problem.simulation
        self.rtol = rtol if rtol is not None else sim.rtol
        self.atol = atol if atol is not None else sim.atol
        self.mu = cycle.dyn.mu
        self._ode = {k: Numeric(f) for k, f in cycle.ode.items()}
        self._forces1 = {k: Numeric(f) for k, f in cycle.forces.items()}
        self._guards = {k: Numeric(f) for k, f in cycle.guards.items()}
        self._flight, self._gap = Numeric(cycle.flight), Numeric(cycle.landing_gap)
        self._maps: dict[tuple[int, int], Any] = {}
        self.integrator = INTEGRATOR
        self._compiled: dict[tuple[str, str | None], DOP853] = {}

    # --- helpers ---------------------------------------------------------------------------
    def _mapped(self, fn, n: int) -> "Numeric":
        """``fn`` evaluated at ``n`` points in one call (mapped, expanded to one SX function, buffered)."""
        key = (id(fn), n)
        if key not in self._maps:
            self._maps[key] = Numeric(fn.map(n).expand())
        return self._maps[key]

    def forces(self, seg: str, q: np.ndarray, t: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Normal and friction force at states ``q`` (2 x n) and times ``t`` of a segment."""
        n = t.size
        N, f = self._mapped(self.cycle.forces[seg], n)(np.asarray(q, float).ravel(order="F"), t,
                                                       np.tile(p, n))
        return N, f

    def _fields(self, rhs: str, guard: str | None) -> tuple[ca.Function, ca.Function | None]:
        """Vector field ``rhs`` (a segment or ``"flight"``) and guard (a contact guard, ``"landing"`` or
        ``None``) as functions of ``(t, y, p)``, the form the integrators take."""
        cyc, t = self.cycle, ca.SX.sym("t")
        if rhs == "flight":
            y, p = ca.SX.sym("y", cyc.flight.nnz_in(0)), ca.SX.sym("p", 0)
            f = ca.Function("f_flight", [t, y, p], [cyc.flight(y)])
            g = ca.Function("g_landing", [t, y, p], [cyc.landing_gap(y)]) if guard else None
            return f, g
        ode = cyc.ode[rhs]
        y, p = ca.SX.sym("q", ode.nnz_in(0)), ca.SX.sym("p", ode.nnz_in(2))
        f = ca.Function(f"f_{rhs}", [t, y, p], [ode(y, t, p)])
        g = ca.Function(f"g_{guard}", [t, y, p], [cyc.guards[guard](y, t, p)]) if guard else None
        return f, g

    def _solve(self, rhs: str, guard: str | None, t0: float, t1: float, y0, pv, what: str, max_step=np.inf):
        """Integrate ``rhs`` from ``t0`` to ``t1`` or to the guard's first downward crossing (terminal)."""
        if self.integrator == "scipy":
            return self._solve_scipy(rhs, guard, t0, t1, y0, pv, what, max_step)
        key = (rhs, guard)
        if key not in self._compiled:
            self._compiled[key] = DOP853(*self._fields(rhs, guard))
        try:
            sol = self._compiled[key].solve(t0, t1, y0, pv, rtol=self.rtol, atol=self.atol, max_step=max_step,
                                            max_rhs=MAX_RHS)
        except WorkLimit:
            raise PhaseError(f"{what}: more than {MAX_RHS} right-hand-side evaluations (the integration does "
                             "not advance: absurd plate parameters or a diverging state)") from None
        if not sol.success:
            raise PhaseError(f"{what}: integration failed ({sol.message})")
        return sol

    def _solve_scipy(self, rhs: str, guard: str | None, t0: float, t1: float, y0, pv, what: str, max_step=np.inf):
        from scipy.integrate import solve_ivp

        budget = _Budget(what)
        if rhs == "flight":
            fl = self._flight

            def counted(t, y):
                budget.tick()
                return fl(y)[0]
        else:
            ode = self._ode[rhs]

            def counted(t, y):
                budget.tick()
                return ode(y, t, pv)[0]
        events = None
        if guard is not None:
            g = self._guards.get(guard)

            def event(t, y):
                return float(self._gap(y)[0][0]) if g is None else float(g(y, t, pv)[0][0])
            event.terminal, event.direction = True, -1
            events = [event]
        sol = solve_ivp(counted, (t0, t1), y0, method="DOP853", rtol=self.rtol, atol=self.atol, dense_output=True,
                        events=events, max_step=max_step)
        if not sol.success:
            raise PhaseError(f"{what}: integration failed ({sol.message})")
        return sol

    def _contact(self, ph: Contact, q0: np.ndarray, t0: float, T: float, pv: np.ndarray):
        """Integrate a contact phase from ``t0``; returns (solution, end time, end state)."""
        if ph.end == "segment_end":
            sol = self._solve(ph.segment, None, t0, T, q0, pv, ph.name)
            return sol, T, sol.y[:, -1]
        guard = self._guards[ph.end]
        fmt = {"n_min": self.cycle.n_min}
        if float(guard(q0, t0, pv)[0][0]) < 0:
            raise PhaseError(f"{ph.name}: " + CROSSED_AT_START[ph.end].format(**fmt))
        sol = self._solve(ph.segment, ph.end, t0, T, q0, pv, ph.name, max_step=T / EVENT_STEPS)
        if sol.t_events[0].size == 0:
            raise PhaseError(f"{ph.name}: " + NO_EVENT[ph.end].format(**fmt))
        return sol, float(sol.t_events[0][0]), sol.y_events[0][0]

    # --- one cycle --------------------------------------------------------------------------
    def cycle_map(self, s0, p: Plate | Any, trace: bool = False, strict: bool = True,
                  stage: float | None = None) -> CycleRecord:
        """Simulate one cycle from the section state ``s0 = (theta, dtheta, X)`` with plate ``p``.

        ``stage`` (the stage's position relative to where it started, m) makes the plate's return after the
        hop bring the stage back there (re-centring; alpha then follows); ``None`` keeps the flight law's
        ``dx3 = vx dt3 + alpha``. With ``strict=False`` a landing outside the collision map's domain is
        reported as a violated check instead of ending the cycle (for initial guesses only)."""
        cyc, dyn = self.cycle, self.cycle.dyn
        p = cyc.plate(p)
        problems = p.family.domain_errors(p)
        if problems:
            raise PhaseError("plate parameters outside their domain: " + "; ".join(problems))
        pv = p.vector()
        s0 = np.asarray(s0, float)
        if not np.all(np.isfinite(s0)):
            raise PhaseError(f"the section state {s0.tolist()} is not finite")
        q, events, dense, samples = s0[:2], {}, {}, {}
        for ph in CONTACT:
            t0 = events.get(ph.start, 0.0)
            T = float(cyc.duration(ph, p))
            sol, t_end, q = self._contact(ph, q, t0, T, pv)
            if ph.end != "segment_end":
                events[ph.end] = t_end
            dense[ph.name] = sol.sol
            ts = np.linspace(t0, t_end, self.samples)
            qs = sol.sol(ts)
            samples[ph.name] = (ts, qs, *self.forces(ph.segment, qs, ts, pv))
        t_lo = events["t_liftoff"]
        q_lo = q

        # lift-off, flight until the disk's lowest point reaches y1
        y_lo = np.asarray(cyc.liftoff_state(s0, q_lo, t_lo, p)).ravel()
        flight = self._solve("flight", "landing", 0.0, FLIGHT_MAX_S, y_lo, np.zeros(0), "flight")
        if flight.t_events[0].size == 0:
            raise PhaseError(f"flight: no landing within {FLIGHT_MAX_S} s")
        t_fl = float(flight.t_events[0][0])
        events["t_flight"] = t_fl
        dense["flight"] = flight.sol
        y_land = flight.y_events[0][0]
        dt3, dx3 = (float(v) for v in cyc.flight_law(y_lo, t_lo, t_fl, p))
        if stage is not None:
            dx3 = -(stage + float(p.travel()))
        if dt3 <= 0:
            raise PhaseError(f"flight: the disk lands {-dt3:.3g} s before the hop ends (dt3 <= 0)")
        if abs(y_land[0]) >= math.pi / 2 and strict:
            raise PhaseError(f"collision: the disk lands at theta = {math.degrees(y_land[0]):.1f} deg; "
                             "the collision map needs |theta| < 90 deg")

        t_f = np.linspace(0.0, t_fl, 401)
        y_f = flight.sol(t_f)
        cy = self._mapped(cyc.centre_rates, t_f.size)(np.asarray(y_f, float).ravel(order="F"))[0].reshape(-1, 2)
        plate_f = np.array(cyc.plate_in_flight(t_f, t_lo, dt3, dx3, p)).T
        quantities = self._contact_quantities(samples, dense, p, t_lo)
        quantities.update(
            min_clearance=float((cy[:, 1] - dyn.r - (cyc.y1 + plate_f[:, 1]))[1:-1].min()),
            apex=float((cy[:, 1] - dyn.r - cyc.y1).max()),
            liftoff_gap_accel=float(cyc.liftoff_gap_accel(y_lo, t_lo, p)),
            landing_deg=abs(math.degrees(float(y_land[0]))),
        )
        segs = {**{name: p.segment(name) for name in plates.SEGMENTS}, "return": cyc.return_motion(dt3, dx3, p)}
        for name, seg in segs.items():
            quantities.update({f"{name}_{k}": v for k, v in plates.peaks(seg).items()})
        s1 = np.asarray(cyc.section_after(y_land)).ravel()
        rec = CycleRecord(s0=s0, plate=p, s1=s1, events=events, dt3=dt3, dx3=dx3, quantities=quantities,
                          problem=cyc.problem, dense=dense, stage=0.0 if stage is None else float(stage))
        if trace:
            rec.trace = self._trace(s0, p, samples, t_f, y_f, cy, plate_f)
        return rec

    def _contact_quantities(self, samples, dense, p: Plate, t_lo: float) -> dict[str, float]:
        """Normal force, friction ratio where the cone is checked, and the slip window before lift-off."""
        n_min = self.cycle.n_min
        # the phase that ends at lift-off has N > 0 by its guard, and N = 0 at its end by definition
        N_all = np.concatenate([samples[ph.name][2] for ph in CONTACT if ph.end != "t_liftoff"])
        ratios = {}
        for ph in CONTACT:
            if ph.friction:
                _, _, N, f = samples[ph.name]
                ok = N >= n_min * (1 - 1e-9)
                ratios[ph.name] = float(np.max(np.abs(f[ok]) / N[ok])) if ok.any() else 0.0
        _, _, N_r, f_r = samples["roll"]
        return {"min_normal_force": float(N_all.min()),
                "max_friction_ratio": max(ratios.values(), default=0.0),
                "hop_friction_ratio": ratios.get("hop", 0.0),
                "roll_friction_ratio": float(np.max(np.abs(f_r) / np.maximum(N_r, 1e-300))),
                "slip_window_s": self._slip_window(samples, dense, p, t_lo)}

    def _slip_window(self, samples, dense, p: Plate, t_lo: float) -> float:
        """Length of the interval before lift-off where ``|f| > mu N`` (the hop and its tail), s."""
        from scipy.optimize import brentq

        mu, pv = self.mu, p.vector()
        hop = [ph for ph in CONTACT if ph.segment == plates.LIFTOFF_SEGMENT]
        t = np.concatenate([samples[ph.name][0] for ph in hop])
        h = np.concatenate([mu * samples[ph.name][2] - np.abs(samples[ph.name][3]) for ph in hop])
        h[-1] = -1.0                                     # at lift-off N = 0 while f is finite
        ok = np.nonzero(h >= 0)[0]
        if ok.size == 0:
            return t_lo
        i = int(ok[-1])
        where = {ph.name: (samples[ph.name][0][0], samples[ph.name][0][-1]) for ph in hop}
        forces = self._forces1[plates.LIFTOFF_SEGMENT]

        def margin(tt: float) -> float:
            name = next(n for n, (a, b) in where.items() if a <= tt <= b)
            N, f = forces(dense[name](tt), tt, pv)
            return mu * float(N[0]) - abs(float(f[0]))
        a, b = float(t[i]), float(t[i + 1])
        if a == b or margin(b) >= 0:
            return float(t_lo - b)
        return float(t_lo - brentq(margin, a, b, xtol=1e-15, rtol=4 * np.finfo(float).eps))

    def _trace(self, s0, p: Plate, samples, t_f, y_f, cy, plate_f) -> Trace:
        cyc, r = self.cycle, self.cycle.dyn.r
        parts = []
        t_start, t = {}, 0.0
        for name in plates.SEGMENTS:                     # each segment's start in the cycle
            t_start[name] = t
            t += float(p.segment(name).T)
        for i, ph in enumerate(CONTACT):
            ts, qs, N, f = samples[ph.name]
            (px, py), _, _ = cyc.plate_state(ph.segment, ts, p)
            px, py = np.broadcast_to(px, ts.shape), np.broadcast_to(py, ts.shape)
            parts.append((t_start[ph.segment] + ts, np.full(ts.size, i), qs[0], qs[1], px, py,
                          s0[2] + px + r * (qs[0] - s0[0]), py + r, N, f))
        nan = np.full(t_f.size, np.nan)
        t_lo_abs = float(parts[-1][0][-1])
        parts.append((t_lo_abs + t_f, np.full(t_f.size, len(CONTACT)), y_f[0], y_f[1], plate_f[:, 0], plate_f[:, 1],
                      cy[:, 0], cy[:, 1] - cyc.y1, nan, nan))
        cols = [np.concatenate(c) for c in zip(*parts)]
        cols[1] = cols[1].astype(int)
        return Trace(*cols)

    # --- many cycles ------------------------------------------------------------------------
    def run(self, s0, p: Plate, cycles: int, feedback: Any = None, trace: bool = False,
            progress: Callable[[int], None] | None = None, measure: Callable[[int, np.ndarray], np.ndarray] | None = None,
            execute: Callable[[int, Plate], Plate] | None = None, recentre: bool | None = None) -> Simulation:
        """Simulate ``cycles`` cycles from ``s0``.

        ``feedback`` (a :class:`~optcycle.feedback.FeedbackLaw`) corrects each cycle's plate from the
        state ``measure(k, s)`` returns (default: the state itself); ``execute(k, plate)`` gives the
        plate the stage actually runs (default: the commanded one); ``recentre`` (default: the problem's
        ``stage.recentre``) makes each return bring the stage back. A cycle that cannot go on ends the run;
        the reason is in ``Simulation.stopped``."""
        records: list[CycleRecord] = []
        measured: list[np.ndarray] = []
        s = np.asarray(s0, float)
        ctl = feedback.controller() if feedback is not None else None
        recentre = self.cycle.problem.stage.recentre if recentre is None else recentre
        stage = 0.0
        for k in range(cycles):
            m = measure(k, s) if measure is not None else s
            measured.append(m)
            try:
                pk = ctl.plate(m) if ctl is not None else p
                rec = self.cycle_map(s, execute(k, pk) if execute is not None else pk, trace=trace,
                                     stage=stage if recentre else None)
            except PhaseError as exc:
                return Simulation(records, stopped=f"cycle {k + 1}: {exc}", measured=measured)
            rec.stage = stage
            stage += rec.travel
            records.append(rec)
            s = rec.s1
            if progress is not None:
                progress(k + 1)
        return Simulation(records, measured=measured)


__all__ = ["CycleRecord", "FLIGHT_MAX_S", "INTEGRATOR", "MAX_RHS", "Numeric", "PhaseError", "Simulation", "Simulator",
           "Trace"]
