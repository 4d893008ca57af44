"""The problem-file schema: the root :class:`Problem` (docs/model.md sections 1, 6), its sections (:mod:`.sections`,
re-exported here) and the rules across sections that make every solve fail: implausible SI sizes (a radius
typed in centimetres) unless the file confirms them under ``confirm_unusual``, a target beyond the landing
limit, limits that cannot lift the disk off. Each error names the problem-file key.

Unknown keys are rejected; :mod:`.describe` turns validation errors into one line, :mod:`.load` reads files
and :mod:`.advice` warns about what is allowed but probably not meant.
"""

from __future__ import annotations

import math
from typing import Any, Iterator, Literal

from pydantic import BaseModel, Field, ValidationError, model_validator

from ..plates import FAMILIES, PEAK_ACCEL, PEAK_JERK, Plate, PlateFamily
from .describe import describe_validation_error
from .sections import (DesignSpec, DiscretisationSpec, FeedbackSpec, Frozen, IntegralSpec, Interval, JitterSpec,
                       KeyPathError, LimitsSpec, MonteCarloSpec, NoiseSpec, OBJECTIVE_NAMES, ObjectSpec, PLATE_MODELS,
                       PhaseGrid, PlateBase, PlateSpec, ProblemError, STATE_NAMES, STATE_UNITS, ScalesSpec,
                       SimulationSpec, StageSpec, StateSpec, TargetSpec, UncertaintySpec)   # the schema's too: re-exported


