"""The simulations behind the figures, run once, in one place: a result in, :class:`~.panels.Panels` out.

Every cycle goes through :class:`Once`, the event-located simulator with each distinct cycle
simulated once: a cycle is a pure function of its start and its plate parameters, so a second
request for the same ``(s0, plate)``, bit for bit, is served from the first simulation. The sample
grids are chosen so that the figures share cycles exactly: the Poincare map's centre sample is the
designed orbit, and its samples at theta* +- 1, 2 deg and X* +- 2, 4 mm are the first cycles of the
phase portraits' starts.

Only what the requested figures show is simulated (``only``): the perturbed run is as long as the
longest figure that uses it needs.
"""

from __future__ import annotations

import math
from typing import Iterable

import numpy as np

from ..analysis import AnalysisError, fd_jacobian, find_fixed_point, multipliers as eigs
from ..cycle import Cycle
from ..plates import LIFTOFF_SEGMENT, LIMITED, SEGMENTS
from ..problem import Problem
from ..result import Result
from ..simulator import CycleRecord, PhaseError, Simulation, Simulator
from .names import NAMES
from .panels import HandTuned, MapSlice, Orbit, Panels, Portrait, PortraitStart, Run, Track

SNAPSHOTS = 6
"""Section states shown by the snapshots figure (s_0 .. s_5)."""
PLATE_CYCLES = 8
"""Cycles of the plate-trajectory figure."""
ANIMATION_CYCLES = 3
"""Cycles of the animation."""
PORTRAIT_CYCLES = 4
"""Cycles per start of the phase portraits."""
OFFSETS_THETA_DEG = (-2.0, -1.0, 1.0, 2.0)
OFFSETS_X_MM = (-4.0, -2.0, 2.0, 4.0)
POINCARE_THETA_DEG = (-3.0, -2.0, -1.0, 0.0, 1.0, 2.0, 3.0)
POINCARE_X_MM = (-5.0, -4.0, -2.0, 0.0, 2.0, 4.0, 5.0)
"""Offsets of the Poincare samples, deg and mm: they contain the portraits' starts and 0 (the orbit). The map
is smooth: drawn through these points it is within 0.33 px of a 0.25 deg / 0.5 mm grid for every shipped
result (it was sampled on 21 points)."""
ZOOM_SAMPLES = 300
"""Instants of the lift-off zoom of the cycle figure (log-spaced in the time left before lift-off)."""

_USES_WHOLE_RUN = {"convergence", "plate", "poincare"}   # their notes and pairs use every cycle of the runs


class Once(Simulator):
    """The simulator with each distinct cycle simulated once (always traced); counts what it reuses."""

    def __init__(self, cycle: Cycle) -> None:
        super().__init__(cycle)
        self._done: dict[tuple, CycleRecord | PhaseError] = {}
        self.simulated = 0
        self.reused = 0

    def cycle_map(self, s0, p, trace: bool = False, strict: bool = True, stage: float | None = None) -> CycleRecord:
        plate = self.cycle.plate(p)
        key = (np.asarray(s0, float).tobytes(), plate.family.name, plate.vector().tobytes(), strict, stage)
        done = self._done.get(key)
        if done is None:
            self.simulated += 1
            try:
                done = super().cycle_map(s0, plate, trace=True, strict=strict, stage=stage)
            except PhaseError as exc:
                done = exc
            self._done[key] = done
        else:
            self.reused += 1
        if isinstance(done, PhaseError):
            raise PhaseError(str(done))
        return done


def _run(run: Simulation, problem: Problem) -> Run:
    return Run(states=run.states, plate_x0=problem.plate.X0 + run.plate_starts, stopped=run.stopped)


