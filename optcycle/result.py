"""The result of a design: a typed, versioned pydantic model with a stable JSON form (``cycle.json``).

Units are stated in the file (``units``): SI and radians (``theta`` rad, ``dtheta`` rad/s, ``X`` m,
times s, forces N); keys ending in ``_deg`` are degrees. Positions are world coordinates. Plots and
reports read this object or its file, never the NLP. The file also carries the whole validated
problem (key ``problem``), so a result can be re-simulated and reproduced from the file alone.
Reading a file validates it like a problem file: a wrong value gives one line naming the key path,
the value and what is allowed. The JSON Schema is :func:`json_schema` (shipped in ``docs/``).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import Field, StrictBool, ValidationError, field_validator, model_validator

from .feedback import FeedbackLaw, Integral
from .plates import FAMILIES, Plate
from .problem import STATE_NAMES, Problem, ProblemError
from .problem.describe import describe_validation_error
from .records import Robustness, RobustnessStats, Strict

VERSION = 2
"""The version of ``cycle.json`` this code writes and reads."""
UNITS = {"theta": "rad", "dtheta": "rad/s", "X": "m", "time": "s", "length": "m", "force": "N",
         "speed": "m/s", "accel": "m/s^2", "K": "parameter unit per (rad, rad/s, m)",
         "K_i": "parameter unit per (rad, m) of accumulated error", "angle_deg": "deg"}
MAX_GAIN_RATIO = 1.001
"""A gain may exceed its problem's bound (``feedback.max_correction / scale``) by this factor at most."""


class ResultError(ProblemError):
    """A result file that cannot be used; the message is one readable line."""


class Complex(Strict):
    re: float
    im: float

    def value(self) -> complex:
        return complex(self.re, self.im)


def complex_list(z: np.ndarray) -> list[Complex]:
    return [Complex(re=float(np.real(v)), im=float(np.imag(v))) for v in np.asarray(z)]


class IntegralOut(Strict):
    errors: list[Literal["theta", "dtheta", "X"]]
    K_i: list[list[float]] = Field(description="per rad and per m of accumulated error")


class FeedbackOut(Strict):
    """``p_k = p* + K (m_k - s*) + K_i z_k``, ``z_{k+1} = z_k + e_k`` (no ``K_i`` term without integral)."""

    parameters: list[str]
    state: list[str] = list(STATE_NAMES)
    K: list[list[float]] = Field(description="parameter units per (rad, rad/s, m)")
    integral: IntegralOut | None = None

    @model_validator(mode="after")
    def _shapes(self) -> "FeedbackOut":
        if self.state != list(STATE_NAMES):
            raise ValueError(f"state must be {list(STATE_NAMES)}")
        if len(self.K) != len(self.parameters) or any(len(r) != 3 for r in self.K):
            raise ValueError(f"K must be {len(self.parameters)} x 3 (one row per corrected parameter)")
        if self.integral is not None:
            Ki = self.integral.K_i
            if len(Ki) != len(self.parameters) or any(len(r) != len(self.integral.errors) for r in Ki):
                raise ValueError(f"integral.K_i must be {len(self.parameters)} x {len(self.integral.errors)}")
        return self


class CheckOut(Strict):
    """One validity check of the designed cycle: the value beside its limit."""

    name: str
    what: str
    value: float
    sense: Literal["<=", ">="]
    limit: float
    unit: str
    key: str
    ok: StrictBool
    binding: StrictBool


class BindingOut(Strict):
    """A constraint or bound active at the optimum (nonzero IPOPT multiplier, at its bound)."""

    name: str = Field(description="the NLP's constraint family or variable block")
    key: str = Field(description="the problem-file key that sets it ('' for a law of physics)")
    what: str


class InitialRun(Strict):
    """The run from the problem file's initial state (what the convergence figure shows beside the
    perturbed start)."""

    converged: StrictBool
    cycles: int
    stopped: str | None = None
    final_state: list[float] = Field(default_factory=list, description="theta rad, dtheta rad/s, X m (world)")
    final_distance: float | None = Field(default=None, description="scaled distance to the fixed point at the end")
    reaches: StrictBool | None = Field(
        default=None, description="whether the disk gets from the initial state to the designed cycle: it survives "
                                  "and has settled, or is closing in when the cycles end (within 1 % of its farthest "
                                  "distance, still shrinking quarter by quarter; a start-up a user must run); null in "
                                  "files written before this field")