class Problem(Frozen):
    """A whole problem file."""

    name: str = Field(pattern=r"^[A-Za-z0-9_.-]+$", description="used for the results folder")
    model: Literal["paper", "rigid"] = "paper"
    object: ObjectSpec
    plate: PlateSpec
    bounds: dict[str, Interval] = Field(
        default_factory=dict, description="design bounds [min, max] of plate parameters; one left out stays fixed")
    limits: LimitsSpec = LimitsSpec()
    initial: StateSpec = StateSpec()
    target: TargetSpec
    feedback: FeedbackSpec | None = None
    stage: StageSpec = StageSpec()
    uncertainty: UncertaintySpec | None = None
    design: DesignSpec = DesignSpec()
    discretisation: DiscretisationSpec = DiscretisationSpec()
    simulation: SimulationSpec = SimulationSpec()
    confirm_unusual: tuple[str, ...] = Field(
        default=(), description="keys whose values lie outside the plausible range of SI sizes on purpose (e.g. "
                                "[object.r] for a 2 m disk); any other implausible size is an error, most often a "
                                "unit mistake (r: 6 meaning 6 cm)")

    @model_validator(mode="before")
    @classmethod
    def _default_family(cls, data: Any) -> Any:
        if isinstance(data, dict) and isinstance(data.get("plate"), dict) and "family" not in data["plate"]:
            data = {**data, "plate": {"family": "quintic", **data["plate"]}}
        return data

    @model_validator(mode="after")
    def _names_of_the_family(self) -> "Problem":
        fam = self.plate_family
        for k, b in self.bounds.items():
            if k not in fam.names:
                raise KeyPathError(("bounds", k), f"unknown key 'bounds.{k}' for plate family '{fam.name}'; "
                                                   f"allowed here: {', '.join(fam.names)}")
            if not b[0] < b[1]:
                raise KeyPathError(("bounds", k), f"bounds.{k} = {list(b)}: need min < max")
        if self.feedback is not None:
            for k in self.feedback.parameters:
                if k not in fam.names or k == "alpha":
                    allowed = [n for n in fam.names if n != "alpha"]
                    raise KeyPathError(("feedback", "parameters"),
                                       f"feedback.parameters names '{k}', not a correctable parameter of plate family "
                                       f"'{fam.name}'; allowed: {', '.join(allowed)}")
        for path, message in errors(self):
            raise KeyPathError(path, message)
        return self

    @property
    def plate_family(self) -> PlateFamily:
        return FAMILIES[self.plate.family]

    def plate_motion(self) -> Plate:
        """The problem's own plate motion (``plate:``): the design's start, or the fixed motion where there are no
        bounds."""
        return Plate(self.plate_family, self.plate.values())

    def free_parameters(self) -> tuple[str, ...]:
        """Plate parameters with design bounds, in the family's order."""
        return tuple(k for k in self.plate_family.names if k in self.bounds)

    def structure(self) -> dict[str, Any]:
        """What a built NLP bakes into its expressions and its solver, so that a view for another problem (``view``)
        must share it: the model, the object's physics (its friction is a parameter), the plate family, the feedback's
        parameters and integral action, the stage, the uncertainty set (its goals and the Monte-Carlo's size apart),
        the design settings (the regularisation weights and the friction margin are parameters, the multistarts the
        designer's), the normal force below which the friction cone is not checked and which limits are declared,
        and the discretisation. The limits' values, bounds, plate values, the gain bound, target and initial state
        are not in it."""
        d = self.model_dump(mode="json")
        obj = {k: v for k, v in d["object"].items() if k != "mu"}
        fb = None if d["feedback"] is None else {k: v for k, v in d["feedback"].items() if k != "max_correction"}
        unc = d["uncertainty"]
        if unc is not None:
            unc = {**{k: v for k, v in unc.items() if k != "goals"},
                   "monte_carlo": {"transient": unc["monte_carlo"]["transient"]}}
        design = {k: v for k, v in d["design"].items() if k not in PARAMETRIC_DESIGN}
        limits = {"n_min": d["limits"]["n_min"], "declared": sorted(k for k, v in d["limits"].items() if v is not None)}
        return {"model": d["model"], "object": obj, "plate.family": d["plate"]["family"], "feedback": fb,
                "stage": d["stage"], "uncertainty": unc, "design": design, "limits": limits,
                "discretisation": d["discretisation"]}

    def same_structure(self, other: "Problem") -> None:
        """Raise ``ValueError`` naming the sections of :meth:`structure` in which ``other`` differs from this one."""
        mine, theirs = self.structure(), other.structure()
        differ = [k for k in mine if mine[k] != theirs[k]]
        if differ:
            raise ValueError(f"problem '{other.name}' differs from '{self.name}' in {', '.join(differ)}: these are built "
                             "into the NLP's expressions, so it needs an NLP of its own (rebuilt), not a view")

    def with_changes(self, **changes: Any) -> "Problem":
        """A copy with top-level fields replaced, validated again (:class:`ProblemError` if invalid)."""
        data = self.model_dump()
        data.update({k: (v.model_dump() if isinstance(v, BaseModel) else v) for k, v in changes.items()})
        try:
            return Problem.model_validate(data)
        except ValidationError as exc:
            raise ProblemError(describe_validation_error(exc, Problem)) from None


PARAMETRIC_DESIGN = ("nonnormality", "gain_weight", "friction_margin", "multistarts")
"""Design settings an NLP takes as parameters (the weights; the friction margin through the enforced ``mu``) or that
only the designer reads (the multistarts): a view may change them (:meth:`Problem.structure`)."""


# --- the rules across sections (Problem._names_of_the_family raises the first) ---------------------------

PLAUSIBLE = {
    # key: (low, high, unit, what it is)
    "object.m": (1e-3, 50.0, "kg", "the disk's mass"),
    "object.r": (1e-3, 1.0, "m", "the disk's radius"),
    "object.mu": (0.05, 2.0, "", "a friction coefficient"),
    "object.g": (1.0, 30.0, "m/s^2", "gravity"),
    "limits.speed": (0.01, 100.0, "m/s", "a stage's speed limit"),
    "limits.accel": (1.0, 1e5, "m/s^2", "a stage's acceleration limit"),
    "limits.jerk": (10.0, 1e7, "m/s^3", "a stage's jerk limit"),
    "limits.stroke": (1e-3, 10.0, "m", "a stage's stroke"),
    "limits.apex": (1e-3, 20.0, "m", "a flight height"),
}
"""Ranges outside which an SI value is probably a unit mistake."""
UNIT_HINTS = {"m": (("cm", 100.0), ("mm", 1000.0)), "kg": (("g", 1000.0),), "s": (("ms", 1000.0),)}
DURATION_RANGE = (1e-3, 5.0)
STROKE_MAX = 1.0


