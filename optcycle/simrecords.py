"""What a simulation records (:mod:`.simulator`): one cycle (:class:`CycleRecord`: its start and end on the
section, its events, every quantity the checks judge, the dense solution of each phase), a run of cycles
(:class:`Simulation`), the samples a plot draws (:class:`Trace`), and the error of a cycle that cannot go on
(:class:`PhaseError`)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from . import plates
from .checks import Check, cycle_checks, failed
from .phases import CONTACT
from .plates import Plate


class PhaseError(RuntimeError):
    """A cycle that cannot go on (no lift-off, no landing, the plate cannot return in time, ...)."""


@dataclass
class Trace:
    """Samples of one cycle in time (for plots): time from the cycle's start, s."""

    t: np.ndarray
    phase: np.ndarray          # index into optcycle.phases.PHASES
    theta: np.ndarray
    dtheta: np.ndarray
    plate_x: np.ndarray        # plate displacement from the cycle's start, m
    plate_y: np.ndarray        # plate height above y1, m
    centre_x: np.ndarray       # disk centre, section coordinates, m
    centre_y: np.ndarray       # disk centre height above y1, m
    normal: np.ndarray         # N during contact, nan in flight, N
    friction: np.ndarray       # f during contact, nan in flight, N

    @property
    def contact(self) -> np.ndarray:
        return self.phase < len(CONTACT)


@dataclass
class CycleRecord:
    """One simulated cycle: its start and end on the section, events and the checked quantities."""

    s0: np.ndarray
    plate: Plate
    s1: np.ndarray
    events: dict[str, float]          # t_nmin, t_liftoff (from the hop's start), t_flight
    dt3: float
    dx3: float
    quantities: dict[str, float]      # every quantity optcycle.checks knows (SI units, deg for landing)
    problem: Any = field(repr=False, default=None)
    stage: float = 0.0                # the stage's position at the cycle's start, relative to its start, m
    trace: Trace | None = None
    dense: dict[str, Any] = field(default_factory=dict, repr=False)   # dense solutions by phase name

    def __getattr__(self, name: str) -> Any:
        q = self.__dict__.get("quantities", {})
        if name in q:
            return q[name]
        ev = self.__dict__.get("events", {})
        if name in ev:
            return ev[name]
        raise AttributeError(name)

    def contact_state(self, segment: str, t: float | np.ndarray) -> np.ndarray:
        """``(theta, dtheta)`` at time ``t`` of a plate segment, from the dense output of its phases."""
        t = np.atleast_1d(np.asarray(t, float))
        out = np.full((2, t.size), np.nan)
        for ph in CONTACT:
            if ph.segment != segment:
                continue
            t0 = self.events[ph.start] if ph.start else 0.0
            t1 = float(self.plate.segment(segment).T) if ph.end == "segment_end" else self.events[ph.end]
            m = (t >= t0) & (t <= t1)
            if m.any():
                out[:, m] = self.dense[ph.name](t[m])
        return out

    @property
    def checks(self) -> list[Check]:
        return cycle_checks(self, self.problem)

    @property
    def violations(self) -> list[str]:
        return [c.text() for c in failed(self.checks)]

    @property
    def travel(self) -> float:
        """The stage's net horizontal travel over this cycle, m (zero for a closed plate motion)."""
        return float(self.plate.travel()) + self.dx3

    @property
    def excursion(self) -> float:
        """The stage's largest distance from where it started, during this cycle, m."""
        far, x = abs(self.stage), self.stage
        for seg in [self.plate.segment(name) for name in plates.SEGMENTS] + [
                plates.return_segment(self.dt3, self.dx3, self.plate.hop_rise)]:
            lo, hi = plates.extent(seg)
            far = max(far, abs(x + lo), abs(x + hi))
            x += float(plates.end(seg)[0])
        return far

    def summary(self) -> dict[str, Any]:
        """Events and checked quantities of the cycle (SI units), for JSON output."""
        return {**self.events, "dt3": self.dt3, "dx3": self.dx3, "plate_travel": self.travel,
                **self.quantities, "violations": self.violations}


@dataclass
class Simulation:
    records: list[CycleRecord]
    stopped: str | None = None       # why the run ended early, if it did
    measured: list[np.ndarray] = field(default_factory=list)   # what the controller saw, per cycle
    origin: float = 0.0              # world X of the section coordinates' origin (the target position), m

    @property
    def states(self) -> np.ndarray:
        """Section states ``s_0 .. s_K`` (rad, rad/s, m; X in world coordinates)."""
        if not self.records:
            return np.zeros((0, 3))
        return np.array([self.records[0].s0] + [r.s1 for r in self.records]) + np.array([0.0, 0.0, self.origin])

    @property
    def plate_starts(self) -> np.ndarray:
        """The stage's horizontal position at the start of each cycle, relative to the first, m."""
        if not self.records:
            return np.zeros(1)
        return np.array([r.stage for r in self.records] + [self.records[-1].stage + self.records[-1].travel])

    @property
    def excursion(self) -> float:
        """The stage's largest distance from where it started over the run, m."""
        return max((r.excursion for r in self.records), default=0.0)


__all__ = ["CycleRecord", "PhaseError", "Simulation", "Trace"]
