"""The controllable range as data: a typed, versioned pydantic model with a stable JSON form
(``range.json``), its CSV form (``range.csv``) and the reachable intervals computed from the points.

A range map answers "which target inclinations can this disk and this stage hold, how stable, and
where does it stop and why" (issue 8; the article leaves it "for a future experimental study"). It
holds the whole validated problem, the target grid, the swept hardware limit, and one entry per point:
its target (deg), the limit's value (in the limit's unit), a status, the reason for a failure, the
spectral radius, the plate's peak acceleration and speed, the limits at their bound, and the path of
the point's ``cycle.json`` relative to the map's folder. Reading a file validates it like a result
file: a wrong value gives one line naming the key path, the value and what is allowed.

Statuses (:data:`STATUSES`):

- ``verified``: designed, and the independent simulator agrees (``cycle.json`` written);
- ``verification_failed``: designed, but the simulator disagrees (``cycle.json`` written, with why);
- ``limit_active``: no cycle found, and IPOPT's last point violates a hardware limit (named, with the
  problem-file key and its value);
- ``no_cycle``: no cycle found, no hardware limit to blame (IPOPT's status and what it violates);
- ``unreachable``: beyond ``limits.max_landing_deg`` (the disk lands at theta*); not attempted;
- ``error``: an internal error on this point (a bug: reported, the map goes on).
"""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path, PurePosixPath
from typing import Annotated, Any, Literal

from pydantic import Field, StrictBool, ValidationError, field_validator, model_validator

from .problem import Problem, ProblemError
from .problem.describe import describe_validation_error
from .records import Strict
from .result import read_json, write_json_atomic

VERSION = 1
"""The version of ``range.json`` this code writes and reads."""
STATUSES = ("verified", "verification_failed", "limit_active", "no_cycle", "unreachable", "error")
Status = Literal["verified", "verification_failed", "limit_active", "no_cycle", "unreachable", "error"]
LIMIT_UNITS = {"accel": "m/s^2", "speed": "m/s", "stroke": "m", "apex": "m"}
"""The hardware limits a map may sweep (NLP parameters: no rebuild between values) and their units."""
Span = Annotated[list[float], Field(min_length=2, max_length=2)]
"""An interval of target inclinations ``[low, high]``, deg."""
RESOLUTION_DEG = 0.25
"""Bisection locates each boundary of the reachable set to this, deg."""
UNITS = {"theta_deg": "deg", "spectral_radius": "1", "peak_accel": "m/s^2", "peak_speed": "m/s",
         "limit_value": "the limit's unit (limit.unit)", "wall_s": "s"}
CSV_COLUMNS = ("limit", "limit_value", "theta_deg", "kind", "status", "spectral_radius", "peak_accel_mps2",
               "peak_speed_mps", "binding", "survival", "slip_share", "theta_err_deg", "goals_met", "reason", "cycle")


class RangeError(ProblemError):
    """A range file that cannot be used; the message is one readable line."""


class ThetaGrid(Strict):
    """Target inclinations ``start, start + step, ..., stop`` (stop included when it lies on the grid), deg."""

    start: float = Field(gt=-90, lt=90)
    stop: float = Field(gt=-90, lt=90)
    step: float = Field(gt=0)

    @model_validator(mode="after")
    def _ordered(self) -> "ThetaGrid":
        if self.stop < self.start:
            raise ValueError(f"stop = {self.stop:g} deg is below start = {self.start:g} deg")
        return self

    def values(self) -> list[float]:
        n = int(math.floor((self.stop - self.start) / self.step + 1e-9))
        return [round(self.start + k * self.step, 9) for k in range(n + 1)]

    def text(self) -> str:
        return f"{self.start:g}:{self.stop:g}:{self.step:g} deg"