def _track(run: Simulation, problem: Problem, cycles: int) -> Track:
    """Traced cycles of a run joined in world time and coordinates."""
    recs = [r for r in run.records[:cycles] if r.trace is not None]
    x0, y1 = problem.plate.X0, problem.plate.y1
    plate_starts = run.plate_starts
    parts, spans, t0 = [], [], 0.0
    starts = [0.0]
    for k, rec in enumerate(recs):
        tr = rec.trace
        parts.append((t0 + tr.t, np.full(tr.t.size, k), tr.phase, tr.theta, tr.dtheta,
                      x0 + plate_starts[k] + tr.plate_x, y1 + tr.plate_y, run.origin + tr.centre_x, y1 + tr.centre_y))
        t_roll = float(rec.plate.segment(SEGMENTS[0]).T)
        spans.append((t0, t0 + t_roll, t0 + t_roll + rec.t_liftoff, t0 + float(tr.t[-1])))
        t0 += float(tr.t[-1])
        starts.append(t0)
    if not parts:
        empty = np.zeros(0)
        return Track(*(empty,) * 9, spans=np.zeros((0, 4)), starts=np.array(starts))
    cols = [np.concatenate(c) for c in zip(*parts)]
    return Track(*cols, spans=np.array(spans), starts=np.array(starts))


class _Sims:
    """The simulator, plate and law of a result, in section coordinates relative to the target."""

    def __init__(self, result: Result) -> None:
        self.problem = result.problem
        self.sim = Once(Cycle(self.problem, result.model))
        self.law, self.plate = result.feedback_law(), result.plate_params()
        self.rel = result.s_star_rel()
        self.origin = result.origin
        self.stage = 0.0 if self.problem.stage.recentre else None   # a single cycle as a run's first one

    def run(self, s0_rel, cycles: int) -> Simulation:
        run = self.sim.run(np.asarray(s0_rel, float), self.plate, cycles, feedback=self.law, trace=True)
        run.origin = self.origin
        return run

    def step(self, s_rel) -> CycleRecord:
        """One cycle of the (closed-loop) map."""
        return self.sim.cycle_map(s_rel, self.law.plate(s_rel) if self.law is not None else self.plate, trace=True,
                                  stage=self.stage)


def _orbit(sims: _Sims) -> Orbit | None:
    try:
        rec = sims.sim.cycle_map(sims.rel, sims.plate, trace=True, stage=sims.stage)
    except PhaseError:
        return None                                 # the designed cycle cannot be simulated: nothing to show
    tr, p = rec.trace, rec.plate
    left = np.logspace(-9, math.log10(rec.t_liftoff), ZOOM_SAMPLES)
    t = rec.t_liftoff - left
    N, f = sims.sim.forces(LIFTOFF_SEGMENT, rec.contact_state(LIFTOFF_SEGMENT, t), t, p.vector())
    return Orbit(t=tr.t, contact=tr.contact, theta=tr.theta, plate_x=tr.plate_x, plate_y=tr.plate_y,
                 normal=tr.normal, friction=tr.friction, t_roll=float(p.segment(SEGMENTS[0]).T),
                 t_hop=float(p.segment(LIFTOFF_SEGMENT).T), t_nmin=rec.t_nmin, t_liftoff=rec.t_liftoff, t_flight=rec.t_flight,
                 dt3=rec.dt3, min_normal_force=rec.min_normal_force, max_friction_ratio=rec.max_friction_ratio,
                 slip_window_s=rec.slip_window_s, zoom_left=left, zoom_normal=N, zoom_friction=f)


def _poincare(sims: _Sims) -> list[MapSlice]:
    out = []
    for index, offsets in ((0, [math.radians(d) for d in POINCARE_THETA_DEG]),
                           (2, [1e-3 * d for d in POINCARE_X_MM])):
        o = sims.origin if index == 2 else 0.0
        values, nxt = [], []
        for off in offsets:
            s = sims.rel.copy()
            s[index] += off
            values.append(s[index] + o)
            try:
                nxt.append(sims.step(s).s1[index] + o)
            except PhaseError:
                nxt.append(np.nan)
        out.append(MapSlice(index=index, values=np.array(values), next=np.array(nxt), centre=sims.rel[index] + o,
                            span=max(abs(v) for v in offsets)))
    return out