class Verification(Strict):
    """The simulator's verdict on a design (docs/model.md section 6, "verified"); ``None`` where a quantity
    could not be computed (the verdict's failures say why)."""

    passed: StrictBool
    fixed_point_residual: float | None = None        # max |P(s*) - s*| over the designed components
    fd_multipliers: list[Complex] = []
    fd_monodromy: list[list[float]] = []
    monodromy_agreement: float | None = None         # |M_NLP - M_FD| / |M_FD| in scaled coordinates
    converged: StrictBool = False                    # the perturbed start converged at the predicted rate
    observed_rate: float | None = None               # contraction per cycle of the perturbed start
    predicted_rate: float | None = None              # the same fit of the linearisation M^k delta
    perturbation: list[float] = []                   # the perturbed start's offset from s* (rad, rad/s, m)
    min_normal_force: float | None = None            # N
    max_friction_ratio: float | None = None          # |f|/N where N >= n_min m g
    slip_window_s: float | None = None
    min_clearance: float | None = None               # m
    apex: float | None = None                        # m
    liftoff_gap_accel: float | None = None           # m/s^2
    drift: float | None = None                       # m per cycle of the orbit itself (zero for a cycle)
    plate_travel: float | None = None                # the stage's net travel per cycle at the fixed point, m
    stage_excursion: float | None = None             # the stage's largest distance from its start over the
                                                     # perturbed transient, m
    failures: list[str] = []
    warnings: list[str] = []
    checks: list[CheckOut] = []
    initial: InitialRun | None = None


JOINT_TEXT = "plate and gains together by the joint NLP ("
"""How a design's ``solver.start`` says that the joint NLP's design was kept (:attr:`Result.joint_design`)."""