class LimitSweep(Strict):
    """One hardware limit of ``limits`` and the values the map takes it through (in its unit)."""

    name: Literal["accel", "speed", "stroke", "apex"]
    values: list[float] = Field(min_length=1)

    @field_validator("values")
    @classmethod
    def _positive_increasing(cls, v: list[float]) -> list[float]:
        if any(not x > 0 for x in v):
            raise ValueError("every value must be positive")
        if any(b <= a for a, b in zip(v, v[1:])):
            raise ValueError("values must be increasing, each once")
        return v

    @property
    def key(self) -> str:
        return f"limits.{self.name}"

    @property
    def unit(self) -> str:
        return LIMIT_UNITS[self.name]

    def label(self, value: float) -> str:
        return f"{self.name} = {value:g} {self.unit}"


class RangePoint(Strict):
    """One designed (or attempted) target of the map."""

    theta_deg: float = Field(gt=-90, lt=90, description="target inclination, deg")
    limit_value: float | None = Field(description="the swept limit's value (its unit); null without a sweep")
    kind: Literal["grid", "bisection"] = Field(description="a grid target, or one placed by the boundary bisection")
    chain: int = Field(ge=0, description="the continuation chain that designed it")
    status: Status
    reason: str = Field(description="one line: why the point is not verified ('' when verified)")
    spectral_radius: float | None = Field(default=None, ge=0, description="designed spectral radius")
    peak_accel: float | None = Field(default=None, ge=0, description="plate's peak acceleration, m/s^2 "
                                                                    "(roll, hop and return)")
    peak_speed: float | None = Field(default=None, ge=0, description="plate's peak speed, m/s")
    binding: list[str] = Field(default_factory=list, description="problem-file keys of limits at their bound")
    survival: float | None = Field(default=None, ge=0, le=1, description="robust points: the Monte-Carlo's share "
                                                                         "of runs that survive (worst model)")
    slip_share: float | None = Field(default=None, ge=0, le=1, description="robust points: share of cycles that "
                                                                           "slip (worst model)")
    theta_err_deg: float | None = Field(default=None, ge=0, description="robust points: the Monte-Carlo's median "
                                        "|theta - target| after the transient, deg (worst model)")
    goals_met: StrictBool | None = Field(default=None, description="robust points: the Monte-Carlo met its goals")
    start: str = Field(default="", description="how the solve started (cold, or warm from which target)")
    iterations: int | None = Field(default=None, ge=0, description="IPOPT iterations of the last solve")
    cycle: str | None = Field(default=None, description="the point's cycle.json, relative to the map's folder")

    @model_validator(mode="after")
    def _consistent(self) -> "RangePoint":
        designed = self.status in ("verified", "verification_failed")
        if designed and self.cycle is None:
            raise ValueError(f"status {self.status!r} needs the path of its cycle.json ('cycle')")
        if not designed and self.cycle is not None:
            raise ValueError(f"status {self.status!r} has no design, so no cycle.json ('cycle' must be null)")
        if self.cycle is not None:
            p = PurePosixPath(self.cycle)
            if p.is_absolute() or ".." in p.parts or p.name != "cycle.json":
                raise ValueError(f"cycle = {self.cycle!r}: must be a relative path to a cycle.json inside the "
                                 "map's folder")
        if self.status == "verified":
            if self.reason:
                raise ValueError("a verified point has no failure reason")
            if self.spectral_radius is None or not self.spectral_radius < 1:
                raise ValueError(f"a verified point needs a spectral radius below 1, got {self.spectral_radius!r}")
        elif not self.reason:
            raise ValueError(f"status {self.status!r} needs a reason")
        return self

    @property
    def verified(self) -> bool:
        return self.status == "verified"


class Boundary(Strict):
    """One end of a verified interval: the last verified target and the first one beyond it that is not."""

    verified_deg: float
    failed_deg: float | None = Field(description="null: the interval reaches the end of the grid")
    status: Status | None = None
    reason: str = ""

    @property
    def bracket_deg(self) -> float | None:
        return None if self.failed_deg is None else abs(self.failed_deg - self.verified_deg)