def _xdot(tr) -> np.ndarray:
    """Horizontal speed of the disk's centre (the contact point in contact), per phase, m/s."""
    v = np.empty_like(tr.t)
    for ph in np.unique(tr.phase):
        m = tr.phase == ph
        if m.sum() > 1:
            v[m] = np.gradient(tr.centre_x[m], tr.t[m])
    return v


def _portraits(sims: _Sims, cycles: int) -> tuple[Portrait, Portrait]:
    o, r = sims.origin, sims.problem.object.r

    def theta_plane(tr, s):
        return (np.column_stack([np.degrees(tr.theta), np.degrees(tr.dtheta)]) if tr is not None
                else np.degrees([s[0], s[1]]))

    def x_plane(tr, s):                             # after a landing the plate is at rest: dX/dt = r dtheta
        return (np.column_stack([1e3 * (o + tr.centre_x), _xdot(tr)]) if tr is not None
                else np.array([1e3 * (s[2] + o), r * s[1]]))

    out = []
    for index, offsets, plane in ((0, OFFSETS_THETA_DEG, theta_plane), (2, OFFSETS_X_MM, x_plane)):
        starts = []
        for off in offsets:
            s0 = sims.rel.copy()
            s0[index] += math.radians(off) if index == 0 else 1e-3 * off
            run = sims.run(s0, cycles)
            recs = run.records
            xy = [plane(rec.trace, None) for rec in recs]
            points = np.array([plane(None, rec.s0) for rec in recs[:1]] + [plane(None, rec.s1) for rec in recs])
            starts.append(PortraitStart(
                offset=off, xy=np.concatenate(xy) if xy else np.zeros((0, 2)),
                cycle=np.concatenate([np.full(len(a), j) for j, a in enumerate(xy)]) if xy else np.zeros(0, int),
                points=points.reshape(-1, 2), stopped=run.stopped is not None))
        out.append(Portrait(starts=starts, fixed=plane(None, sims.rel)))
    return out[0], out[1]


def _hand_tuned(sims: _Sims) -> HandTuned:
    """Open-loop fixed point and FD multipliers of the problem's own (hand-tuned) plate.

    Newton starts from the design's s* (close: the design starts from this very fixed point), then from
    the target inclination at rest; tolerance 1e-10 in the unknowns (the residual must still be below
    1e-8), which is far below the three digits the figure prints."""
    pb = sims.problem
    own = sims.sim.cycle.plate(pb.plate.values())
    error = "no fixed point"
    for guess in (sims.rel, (pb.target.theta, 0.0, 0.0)):
        try:
            fp = find_fixed_point(sims.sim, own, np.asarray(guess, float), tol=1e-10)
            return HandTuned(theta_star=float(fp.s[0]), z=eigs(fd_jacobian(sims.sim, fp.s, own)))
        except (AnalysisError, PhaseError) as exc:
            error = str(exc)
    return HandTuned(error=error)


def _base(problem: Problem, model: str, loop: str, neutral: bool, cycles: int) -> Panels:
    ob, pl = problem.object, problem.plate
    return Panels(name=problem.name, model=model, loop=loop, neutral=neutral, y1=pl.y1, X0=pl.X0, r=ob.r, rc=ob.rc,
                  mu=ob.mu, m=ob.m, g=ob.g, n_min=problem.limits.n_min,
                  scales=np.array(problem.design.scales.vector(), float), cycles=cycles,
                  initial_theta_deg=problem.initial.theta_deg, initial_X=problem.initial.X)


def loop_name(result: Result | None) -> str:
    if result is None:
        return "open loop, problem's plate"
    law = result.feedback_law()
    if law is None:
        return "open loop"
    integral = " with integral action" if law.integral is not None else ""
    return "event feedback on " + ", ".join(law.parameters) + integral