class Result(Strict):
    """A designed, verified cycle (``cycle.json``)."""
    # Units (the docstring above is the JSON Schema's description, so they are said here): the stored fields
    # keep the file's units (``units``), ``fixed_point`` and ``target`` in rad, rad/s and m, while the problem
    # file and the command line use degrees. The accessors named ``_deg`` give degrees: ``theta_deg``,
    # ``fixed_point_deg`` (``theta_deg``, ``dtheta_degps``, ``X``: the keys of the problem file's ``initial:``)
    # and ``target_deg`` (``theta_deg``, ``X``: those of its ``target:``).

    version: Literal[2] = VERSION
    units: dict[str, str] = Field(default_factory=lambda: dict(UNITS))
    name: str
    model: Literal["paper", "rigid"]
    object: dict[str, float]
    plate: dict[str, float | str]
    feedback: FeedbackOut | None
    fixed_point: dict[str, float]
    target: dict[str, float]
    events: dict[str, float]
    plate_travel: float | None = None
    multipliers: list[Complex]
    spectral_radius: float = Field(ge=0)
    monodromy: list[list[float]]
    solver: dict[str, Any]
    verification: Verification
    objective: str
    bound: dict[str, float]
    active: list[BindingOut] = Field(default_factory=list,
                                     description="constraints and bounds active at the optimum, by problem-file key")
    robustness: Robustness | None = Field(default=None, description="the Monte-Carlo against the uncertainty set")
    problem: Problem

    @field_validator("object")
    @classmethod
    def _object(cls, v: dict[str, float]) -> dict[str, float]:
        for k in ("m", "r", "rc", "I", "g", "mu"):
            if k not in v:
                raise ValueError(f"missing '{k}'")
        if not (v["m"] > 0 and v["r"] > 0 and 0 <= v["rc"] < v["r"] and v["I"] > 0 and v["g"] > 0 and v["mu"] > 0):
            raise ValueError("needs m, r, I, g, mu > 0 and 0 <= rc < r")
        return v

    @model_validator(mode="after")
    def _consistent(self) -> "Result":
        fam = FAMILIES.get(str(self.plate.get("family", "quintic")))
        if fam is None:
            raise _at(("plate", "family"), f"plate.family = {self.plate.get('family')!r}: unknown plate family")
        for k in fam.names + ("y1",):
            if not isinstance(self.plate.get(k), float):
                raise _at(("plate", k), f"plate.{k} = {self.plate.get(k)!r}: a number is required")
        errors = fam.domain_errors({k: float(self.plate[k]) for k in fam.names})
        if errors:
            raise _at(("plate",), "plate: " + "; ".join(errors))
        for k in STATE_NAMES:
            if k not in self.fixed_point:
                raise _at(("fixed_point", k), f"missing key 'fixed_point.{k}'")
        if not abs(self.fixed_point["theta"]) < math.pi / 2:
            raise _at(("fixed_point", "theta"), f"fixed_point.theta = {self.fixed_point['theta']!r}: must be in "
                                                "(-pi/2, pi/2) rad")
        for k in ("theta", "X"):
            if k not in self.target:
                raise _at(("target", k), f"missing key 'target.{k}'")
        for k in ("t_liftoff", "t_flight", "dt3"):
            if not self.events.get(k, 0.0) > 0:
                raise _at(("events", k), f"events.{k} = {self.events.get(k)!r}: must be a positive time, s")
        n = 3
        if len(self.monodromy) < 2 or any(len(r) != len(self.monodromy) for r in self.monodromy):
            raise _at(("monodromy",), "monodromy: must be a square matrix")
        if self.feedback is not None:
            n = 3 + (len(self.feedback.integral.errors) if self.feedback.integral else 0)
            self._check_gains()
        if len(self.monodromy) != n:
            raise _at(("monodromy",), f"monodromy: must be {n} x {n} for this feedback")
        return self

    def _check_gains(self) -> None:
        fb = self.feedback
        assert fb is not None
        if self.problem.feedback is None:
            return
        scales = np.array(self.problem.design.scales.vector())
        kmax = self.problem.feedback.max_correction * MAX_GAIN_RATIO
        for i, row in enumerate(fb.K):
            for j, k in enumerate(row):
                if abs(k) * scales[j] > kmax:
                    raise _at(("feedback", "K", i, j), f"feedback.K[{i}][{j}] = {k!r}: beyond the problem's gain bound "
                                                        f"feedback.max_correction / scale = {kmax / scales[j]:.4g}")

    # --- accessors -------------------------------------------------------------------------
    @property
    def theta_deg(self) -> float:
        """The designed landing inclination theta* at the fixed point, deg (the target's, to the solver's
        tolerance); ``fixed_point["theta"]`` is the same in rad."""
        return math.degrees(self.fixed_point["theta"])

    @property
    def fixed_point_deg(self) -> dict[str, float]:
        """The fixed point in the problem file's units: ``theta_deg`` (deg), ``dtheta_degps`` (deg/s), ``X`` (m,
        world coordinates); ``fixed_point`` holds it in rad, rad/s, m."""
        fp = self.fixed_point
        return {"theta_deg": math.degrees(fp["theta"]), "dtheta_degps": math.degrees(fp["dtheta"]), "X": fp["X"]}

    @property
    def target_deg(self) -> dict[str, float]:
        """The commanded target as the problem file's ``target:`` says it: ``theta_deg`` (deg), ``X`` (m);
        ``target`` holds ``theta`` in rad."""
        return {"theta_deg": math.degrees(self.target["theta"]), "X": self.target["X"]}

    @property
    def origin(self) -> float:
        """The target position: the origin of the section coordinates the internals use, m."""
        return float(self.target["X"])

    def plate_params(self) -> Plate:
        fam = FAMILIES[str(self.plate.get("family", "quintic"))]
        return Plate(fam, {k: float(self.plate[k]) for k in fam.names})

    def s_star(self) -> np.ndarray:
        """The fixed point, world coordinates (rad, rad/s, m)."""
        return np.array([self.fixed_point[k] for k in STATE_NAMES])

    def s_star_rel(self) -> np.ndarray:
        """The fixed point relative to the target position."""
        return self.s_star() - np.array([0.0, 0.0, self.origin])

    @property
    def joint_design(self) -> bool:
        """Whether the design is the joint robust NLP's (docs/model.md section 9): its friction cones hold
        ``mu - 3 sd`` of each copy and phase, not ``design.friction_margin``'s ``(1 - margin) mu``."""
        return JOINT_TEXT in str(self.solver.get("start", ""))

    def feedback_law(self) -> FeedbackLaw | None:
        """The law in section coordinates relative to the target (translation invariant, so ``K`` is the same)."""
        if self.feedback is None:
            return None
        fb = self.feedback
        integral = None if fb.integral is None else Integral(tuple(fb.integral.errors), np.array(fb.integral.K_i))
        return FeedbackLaw(tuple(fb.parameters), np.array(fb.K, float), self.s_star_rel(), self.plate_params(), integral)

    def problem_spec(self) -> Problem:
        return self.problem

    @property
    def passed(self) -> bool:
        """Verified by the simulator, and (where the problem declares an uncertainty set and the Monte-Carlo
        ran) meeting its goals."""
        return self.verification.passed and (self.robustness is None or self.robustness.passed)

    def multiplier_array(self) -> np.ndarray:
        return np.array([z.value() for z in self.multipliers])

    # --- JSON -------------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        return self.model_dump(mode="json")

    @classmethod
    def from_dict(cls, data: Any, source: str = "<dict>") -> "Result":
        """Validate a result's JSON form; raise :class:`ResultError` with one line."""
        if not isinstance(data, dict):
            raise ResultError(f"{source}: not an optcycle result: expected a JSON object, got {type(data).__name__}")
        return validated(cls, data, source, data.get("version", data.get("schema_version")), VERSION, "cycle.json",
                         " (re-run `optcycle solve` to write one)")

    def save(self, path: str | Path) -> Path:
        """Write atomically: a half-written ``cycle.json`` never exists."""
        return write_json_atomic(path, self.to_dict())