def _value(problem: Problem, key: str) -> float | None:
    """The key's value (SI), ``None`` for an optional key the file leaves out (``limits.jerk``)."""
    obj = problem
    for part in key.split("."):
        obj = getattr(obj, part)
    return None if obj is None else float(obj)  # type: ignore[arg-type]


def _hint(value: float, unit: str, low: float, high: float) -> str:
    for name, factor in UNIT_HINTS.get(unit, ()):
        if low <= value / factor <= high:
            return f"; if you meant {value:g} {name}, write {value / factor:g}"
    return ""


def plausibility(problem: Problem) -> Iterator[tuple[str, str]]:
    """Values outside the plausible range for SI units, as (key, message) with the likely unit mistake named."""
    for key, (low, high, unit, what) in PLAUSIBLE.items():
        v = _value(problem, key)
        if v is not None and not low <= v <= high:
            u = f" {unit}" if unit else ""
            yield key, (f"{key} = {v:g}{u} is outside the plausible range of {what} ({low:g} to {high:g}{u}; the file "
                        f"is in SI units){_hint(v, unit, low, high)}")
    ob = problem.object
    if ob.I is not None:
        ratio = ob.I / (ob.m * ob.r**2)
        if not 0.05 <= ratio <= 2.0:
            yield "object.I", (f"object.I = {ob.I:g} kg m^2 is {ratio:.3g} m r^2; a disk about its centre of mass has "
                               "about 0.5 m r^2 (check the unit: kg m^2)")
    fam = problem.plate_family
    units = fam.units()
    for k, v in problem.plate.values().items():
        if units[k] == "s" and not DURATION_RANGE[0] <= v <= DURATION_RANGE[1]:
            yield f"plate.{k}", (f"plate.{k} = {v:g} s is outside the plausible range of a plate motion's duration "
                                 f"({DURATION_RANGE[0]:g} to {DURATION_RANGE[1]:g} s){_hint(v, 's', *DURATION_RANGE)}")
        elif units[k] == "m" and abs(v) > STROKE_MAX:
            yield f"plate.{k}", (f"plate.{k} = {v:g} m is a stroke of more than {STROKE_MAX:g} m"
                                 f"{_hint(abs(v), 'm', 0.0, STROKE_MAX)}")


def checked_keys(problem: Problem) -> list[str]:
    """The keys :func:`plausibility` judges: those ``confirm_unusual`` may name."""
    return list(PLAUSIBLE) + ["object.I"] + [f"plate.{k}" for k in problem.plate_family.names]


def unit_errors(problem: Problem) -> Iterator[tuple[tuple[str, ...], str]]:
    """Implausible SI sizes (probably a unit mistake: ``r: 6`` meaning 6 cm) are errors unless the file lists
    the key under ``confirm_unusual``: a solve of a 6 m disk runs minutes and fails."""
    allowed = checked_keys(problem)
    for i, key in enumerate(problem.confirm_unusual):
        if key not in allowed:
            yield ("confirm_unusual", str(i)), (f"confirm_unusual names '{key}', not a key whose size is checked; "
                                                f"allowed: {', '.join(allowed)}")
    for key, message in plausibility(problem):
        if key not in problem.confirm_unusual:
            yield tuple(key.split(".")), (f"{message}; if the value is meant, add `confirm_unusual: [{key}]` to "
                                          "the file")