def compute(result: Result, cycles: int | None = None, only: Iterable[str] | None = None) -> Panels:
    """Every simulation the figures of ``result`` need (all figures, or those in ``only``), once.

    ``cycles`` is the length of the shared runs (default: the problem's ``simulation.cycles``)."""
    wanted = set(NAMES if only is None else only)
    problem = result.problem
    n = int(cycles or problem.simulation.cycles)
    sims = _Sims(result)
    pan = _base(problem, result.model, loop_name(result), sims.law is None, n)
    pan.s_star = result.s_star()
    pan.perturbation = np.array(result.verification.perturbation or [0.0, 0.0, 0.0], float)
    pan.rho, pan.fixed_point_residual = result.spectral_radius, result.verification.fixed_point_residual
    pan.monodromy = np.asarray(result.monodromy, float)
    short = {"plate ": "", "peak acceleration": "accel", "peak speed": "speed", "peak jerk": "jerk"}
    pan.limits = [f"{_replace(c.what, short)} {c.value:.3g} / {c.limit:.3g} {c.unit}" + (" ACTIVE" if c.binding else "")
                  for c in result.verification.checks if c.key in {f"limits.{q}" for q in LIMITED}]
    pan.binding = list(dict.fromkeys(f"{b.what.split(',')[0].split(' (')[0]} [{b.key}]" for b in result.active if b.key))
    if not result.joint_design:                    # the joint NLP's cones hold mu - 3 sd of each copy instead
        pan.mu_design = problem.object.mu * (1 - problem.design.friction_margin)
    pan.z_nlp = result.multiplier_array()
    pan.z_fd = np.array([z.value() for z in result.verification.fd_multipliers], complex)
    pan.bound = result.bound.get("abs_cos_theta", result.bound.get("sqrt_abs_det")) if sims.law is None else None
    pan.target_theta_deg = problem.target.theta_deg

    length = n if wanted & _USES_WHOLE_RUN else 0
    if "snapshots" in wanted:
        length = max(length, min(n, SNAPSHOTS - 1))
    if "animation" in wanted:
        length = max(length, min(n, ANIMATION_CYCLES))
    if "cycle" in wanted or "poincare" in wanted:
        pan.orbit = _orbit(sims)
    if "poincare" in wanted:
        pan.poincare = _poincare(sims)
    if "phase_portrait" in wanted:
        pan.portrait_cycles = min(PORTRAIT_CYCLES, n)
        pan.portrait_theta, pan.portrait_x = _portraits(sims, pan.portrait_cycles)
    if length:
        run = sims.run(sims.rel + pan.perturbation, length)
        pan.perturbed = _run(run, problem)
        traced = max(PLATE_CYCLES if "plate" in wanted else 0, ANIMATION_CYCLES if "animation" in wanted else 0)
        if traced:
            pan.track = _track(run, problem, traced)
    if "convergence" in wanted:
        pan.initial = _run(sims.run(np.array(problem.initial.vector()) - np.array([0.0, 0.0, sims.origin]), n),
                           problem)
    if "multipliers" in wanted:
        pan.hand = _hand_tuned(sims)
    pan.figures = [f for f in NAMES if f in wanted]
    pan.simulated, pan.reused = sims.sim.simulated, sims.sim.reused
    return pan


def for_simulation(problem: Problem, simulation: Simulation) -> Panels:
    """Panels of a plain (traced) simulation, no design: the run is the 'initial' one."""
    pan = _base(problem, problem.model, loop_name(None), True, len(simulation.records))
    pan.initial = _run(simulation, problem)
    pan.track = _track(simulation, problem, PLATE_CYCLES)
    pan.figures = ["convergence"] + (["plate"] if pan.track.n_cycles else [])
    return pan


__all__ = ["Once", "compute", "for_simulation", "loop_name"]


def _replace(text: str, words: dict[str, str]) -> str:
    for a, b in words.items():
        text = text.replace(a, b)
    return text