class Reach(Strict):
    """The reachable (verified) inclinations for one limit value."""

    limit_value: float | None
    interval: Span | None = Field(
        description="the verified interval containing the seed target, deg (null: the seed is not verified)")
    lower: Boundary | None = None
    upper: Boundary | None = None
    intervals: list[Span] = Field(default_factory=list, description="every verified stretch, deg")
    counts: dict[str, int] = Field(default_factory=dict, description="points per status")


class RunInfo(Strict):
    """How the map was made (not part of its content: a parallel run equals the serial one)."""

    workers: int | None = Field(ge=0, description="local worker processes (0: in the calling process; null: the "
                                                  "external scheduler's workers)")
    scheduler: str | None = None
    chains: int = Field(ge=1)
    wall_s: float = Field(ge=0, description="the whole map, s (cluster start and results included)")
    chain_wall_s: list[float] = Field(default_factory=list, description="each chain's time on its worker, s")
    chain_cpu_s: list[float] = Field(default_factory=list, description="each chain's CPU time on its worker, s "
                                     "(the busiest chain bounds a parallel map)")
    optcycle: str


class RangeMap(Strict):
    """A controllable-range map (``range.json``)."""

    version: Literal[1] = VERSION
    units: dict[str, str] = Field(default_factory=lambda: dict(UNITS))
    name: str
    problem: Problem
    theta: ThetaGrid
    limit: LimitSweep | None
    resolution_deg: float = Field(default=RESOLUTION_DEG, gt=0)
    robust: StrictBool = Field(default=False, description="points are robust designs with their Monte-Carlo "
                                                          "(the problem's uncertainty set); false: nominal designs")
    seed_deg: float = Field(description="the target the chains start from (nearest the problem's own), deg")
    points: list[RangePoint]
    reach: list[Reach]
    run: RunInfo

    @model_validator(mode="after")
    def _complete(self) -> "RangeMap":
        values = self.limit_values()
        grid = self.theta.values()
        seen: dict[tuple[float | None, float], int] = {}
        for i, p in enumerate(self.points):
            if p.limit_value not in values:
                raise _at(("points", i, "limit_value"), f"points[{i}].limit_value = {p.limit_value!r}: not a value of "
                          f"the sweep {values}")
            if not self.theta.start - 1e-9 <= p.theta_deg <= self.theta.stop + 1e-9:
                raise _at(("points", i, "theta_deg"), f"points[{i}].theta_deg = {p.theta_deg!r}: outside the grid "
                          f"{self.theta.text()}")
            if (p.limit_value, p.theta_deg) in seen:
                raise _at(("points", i), f"points[{i}]: theta_deg = {p.theta_deg:g} at limit {p.limit_value!r} "
                          f"appears twice (also points[{seen[(p.limit_value, p.theta_deg)]}])")
            seen[(p.limit_value, p.theta_deg)] = i
        for v in values:
            missing = [t for t in grid if (v, t) not in seen]
            if missing:
                raise _at(("points",), f"points: the map is incomplete: no point at theta = {missing[0]:g} deg"
                          + (f" for {self.limit.label(v)}" if self.limit else "")
                          + (f" (and {len(missing) - 1} more)" if len(missing) > 1 else ""))
        if [r.limit_value for r in self.reach] != values:
            raise _at(("reach",), f"reach: one entry per limit value {values} expected")
        return self

    # --- accessors ---------------------------------------------------------------------------
    def limit_values(self) -> list[float | None]:
        return list(self.limit.values) if self.limit is not None else [None]

    def points_at(self, value: float | None) -> list[RangePoint]:
        """The points of one limit value, by target inclination."""
        return sorted((p for p in self.points if p.limit_value == value), key=lambda p: p.theta_deg)

    def label(self, value: float | None) -> str:
        return self.limit.label(value) if self.limit is not None and value is not None else \
            f"{self.problem.name}'s limits"

    # --- files -------------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        return self.model_dump(mode="json")

    @classmethod
    def from_dict(cls, data: Any, source: str = "<dict>") -> "RangeMap":
        if not isinstance(data, dict):
            raise RangeError(f"{source}: not an optcycle range map: expected a JSON object, got "
                             f"{type(data).__name__}")
        v = data.get("version")
        if v != VERSION:
            raise RangeError(f"{source}: version = {v!r}: this optcycle reads range.json version {VERSION} "
                             "(re-run `optcycle range` to write one)")
        try:
            return cls.model_validate(data)
        except ValidationError as exc:
            raise RangeError(f"{source}: {describe_validation_error(exc, RangeMap)}") from None

    def save(self, path: str | Path) -> Path:
        """Write ``range.json`` atomically."""
        return write_json_atomic(path, self.to_dict())

    def csv_text(self) -> str:
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(CSV_COLUMNS)
        name = self.limit.name if self.limit else ""
        for v in self.limit_values():
            for p in self.points_at(v):
                w.writerow([name, _num(p.limit_value), _num(p.theta_deg), p.kind, p.status,
                            _num(p.spectral_radius), _num(p.peak_accel), _num(p.peak_speed), " ".join(p.binding),
                            _num(p.survival), _num(p.slip_share), _num(p.theta_err_deg), "" if p.goals_met is None else str(p.goals_met).lower(),
                            p.reason, p.cycle or ""])
        return buf.getvalue()

    def save_csv(self, path: str | Path) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f".{path.name}.tmp")
        tmp.write_text(self.csv_text(), encoding="utf-8")
        tmp.replace(path)
        return path


