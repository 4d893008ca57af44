"""The result of a transition or a start-up (``transition.json``): a typed, versioned pydantic model like
``cycle.json`` (:mod:`optcycle.result`), validated on read with one line on any fault.

Units as in ``cycle.json`` (``units``): rad, rad/s, m, s; positions world coordinates. It holds the end
designs whole (``start``, ``end``: two ``cycle.json`` results, each with its problem), the plan (one plate
per cycle with the state the disk is planned to land in before it), the simulator's verdict on the plan and
the Monte-Carlo's share of runs that reach the end cycle.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import Field, StrictBool

from .plates import FAMILIES, Plate
from .problem import Problem
from .records import Strict
from .result import UNITS, Result, ResultError, read_json, validated, write_json_atomic

VERSION = 1
"""The version of ``transition.json`` this code writes and reads."""


class PlanCycle(Strict):
    """One planned cycle: the state it starts from (just after a landing, world) and its plate."""

    state: dict[str, float] = Field(description="theta rad, dtheta rad/s, X m (world) at the cycle's start")
    plate: dict[str, float] = Field(description="the plate parameters of this cycle (the family's units)")
    dt3: float = Field(gt=0, description="the plate's return, s")


class TransitionCheck(Strict):
    """The independent simulator on the plan, noise-free and nominal: the start design's law for ``pre``
    cycles, the plan (with the tracking law) for its cycles, then the end design's law for ``settle``."""

    passed: StrictBool
    pre: int
    settle: int
    arrival_distance: float | None = Field(default=None, description="scaled distance to the end fixed point "
                                                                      "after the planned cycles")
    final_distance: float | None = Field(default=None, description="scaled distance to the end fixed point at the end")
    final_theta_error: float | None = Field(default=None, description="|theta - theta_B| at the end, rad")
    settled_after: int | None = Field(default=None, description="cycles after the plan until the scaled distance "
                                                                "stays below the verification's SETTLED")
    states: list[list[float]] = Field(default_factory=list, description="every section state of the run, world")
    failures: list[str] = Field(default_factory=list)


class TransitionMonteCarlo(Strict):
    """Runs of drawn machines with noise and jitter (:mod:`optcycle.montecarlo`'s draws): a run succeeds when
    it survives, never slips or breaks a limit from the plan's first cycle on, and is in the end cycle over the
    settle window's last cycles: its median errors there within ``band_deg``, ``band_X`` (where the end design's
    own Monte-Carlo keeps the disk: the 95th percentiles of its errors; without one ``uncertainty.goals``)."""

    runs: int
    seed: int
    pre: int
    settle: int
    share: float = Field(description="share of runs that reach the end cycle without slip or a broken limit")
    goal: float
    passed: StrictBool
    survived: float
    slipped: float = Field(description="share of runs with a slipping cycle in the transition or the settle window")
    limits: float = Field(description="share of runs with a broken limit in the transition or the settle window")
    unreached: float = Field(description="share of surviving runs not in the end cycle when the window ends")
    failures: dict[str, int] = Field(default_factory=dict, description="why runs failed")
    band_deg: float = Field(description="a run is in the end cycle when its median |theta - theta_B| is within this, deg")
    band_X: float = Field(description="... and its median |X - X_B| within this, m")
    theta_err_median_deg: float | None = Field(default=None, description="median |theta - theta_B| over every "
                                                                         "surviving run's judged cycles, deg")
    X_err_median: float | None = Field(default=None, description="the same of |X - X_B|, m")
    outcomes: list[str] = Field(default_factory=list, description="each run's outcome: reached, or why not")
    theta: list[list[float]] = Field(default_factory=list, description="every run's theta per cycle, rad")
    X: list[list[float]] = Field(default_factory=list, description="every run's X per cycle, m (world)")


class Transition(Strict):
    """A planned, verified transition between two designed cycles, or a start-up from rest (``transition.json``)."""

    format: Literal["optcycle transition"] = "optcycle transition"
    version: Literal[1] = VERSION
    units: dict[str, str] = Field(default_factory=lambda: dict(UNITS))
    kind: Literal["transition", "start-up"]
    name: str
    model: Literal["paper", "rigid"]
    cycles: int = Field(ge=1, description="the planned cycles")
    start_state: dict[str, float] = Field(description="where the plan starts: theta rad, dtheta rad/s, X m (world)")
    start: Result | None = Field(description="the start design (null for a start-up from the initial state)")
    end: Result
    tracking: str = Field(description="the law that runs the plan")
    solver: dict[str, Any]
    plan: list[PlanCycle]
    verification: TransitionCheck
    monte_carlo: TransitionMonteCarlo | None = None
    problem: Problem

    @property
    def passed(self) -> bool:
        """Verified by the simulator and (where it ran) meeting the Monte-Carlo's goal."""
        return self.verification.passed and (self.monte_carlo is None or self.monte_carlo.passed)

    def plates(self) -> list[Plate]:
        fam = FAMILIES[str(self.end.plate.get("family", "quintic"))]
        return [Plate(fam, {k: c.plate[k] for k in fam.names}) for c in self.plan]

    def plan_states(self) -> np.ndarray:
        """The planned section states ``s_0 .. s_N`` (world), the last the end design's fixed point."""
        keys = ("theta", "dtheta", "X")
        return np.array([[c.state[k] for k in keys] for c in self.plan] + [self.end.s_star().tolist()])

    def setpoints(self, rate_hz: float = 1000.0):
        """The planned cycles' plate setpoints, one plate per cycle in sequence (:func:`~optcycle.setpoints.sample_sequence`)."""
        from .setpoints import sample_sequence

        return sample_sequence([(p, c.dt3) for p, c in zip(self.plates(), self.plan)], float(self.end.plate["y1"]),
                               self.problem.plate.X0, rate_hz)

    def save(self, path: str | Path) -> Path:
        """Write atomically: a half-written ``transition.json`` never exists."""
        return write_json_atomic(path, self.model_dump(mode="json"))


def load_transition(path: str | Path) -> Transition:
    """Read and validate ``transition.json``; raise :class:`~optcycle.result.ResultError` with one line."""
    data = read_json(path, "transition", "transition.json")
    if not isinstance(data, dict) or data.get("format") != "optcycle transition":
        raise ResultError(f"{path}: not an optcycle transition (no \"format\": \"optcycle transition\")")
    return validated(Transition, data, str(path), data.get("version"), VERSION, "transition.json")


__all__ = ["PlanCycle", "Transition", "TransitionCheck", "TransitionMonteCarlo", "VERSION", "load_transition"]
