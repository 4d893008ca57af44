"""One table of validity checks (docs/model.md sections 4, 6): contact forces, friction, flight, the
stage's limits; one table of tolerances. The simulator, the verifier and the report all call
:func:`cycle_checks`; each check names the problem-file key that sets its limit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable

from .plates import STAGE_SEGMENTS
from .problem import Problem


@dataclass(frozen=True)
class Spec:
    """A check: quantity ``attr`` of a cycle against a limit, ``value sense limit`` up to a tolerance."""

    name: str
    what: str
    attr: str
    sense: str                              # "<=" or ">="
    limit: Callable[[Problem], float | None]        # None: the problem sets no such limit (the check is skipped)
    unit: str
    key: str                                # problem-file key of the limit ("" for a physical law)
    rel: float = 0.0                        # tolerance relative to |limit|
    abs: float = 0.0                        # absolute tolerance, in the quantity's unit
    abs_g: float = 0.0                      # absolute tolerance in units of g (accelerations)


CHECKS: tuple[Spec, ...] = (
    Spec("normal_force", "min normal force in contact", "min_normal_force", ">=", lambda pb: 0.0, "N", "", abs=1e-12),
    Spec("friction", "max |f|/N where N >= n_min", "max_friction_ratio", "<=", lambda pb: pb.object.mu, "",
         "object.mu", rel=1e-9),
    Spec("clearance", "min disk-plate gap in flight", "min_clearance", ">=", lambda pb: 0.0, "m", "", abs=1e-9),
    Spec("liftoff_gap_accel", "gap acceleration at lift-off", "liftoff_gap_accel", ">=", lambda pb: 0.0, "m/s^2", "",
         abs_g=1e-9),
    Spec("apex", "flight apex above y1", "apex", "<=", lambda pb: pb.limits.apex, "m", "limits.apex", rel=1e-6),
    Spec("landing", "landing inclination |theta|", "landing_deg", "<=", lambda pb: pb.limits.max_landing_deg, "deg",
         "limits.max_landing_deg", rel=1e-9),
) + tuple(
    Spec(f"{seg}_{q}", f"plate {seg} {label}", f"{seg}_{q}", "<=", (lambda q: lambda pb: getattr(pb.limits, q))(q),
         unit, f"limits.{q}", rel=1e-6)
    for seg in STAGE_SEGMENTS
    for q, label, unit in (("speed", "peak speed", "m/s"), ("accel", "peak acceleration", "m/s^2"),
                           ("stroke", "stroke", "m"), ("jerk", "peak jerk", "m/s^3"))
)
"""Every check, in report order. A check whose limit is ``None`` (``limits.jerk`` left out) is not made."""


@dataclass(frozen=True)
class Check:
    """The outcome of one check on one cycle."""

    name: str
    what: str
    value: float
    sense: str
    limit: float
    unit: str
    key: str
    tol: float

    @property
    def ok(self) -> bool:
        if not math.isfinite(self.value):
            return False
        return self.value <= self.limit + self.tol if self.sense == "<=" else self.value >= self.limit - self.tol

    @property
    def slack(self) -> float:
        """How far the value is inside its limit (negative: violated), in the quantity's unit."""
        return self.limit - self.value if self.sense == "<=" else self.value - self.limit

    def binding(self, rel: float = 1e-4) -> bool:
        """A problem-file limit the cycle is at (within ``rel`` of the limit's size, or the tolerance); physical
        laws (no key) are not limits one could move."""
        return bool(self.key) and self.ok and abs(self.slack) <= max(self.tol, rel * max(abs(self.limit), 1e-12))

    def text(self) -> str:
        where = f" ({self.key})" if self.key else ""
        unit = f" {self.unit}" if self.unit else ""
        verdict = "within" if self.ok else "violates"
        return f"{self.what} {self.value:.4g}{unit} {verdict} {self.sense} {self.limit:.4g}{unit}{where}"


def cycle_checks(quantities: Any, problem: Problem) -> list[Check]:
    """Every check of one cycle whose ``quantities`` (a :class:`~optcycle.simulator.CycleRecord` or any
    object with the same attributes) are available."""
    out = []
    for s in CHECKS:
        value, limit = getattr(quantities, s.attr, None), s.limit(problem)
        if value is None or limit is None:
            continue
        limit = float(limit)
        tol = max(s.rel * abs(limit), s.abs, s.abs_g * problem.object.g)
        out.append(Check(s.name, s.what, float(value), s.sense, limit, s.unit, s.key, tol))
    return out


def failed(checks: list[Check]) -> list[Check]:
    return [c for c in checks if not c.ok]


__all__ = ["CHECKS", "Check", "Spec", "cycle_checks", "failed"]