def liftoff_errors(problem: Problem) -> Iterator[tuple[tuple[str, str], str]]:
    """A hop lifts off only when the plate decelerates downwards faster than g (paper model exactly; the
    rigid model's spin terms are not counted on). Can the limits and bounds allow that at all?"""
    g = problem.object.g
    lim = problem.limits
    if lim.accel <= g:
        yield ("limits", "accel"), (f"limits.accel = {lim.accel:g} m/s^2 cannot lift the disk off: a hop lifts off only when the plate "
               f"decelerates faster than g = {g:g} m/s^2; raise limits.accel above {g:g}")
        return
    if problem.plate_family.name not in ("quintic", "via"):
        return
    pv = problem.plate.values()
    dy = problem.bounds.get("dy2", (pv["dy2"], pv["dy2"]))[1]
    dt = problem.bounds.get("dt2", (pv["dt2"], pv["dt2"]))[0]
    best = PEAK_ACCEL * dy / dt**2
    bounded = "dy2" in problem.bounds or "dt2" in problem.bounds
    src = "bounds.dy2 / bounds.dt2" if bounded else "plate.dy2 / plate.dt2"
    if best <= g:
        yield ("bounds" if bounded else "plate", "dy2"), (f"the hop cannot lift off: its largest deceleration within {src} is 5.77 dy2/dt2^2 = {best:.3g} m/s^2 "
               f"<= g = {g:g} m/s^2 (allow a larger rise dy2 or a shorter hop dt2)")
    if lim.jerk is None:
        return
    # the hop is a straight quintic: |jerk| peaks at 60 D/T^3 >= 60 dy2/dt2^3, and its vertical deceleration is at
    # most 5.77 dy2/dt2^2 = (5.77/60) dt2 * 60 dy2/dt2^3 <= 0.0962 dt2 limits.jerk
    dy_min = problem.bounds.get("dy2", (pv["dy2"], pv["dy2"]))[0]
    dt_max = problem.bounds.get("dt2", (pv["dt2"], pv["dt2"]))[1]
    least = PEAK_JERK * dy_min / dt_max**3
    if least > lim.jerk:
        yield ("limits", "jerk"), (f"limits.jerk = {lim.jerk:g} m/s^3 is below the least hop jerk within {src}, "
                                   f"60 dy2/dt2^3 = {least:.4g} m/s^3 at dy2 = {dy_min:g} m, dt2 = {dt_max:g} s (a "
                                   "quintic's jerk peaks at its ends); allow a smaller rise dy2 or a longer hop dt2")
    elif PEAK_ACCEL / PEAK_JERK * lim.jerk * dt_max <= g:
        yield ("limits", "jerk"), (f"limits.jerk = {lim.jerk:g} m/s^3 cannot lift the disk off: a hop of dt2 <= "
                                   f"{dt_max:g} s within it decelerates at most (5.77/60) dt2 limits.jerk = "
                                   f"{PEAK_ACCEL / PEAK_JERK * lim.jerk * dt_max:.3g} m/s^2 <= g = {g:g} m/s^2; allow "
                                   "a longer hop dt2")


def target_errors(problem: Problem) -> Iterator[tuple[tuple[str, str], str]]:
    th, th_max = problem.target.theta_deg, problem.limits.max_landing_deg
    if abs(th) > th_max:
        yield ("target", "theta_deg"), (f"target.theta_deg = {th:g} deg is beyond limits.max_landing_deg = {th_max:g} deg: the disk lands at "
               f"theta*, and the collision map needs |theta| < 90 deg with a margin for perturbed landings; nearest "
               f"admissible target {math.copysign(th_max, th):g} deg (or raise limits.max_landing_deg, below 90)")


def errors(problem: Problem) -> list[tuple[tuple[str, str], str]]:
    """Why every solve of this problem would fail, as (key path, message); empty when none is known."""
    return list(unit_errors(problem)) + list(target_errors(problem)) + list(liftoff_errors(problem))


__all__ = ["checked_keys", "DesignSpec", "DiscretisationSpec", "errors", "FeedbackSpec", "Frozen", "IntegralSpec",
           "Interval", "JitterSpec", "KeyPathError", "LimitsSpec", "MonteCarloSpec", "NoiseSpec", "OBJECTIVE_NAMES",
           "ObjectSpec", "PhaseGrid", "PLATE_MODELS", "PlateBase", "PlateSpec", "plausibility", "PLAUSIBLE",
           "Problem", "ProblemError", "ScalesSpec", "SimulationSpec", "StageSpec", "STATE_NAMES", "STATE_UNITS",
           "StateSpec", "TargetSpec", "UncertaintySpec", "unit_errors"]
