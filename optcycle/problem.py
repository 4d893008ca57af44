"""The problem file: schema, validation and loading.

A problem file is YAML. It is validated once, at load, into frozen pydantic models: unknown
keys are rejected and every error names the key path, the bad value, what is allowed and the
line in the file. Units are SI (kg, m, s, N) except angles, which are in degrees in the file
(keys ending in ``_deg`` / ``_degps``) and in radians everywhere inside optcycle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any, Literal

import yaml
from pydantic import (BaseModel, ConfigDict, Field, StrictFloat, StrictInt, ValidationError, field_validator,
                      model_validator)

PLATE_PARAMS: tuple[str, ...] = ("dt1", "dx1", "dt2", "dx2", "dy2", "alpha")
"""Plate parameters of one cycle, in the order used everywhere (s, m, s, m, m, m)."""

STATE_NAMES: tuple[str, ...] = ("theta", "dtheta", "X")
"""The Poincare-section state just after a landing: rad, rad/s, m."""


class ProblemError(ValueError):
    """A problem file that cannot be used; the message is one readable line."""


class _Frozen(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class ObjectSpec(_Frozen):
    """The passive disk. SI units."""

    m: StrictFloat = Field(gt=0, description="mass, kg")
    r: StrictFloat = Field(gt=0, description="radius, m")
    rc: StrictFloat = Field(ge=0, description="centre of mass offset from the geometric centre (the article's r'), m")
    I: StrictFloat | None = Field(default=None, gt=0, description="inertia about the centre of mass, kg m^2; default m r^2 / 2")
    mu: StrictFloat = Field(default=0.8, gt=0, description="friction coefficient used to check no-slip")
    g: StrictFloat = Field(default=9.81, gt=0, description="gravity, m/s^2")

    @model_validator(mode="after")
    def _rc_inside(self) -> "ObjectSpec":
        if self.rc >= self.r:
            raise ValueError(f"rc = {self.rc} must be smaller than r = {self.r} (the centre of mass lies inside the disk)")
        return self

    @property
    def inertia(self) -> float:
        """Inertia about G, kg m^2 (the default ``m r^2 / 2`` when the file gives none)."""
        return self.I if self.I is not None else 0.5 * self.m * self.r**2


class PlateSpec(_Frozen):
    """Plate parameters of one cycle (MODEL.md sections 2-3). SI units."""

    dt1: StrictFloat = Field(gt=0, description="rolling duration, s")
    dx1: StrictFloat = Field(description="rolling stroke, m")
    dt2: StrictFloat = Field(gt=0, description="hop duration, s")
    dx2: StrictFloat = Field(description="hop horizontal stroke, m")
    dy2: StrictFloat = Field(gt=0, description="hop vertical stroke, m")
    alpha: StrictFloat = Field(default=0.0, description="flight-phase offset of the plate under the object (Eq. 35), m")
    y1: StrictFloat = Field(default=0.7, description="plate height at the Poincare section, m")
    X0: StrictFloat = Field(default=0.0, description="plate's initial horizontal position, m")

    def values(self) -> tuple[float, ...]:
        return tuple(getattr(self, k) for k in PLATE_PARAMS)


Interval = tuple[StrictFloat, StrictFloat]


class BoundsSpec(_Frozen):
    """Design bounds ``[min, max]`` of the plate parameters; a parameter without bounds is fixed."""

    dt1: Interval | None = None
    dx1: Interval | None = None
    dt2: Interval | None = None
    dx2: Interval | None = None
    dy2: Interval | None = None
    alpha: Interval | None = None

    @model_validator(mode="after")
    def _ordered(self) -> "BoundsSpec":
        for k in PLATE_PARAMS:
            b = getattr(self, k)
            if b is not None and not b[0] < b[1]:
                raise ValueError(f"bounds.{k} = {list(b)}: need min < max")
        return self


class LimitsSpec(_Frozen):
    """What the plate and the orbit may do (MODEL.md section 6). SI units."""

    stroke: StrictFloat = Field(default=0.3, gt=0, description="largest horizontal travel of one plate motion, m")
    speed: StrictFloat = Field(default=4.0, gt=0, description="largest plate speed, m/s")
    accel: StrictFloat = Field(default=400.0, gt=0, description="largest plate acceleration, m/s^2")
    apex: StrictFloat = Field(default=1.0, gt=0, description="largest flight height of the disk's lowest point above y1, m")
    n_min: StrictFloat = Field(default=0.05, gt=0, lt=1, description="friction cone checked where N >= n_min m g")
    max_landing_deg: StrictFloat = Field(
        default=80.0, gt=0, lt=90,
        description="largest landing inclination, deg: the collision map needs |theta| < 90 deg, and perturbed "
                    "cycles must land inside that domain too")


class StateSpec(_Frozen):
    """A section state: inclination and its rate in degrees, contact position in metres."""

    theta_deg: StrictFloat = Field(default=0.0, gt=-90, lt=90, description="inclination, deg, in (-90, 90)")
    dtheta_degps: StrictFloat = Field(default=0.0, description="inclination rate, deg/s")
    X: StrictFloat = Field(default=0.0, description="contact point position, m")

    def vector(self) -> tuple[float, float, float]:
        return (math.radians(self.theta_deg), math.radians(self.dtheta_degps), self.X)


class TargetSpec(_Frozen):
    theta_deg: StrictFloat = Field(gt=-90, lt=90, description="commanded inclination, deg, in (-90, 90)")
    X: StrictFloat = Field(default=0.0, description="commanded position of the contact point, m")

    @property
    def theta(self) -> float:
        return math.radians(self.theta_deg)


class FeedbackSpec(_Frozen):
    """Event feedback p_k = p* + K (s_k - s*) on the named plate parameters."""

    parameters: tuple[Literal["dt1", "dx1", "dt2", "dx2", "dy2"], ...] = ("dx1", "dx2")
    max_correction: StrictFloat = Field(
        default=0.02, gt=0,
        description="bound on |K_ij| * scale_j: correction of parameter i (m or s) per unit scaled error of state j")

    @field_validator("parameters")
    @classmethod
    def _nonempty_unique(cls, v: tuple[str, ...]) -> tuple[str, ...]:
        if not v:
            raise ValueError("list at least one plate parameter, or write `feedback: null` for open loop")
        if len(set(v)) != len(v):
            raise ValueError(f"{list(v)} names a parameter twice")
        return v


class ScalesSpec(_Frozen):
    """Typical sizes of state errors: they scale the monodromy for the non-normality and gain terms."""

    theta_deg: StrictFloat = Field(default=2.0, gt=0)
    dtheta_degps: StrictFloat = Field(default=60.0, gt=0)
    X: StrictFloat = Field(default=0.002, gt=0, description="m")

    def vector(self) -> tuple[float, float, float]:
        return (math.radians(self.theta_deg), math.radians(self.dtheta_degps), self.X)


class DesignSpec(_Frozen):
    """The stability objective and the solver (MODEL.md section 6)."""

    objective: Literal["jury", "smoothed", "bound"] = "jury"
    margin: StrictFloat = Field(default=1e-3, gt=0, lt=0.5, description="strictness of the Jury / Schur-Cohn inequalities")
    rho_max: StrictFloat = Field(default=0.5, gt=0, description="spectral-radius bound for objective 'bound'")
    rho_floor: StrictFloat = Field(
        default=0.1, gt=0, lt=1,
        description="smallest radius sought: below it the design spends its freedom on normality and small gains "
                    "(deadbeat maps are ill-conditioned and have tiny basins)")
    smoothing: StrictFloat = Field(default=0.01, gt=0, description="epsilon of the smoothed spectral radius")
    friction_margin: StrictFloat = Field(
        default=0.1, ge=0, lt=1,
        description="the NLP keeps |f| <= (1 - margin) mu N, so that the orbit and small perturbations of it do not slip")
    nonnormality: StrictFloat = Field(default=1e-2, ge=0, description="weight of |M|_F^2 in scaled coordinates")
    gain_weight: StrictFloat = Field(default=1e-3, ge=0, description="weight of the scaled gain |K S|^2")
    accel_weight: StrictFloat = Field(default=0.0, ge=0, description="weight of the peak hop acceleration (per (m/s^2)^2)")
    max_iter: StrictInt = Field(default=300, gt=0)
    tol: StrictFloat = Field(default=1e-10, gt=0)
    multistarts: StrictInt = Field(
        default=4, ge=1, description="starting points tried in all: the problem's plate parameters, then seeded "
                                     "random ones inside the bounds (the least unstable first)")
    scales: ScalesSpec = ScalesSpec()


class PhaseGrid(_Frozen):
    nodes: StrictInt = Field(default=1, ge=1, le=50, description="multiple-shooting intervals")
    steps: StrictInt = Field(default=4, ge=1, le=500, description="steps of the 8th-order Runge-Kutta method per interval")


class DiscretisationSpec(_Frozen):
    """Shooting grid of the contact phases (the flight is integrated exactly in one step)."""

    roll: PhaseGrid = PhaseGrid(nodes=2, steps=4)
    hop: PhaseGrid = PhaseGrid(nodes=1, steps=4)


class SimulationSpec(_Frozen):
    rtol: StrictFloat = Field(default=1e-12, gt=0, lt=1e-3)
    atol: StrictFloat = Field(default=1e-13, gt=0, lt=1e-3)
    cycles: StrictInt = Field(default=30, ge=1, le=10000)


class Problem(_Frozen):
    """A whole problem file."""

    name: str = Field(pattern=r"^[A-Za-z0-9_.-]+$", description="used for the results folder")
    model: Literal["paper", "rigid"] = "paper"
    object: ObjectSpec
    plate: PlateSpec
    bounds: BoundsSpec = BoundsSpec()
    limits: LimitsSpec = LimitsSpec()
    initial: StateSpec = StateSpec()
    target: TargetSpec
    feedback: FeedbackSpec | None = None
    design: DesignSpec = DesignSpec()
    discretisation: DiscretisationSpec = DiscretisationSpec()
    simulation: SimulationSpec = SimulationSpec()

    def with_changes(self, **changes: Any) -> "Problem":
        """A copy with top-level fields replaced, validated again (:class:`ProblemError` if invalid)."""
        data = self.model_dump()
        data.update({k: (v.model_dump() if isinstance(v, BaseModel) else v) for k, v in changes.items()})
        try:
            return Problem.model_validate(data)
        except ValidationError as exc:
            raise ProblemError(_describe(_first(exc.errors()))) from None


@dataclass(frozen=True)
class Loaded:
    problem: Problem
    path: Path


def problems_dir() -> Path:
    """The shipped problem files: installed as ``optcycle.problems``, or ``problems/`` of a source tree."""
    try:
        return Path(str(resources.files("optcycle.problems")))
    except ModuleNotFoundError:
        return Path(__file__).resolve().parents[1] / "problems"


def default_problem_path() -> Path:
    """The shipped paper problem."""
    return problems_dir() / "paper.yaml"


def _line_of(root: yaml.Node | None, loc: tuple[Any, ...]) -> int | None:
    """1-based line of the deepest node along a key path in a composed YAML tree."""
    node, line = root, None
    for key in loc:
        if isinstance(node, yaml.MappingNode):
            nxt = None
            for k, v in node.value:
                if k.value == str(key):
                    nxt, line = v, k.start_mark.line + 1
                    break
            node = nxt
        elif isinstance(node, yaml.SequenceNode) and isinstance(key, int) and key < len(node.value):
            node = node.value[key]
            line = node.start_mark.line + 1
        else:
            break
    return line


def _allowed_keys(parent: tuple[Any, ...]) -> list[str]:
    """The keys a mapping at key path ``parent`` accepts."""
    model: Any = Problem
    for key in parent:
        field = getattr(model, "model_fields", {}).get(str(key))
        if field is None:
            return []
        ann = field.annotation
        model = next((a for a in getattr(ann, "__args__", (ann,)) if isinstance(a, type) and issubclass(a, BaseModel)), None)
        if model is None:
            return []
    return list(model.model_fields)


def _first(errs: list[dict[str, Any]]) -> dict[str, Any]:
    """The error to report: an unknown key first (a misspelt key also shows up as a missing one)."""
    return next((e for e in errs if e["type"] == "extra_forbidden"), errs[0])


def _describe(err: dict[str, Any]) -> str:
    loc = tuple(x for x in err["loc"] if not (isinstance(x, str) and x.startswith("function-")))
    path = ".".join(str(x) for x in loc) or "(top level)"
    kind, msg = err["type"], err["msg"]
    if kind == "extra_forbidden":
        allowed = _allowed_keys(loc[:-1])
        return f"unknown key '{path}'" + (f"; allowed here: {', '.join(allowed)}" if allowed else "")
    if kind == "missing":
        return f"missing key '{path}'"
    value = err.get("input")
    msg = msg.removeprefix("Value error, ")
    return f"{path} = {value!r}: {msg}"


def parse_problem(text: str, source: str = "<string>") -> Problem:
    """Validate problem-file text; raise :class:`ProblemError` with one readable line."""
    try:
        root = yaml.compose(text)
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" (line {mark.line + 1})" if mark is not None else ""
        raise ProblemError(f"{source}: not valid YAML{where}: {getattr(exc, 'problem', exc)}") from None
    if not isinstance(data, dict):
        raise ProblemError(f"{source}: expected a mapping of keys (name, model, object, plate, ...), got {type(data).__name__}")
    try:
        return Problem.model_validate(data)
    except ValidationError as exc:
        errs = exc.errors()
        first = _first(errs)
        line = _line_of(root, tuple(first["loc"]))
        where = f" (line {line})" if line else ""
        more = f" [and {len(errs) - 1} more]" if len(errs) > 1 else ""
        raise ProblemError(f"{source}{where}: {_describe(first)}{more}") from None


def load_problem(path: str | Path | None = None) -> Problem:
    """Load and validate a problem file; ``None`` loads the shipped paper problem."""
    p = Path(path) if path is not None else default_problem_path()
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise ProblemError(f"{p}: cannot read the problem file ({exc.strerror})") from None
    except UnicodeDecodeError:
        raise ProblemError(f"{p}: not a UTF-8 text file (a problem file is YAML text)") from None
    return parse_problem(text, str(p))