def _num(x: float | None) -> str:
    return "" if x is None else repr(float(x))


def _at(path: tuple, message: str) -> ValueError:
    from .problem.schema import KeyPathError
    return KeyPathError(tuple(str(p) for p in path), message)


def load_range(path: str | Path) -> RangeMap:
    """Read and validate ``range.json`` (a file, or the folder holding it); one line on any problem."""
    p = Path(path)
    if p.is_dir():
        p = p / "range.json"
    data = read_json(p, "range map", "range.json", RangeError)
    return RangeMap.from_dict(data, str(p))


# --- the reachable set -----------------------------------------------------------------------------

def reach_of(points: list[RangePoint], value: float | None, seed_deg: float) -> Reach:
    """Verified stretches of one limit value's points (sorted by target) and the one containing the seed,
    with the first failure beyond each end and its reason."""
    pts = sorted((p for p in points if p.limit_value == value), key=lambda p: p.theta_deg)
    counts = {s: sum(p.status == s for p in pts) for s in STATUSES if any(p.status == s for p in pts)}
    stretches: list[tuple[int, int]] = []
    i = 0
    while i < len(pts):
        if pts[i].verified:
            j = i
            while j + 1 < len(pts) and pts[j + 1].verified:
                j += 1
            stretches.append((i, j))
            i = j + 1
        else:
            i += 1
    intervals = [[pts[a].theta_deg, pts[b].theta_deg] for a, b in stretches]
    home = next(((a, b) for a, b in stretches if pts[a].theta_deg <= seed_deg + 1e-9
                 and pts[b].theta_deg >= seed_deg - 1e-9), None)
    if home is None:
        return Reach(limit_value=value, interval=None, intervals=intervals, counts=counts)
    a, b = home

    def end(k: int, beyond: int) -> Boundary:
        q = pts[beyond] if 0 <= beyond < len(pts) else None
        return Boundary(verified_deg=pts[k].theta_deg, failed_deg=None if q is None else q.theta_deg,
                        status=None if q is None else q.status, reason="" if q is None else q.reason)

    return Reach(limit_value=value, interval=[pts[a].theta_deg, pts[b].theta_deg], lower=end(a, a - 1),
                 upper=end(b, b + 1), intervals=intervals, counts=counts)


def json_schema() -> dict[str, Any]:
    """The JSON Schema of ``range.json``, generated from :class:`RangeMap`."""
    return RangeMap.model_json_schema(mode="serialization")


__all__ = ["Boundary", "LIMIT_UNITS", "LimitSweep", "RESOLUTION_DEG", "RangeError", "RangeMap", "RangePoint",
           "Reach", "RunInfo", "STATUSES", "ThetaGrid", "VERSION", "json_schema", "load_range", "reach_of"]