def validated(cls: Any, data: dict, source: str, version: Any, expected: int, name: str, hint: str = "") -> Any:
    """The output file model ``cls`` of ``data``, whose version must be ``expected``; :class:`ResultError` with one
    line (``source``: the file) otherwise."""
    if version != expected:
        raise ResultError(f"{source}: version = {version!r}: this optcycle reads {name} version {expected}{hint}")
    try:
        return cls.model_validate(data)
    except ValidationError as exc:
        raise ResultError(f"{source}: {describe_validation_error(exc, cls)}") from None


def _at(path: tuple, message: str) -> ValueError:
    from .problem.schema import KeyPathError
    return KeyPathError(tuple(str(p) for p in path), message)


def write_json_atomic(path: str | Path, data: Any) -> Path:
    """Write JSON to ``path`` through a temporary file and a rename (:mod:`optcycle.files`)."""
    from .files import write_json
    return write_json(path, data)


def load_result(path: str | Path, data: Any = None) -> Result:
    """Read and validate ``cycle.json``; raise :class:`ResultError` with one line naming the cause. ``data``: its
    JSON already read (:func:`result_data`), validated without reading the file again."""
    return Result.from_dict(read_json(path, "result", "cycle.json") if data is None else data, str(path))


def result_data(path: str | Path | None) -> Any:
    """The JSON of ``path`` when it is a result file (a ``.json`` file holding a ``fixed_point``), else ``None``
    (a problem file, or nothing a result reader can parse: the problem reader then says why). Read once, for the
    verbs that take either."""
    if path is None or not str(path).endswith(".json") or not Path(path).is_file():
        return None
    try:
        data = read_json(path, "result", "cycle.json")
    except ResultError:
        return None
    return data if isinstance(data, dict) and "fixed_point" in data else None


def read_json(path: str | Path, what: str, name: str, error: type[Exception] = ResultError) -> Any:
    """The JSON of an output file (``what``: "result", named ``name``: "cycle.json"), strictly (no NaN); raise
    ``error`` (:class:`ResultError`) with one line for a folder, an unreadable, empty or non-JSON file. The one
    reader of result, transition and range files."""
    p = Path(path)
    if p.is_dir():
        raise error(f"{p}: is a directory, not a {what} file ({name})")
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise error(f"{p}: cannot read the {what} file ({exc.strerror or exc})") from None
    except UnicodeDecodeError:
        raise error(f"{p}: not a UTF-8 text file (a {what} is JSON)") from None
    if not text.strip():
        raise error(f"{p}: empty file, not an optcycle {what} ({name})")
    try:
        return json.loads(text, parse_constant=_no_constant)
    except json.JSONDecodeError as exc:
        raise error(f"{p}: not valid JSON (line {exc.lineno}): {exc.msg}") from None
    except ValueError as exc:
        raise error(f"{p}: {exc}") from None


def _no_constant(name: str) -> Any:
    raise ValueError(f"{name} is not a number a result may hold (NaN and infinities are rejected)")


def json_schema() -> dict[str, Any]:
    """The JSON Schema of ``cycle.json``, generated from :class:`Result`."""
    return Result.model_json_schema(mode="serialization")


__all__ = ["BindingOut", "CheckOut", "InitialRun", "Robustness", "RobustnessStats", "Complex", "FeedbackOut", "IntegralOut", "Result", "ResultError", "UNITS", "VERSION",
           "Verification", "complex_list", "json_schema", "load_result", "read_json", "validated",
           "write_json_atomic"]
