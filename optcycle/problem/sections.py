"""The problem file's sections: frozen pydantic models, one per section (docs/model.md sections 1, 6), the
error types of the problem layer and the names the sections accept. The root, :class:`~.schema.Problem`,
and its rules across sections are in :mod:`.schema`, which re-exports all of these.

Units are SI (kg, m, s, N) except angles, which are in degrees in the file (keys ending in
``_deg`` / ``_degps``); the ``theta`` / ``vector()`` accessors give radians for the internals.
"""

from __future__ import annotations

import itertools
import math
from typing import Annotated, Any, Literal, Union

from pydantic import (BaseModel, ConfigDict, Field, StrictBool, StrictFloat, StrictInt, create_model, field_validator,
                      model_validator)

from ..plates import FAMILIES, PlateFamily

STATE_NAMES: tuple[str, ...] = ("theta", "dtheta", "X")
"""The Poincare-section state just after a landing: rad, rad/s, m."""
STATE_UNITS: tuple[str, ...] = ("rad", "rad/s", "m")
OBJECTIVE_NAMES: tuple[str, ...] = ("jury", "smoothed", "bound")
"""What ``design.objective`` accepts: the stability objectives :mod:`optcycle.optimize.objectives` implements (its
registry ``OBJECTIVES`` has one entry for each, in this order; tests/test_objectives.py checks). Named here so that
the schema does not import the design layer."""


class ProblemError(ValueError):
    """A problem (or result) file that cannot be used; the message is one readable line."""


class KeyPathError(ValueError):
    """A validator's error about a key deeper than the validated model (reported at that key)."""

    def __init__(self, path: tuple[str, ...], message: str) -> None:
        super().__init__(message)
        self.path = path


class Frozen(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class ObjectSpec(Frozen):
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


class PlateBase(Frozen):
    """What every family's ``plate`` section offers."""

    family: str

    @property
    def plate_family(self) -> PlateFamily:
        return FAMILIES[self.family]

    def values(self) -> dict[str, float]:
        """The family's parameters, in its order (SI units)."""
        return {k: getattr(self, k) for k in self.plate_family.names}


def _plate_model(fam: PlateFamily) -> type[PlateBase]:
    """The ``plate`` section of one family: its parameters (SI), the section height and the stage start."""
    fields: dict[str, Any] = {"family": (Literal[fam.name], fam.name)}   # type: ignore[valid-type]
    for prm in fam.params:
        kw: dict[str, Any] = {"description": f"{prm.description}, {prm.unit}"}
        if prm.positive:
            kw["gt"] = 0
        fields[prm.name] = (StrictFloat, Field(0.0, **kw) if prm.name == "alpha" else Field(**kw))
    fields["y1"] = (StrictFloat, Field(0.7, description="plate height at the Poincare section, m"))
    fields["X0"] = (StrictFloat, Field(0.0, description="stage's initial horizontal position, m"))
    return create_model(f"Plate_{fam.name}", __base__=PlateBase, __doc__=f"plate family {fam.name}: {fam.description}",
                        **fields)


PLATE_MODELS = {name: _plate_model(f) for name, f in FAMILIES.items()}
PlateSpec = Annotated[Union[tuple(PLATE_MODELS.values())], Field(discriminator="family")]   # type: ignore[valid-type]

Interval = tuple[StrictFloat, StrictFloat]


class LimitsSpec(Frozen):
    """What the plate and the orbit may do (docs/model.md section 6). SI units."""

    stroke: StrictFloat = Field(default=0.3, gt=0, description="largest horizontal travel of one plate motion, m")
    speed: StrictFloat = Field(default=4.0, gt=0, description="largest plate speed, m/s")
    accel: StrictFloat = Field(default=400.0, gt=0, description="largest plate acceleration, m/s^2")
    jerk: StrictFloat | None = Field(
        default=None, gt=0, exclude_if=lambda v: v is None,
        description="largest plate jerk |(jx, jy)|, m/s^3, in every segment and at its ends; absent: no jerk limit "
                    "(and no key in a dump: a problem, and the result files that carry it, read as before it existed)")
    apex: StrictFloat = Field(default=1.0, gt=0, description="largest flight height of the disk's lowest point above y1, m")
    n_min: StrictFloat = Field(default=0.05, gt=0, lt=1, description="friction cone checked where N >= n_min m g")
    max_landing_deg: StrictFloat = Field(
        default=80.0, gt=0, lt=90,
        description="largest landing inclination, deg: the collision map needs |theta| < 90 deg, and perturbed "
                    "cycles must land inside that domain too")


class StateSpec(Frozen):
    """A section state: inclination and its rate in degrees, contact position in metres."""

    theta_deg: StrictFloat = Field(default=0.0, gt=-90, lt=90, description="inclination, deg, in (-90, 90)")
    dtheta_degps: StrictFloat = Field(default=0.0, description="inclination rate, deg/s")
    X: StrictFloat = Field(default=0.0, description="contact point position, m")

    def vector(self) -> tuple[float, float, float]:
        return (math.radians(self.theta_deg), math.radians(self.dtheta_degps), self.X)


class TargetSpec(Frozen):
    theta_deg: StrictFloat = Field(gt=-90, lt=90, description="commanded inclination, deg, in (-90, 90)")
    X: StrictFloat = Field(default=0.0, description="commanded position of the contact point, m")

    @property
    def theta(self) -> float:
        return math.radians(self.theta_deg)


class IntegralSpec(Frozen):
    """Integral action: z_{k+1} = z_k + e_k on the measured errors of the named states against the target."""

    errors: tuple[Literal["theta", "X"], ...] = ("theta", "X")

    @field_validator("errors")
    @classmethod
    def _nonempty_unique(cls, v: tuple[str, ...]) -> tuple[str, ...]:
        if not v or len(set(v)) != len(v):
            raise ValueError("name each integrated state once (theta, X)")
        return v


class FeedbackSpec(Frozen):
    """Event feedback p_k = p* + K (m_k - s*) + K_i z_k on the named plate parameters (m_k measured)."""

    parameters: tuple[str, ...] = ("dx1", "dx2")
    max_correction: StrictFloat = Field(
        default=0.02, gt=0,
        description="bound on |K_ij| * scale_j (and |K_i,ij| * scale_j): correction of parameter i (m or s) per "
                    "unit scaled error of state j")
    integral: IntegralSpec | None = Field(
        default=None, description="integral action on the errors of theta and X (zero steady-state error under "
                                  "parameter error); null for proportional feedback only")

    @model_validator(mode="after")
    def _enough_parameters(self) -> "FeedbackSpec":
        if self.integral is not None and len(self.integral.errors) > len(self.parameters):
            raise ValueError(f"integral action on {len(self.integral.errors)} errors needs at least as many corrected "
                             f"parameters (feedback.parameters has {len(self.parameters)})")
        return self

    @field_validator("parameters")
    @classmethod
    def _nonempty_unique(cls, v: tuple[str, ...]) -> tuple[str, ...]:
        if not v:
            raise ValueError("list at least one plate parameter, or write `feedback: null` for open loop")
        if len(set(v)) != len(v):
            raise ValueError(f"{list(v)} names a parameter twice")
        return v


class StageSpec(Frozen):
    """The stage that carries the plate: its net travel per cycle and its return."""

    closed: StrictBool = Field(default=True, description="net horizontal travel zero at the fixed point (a "
                                                         "constraint; alpha is free for it)")
    recentre: StrictBool = Field(default=True, description="each cycle's return brings the stage back to where it "
                                                           "started (the stage knows its position): no random walk")


class _StateSizes(Frozen):
    """Sizes of the section state given per component as ``theta_deg``, ``dtheta_degps``, ``X`` (m)."""

    def vector(self) -> tuple[float, float, float]:
        """The sizes in rad, rad/s, m."""
        return (math.radians(self.theta_deg), math.radians(self.dtheta_degps), self.X)


class NoiseSpec(_StateSizes):
    """Sensing noise of the measured section state, 1 sigma."""

    theta_deg: StrictFloat = Field(default=0.0, ge=0)
    dtheta_degps: StrictFloat = Field(default=0.0, ge=0)
    X: StrictFloat = Field(default=0.0, ge=0, description="m")


class JitterSpec(Frozen):
    """Timing jitter of the plate's durations, 1 sigma, s."""

    dt1: StrictFloat = Field(default=0.0, ge=0)
    dt2: StrictFloat = Field(default=0.0, ge=0)


class MonteCarloSpec(Frozen):
    """The Monte-Carlo check that judges a design under the uncertainty set."""

    runs: StrictInt = Field(default=10, ge=1, le=10000)
    cycles: StrictInt = Field(default=60, ge=2, le=100000)
    transient: StrictInt = Field(default=30, ge=0, description="cycles before errors are counted")
    seed: StrictInt = Field(default=0, ge=0)

    @model_validator(mode="after")
    def _transient_inside(self) -> "MonteCarloSpec":
        if self.transient >= self.cycles:
            raise ValueError(f"transient = {self.transient} must be smaller than cycles = {self.cycles}")
        return self


class GoalsSpec(Frozen):
    """What a robust design must show in its Monte-Carlo (docs/model.md section 8)."""

    survival: StrictFloat = Field(default=0.975, ge=0, le=1, description="share of runs surviving every cycle")
    slip: StrictFloat = Field(default=0.01, ge=0, le=1, description="largest share of cycles that slip")
    theta_err_deg: StrictFloat = Field(default=0.5, gt=0, description="largest median |theta - target| after "
                                                                       "the transient, deg")
    X_err: StrictFloat = Field(default=0.002, gt=0, description="largest median |X - target| after the transient, m")
    excursion: StrictFloat = Field(default=0.15, gt=0, description="largest distance of the stage from its start, m")
    limits: StrictFloat = Field(default=0.01, ge=0, le=1, description="largest share of cycles in which the corrected "
                                                                      "plate breaks a hardware limit (any limits.* "
                                                                      "key: accel, speed, stroke, apex, ...)")


UNCERTAIN = ("rc", "I", "r")
"""The object's parameters an uncertainty set may perturb (relative errors)."""


class UncertaintySpec(Frozen):
    """What a real machine differs by: relative parameter errors (uniform within +-), a range of mu, the models
    that must hold, sensing noise and timing jitter; and the Monte-Carlo that judges a design against them."""

    rc: StrictFloat = Field(default=0.0, ge=0, lt=1, description="relative error of rc (uniform within +-)")
    I: StrictFloat = Field(default=0.0, ge=0, lt=1, description="relative error of I")
    r: StrictFloat = Field(default=0.0, ge=0, lt=1, description="relative error of r")
    mu: Interval | None = Field(default=None, description="range of the friction coefficient (default: object.mu)")
    models: tuple[Literal["paper", "rigid"], ...] = Field(default=(), description="models that must hold (default: "
                                                                                  "the problem's model)")
    noise: NoiseSpec = NoiseSpec()
    jitter: JitterSpec = JitterSpec()
    monte_carlo: MonteCarloSpec = MonteCarloSpec()
    goals: GoalsSpec = GoalsSpec()

    @field_validator("mu")
    @classmethod
    def _mu_range(cls, v):
        if v is not None and not 0 < v[0] <= v[1]:
            raise ValueError(f"mu = {list(v)}: need 0 < min <= max")
        return v

    def lowest_mu(self, mu: float) -> float:
        """The friction coefficient at the set's low end (``mu``, the object's, when the set declares none)."""
        return mu if self.mu is None else self.mu[0]

    def corners(self) -> list[dict[str, float]]:
        """The set's corners: every sign of each declared relative error (``rc``, ``I``, ``r`` in that order, the
        first varying slowest), each as ``{parameter: signed relative error}`` of the declared ones; none when
        none is declared. The robust NLP's scenario copies and the Monte-Carlo's corner runs are these."""
        declared = [k for k in UNCERTAIN if getattr(self, k) > 0]
        return [{k: sign * getattr(self, k) for k, sign in zip(declared, signs)}
                for signs in itertools.product((-1.0, 1.0), repeat=len(declared))] if declared else []


class ScalesSpec(_StateSizes):
    """Typical sizes of state errors: they scale the monodromy for the non-normality and gain terms."""

    theta_deg: StrictFloat = Field(default=2.0, gt=0)
    dtheta_degps: StrictFloat = Field(default=60.0, gt=0)
    X: StrictFloat = Field(default=0.002, gt=0, description="m")


class DesignSpec(Frozen):
    """The stability objective and the solver (docs/model.md section 6)."""

    objective: str = Field(default="jury", description="stability objective: jury | smoothed | bound")
    margin: StrictFloat = Field(default=1e-3, gt=0, lt=0.5, description="strictness of the Jury / Schur-Cohn inequalities")
    rho_max: StrictFloat = Field(default=0.5, gt=0, description="spectral-radius bound: for objective 'bound', and for the "
                                 "gains of a robust design, every copy's closed-loop radius certified below it")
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
    defect_weight: StrictFloat = Field(
        default=0.0, ge=0, description="robust designs: weight of each scenario's first-cycle defect from the nominal "
                                       "fixed point with the nominal plate (per 1 deg and 10 deg/s): the integral "
                                       "action starts from zero, so a large first step is a transient that can drop "
                                       "the disk")
    max_iter: StrictInt = Field(default=300, gt=0)
    tol: StrictFloat = Field(default=1e-10, gt=0)
    multistarts: StrictInt = Field(
        default=4, ge=1, description="starting points tried in all: the problem's plate parameters, then seeded "
                                     "random ones inside the bounds (the least unstable first)")
    scales: ScalesSpec = ScalesSpec()

    @field_validator("objective")
    @classmethod
    def _registered(cls, v: str) -> str:
        if v not in OBJECTIVE_NAMES:
            raise ValueError(f"unknown objective; choose one of {', '.join(OBJECTIVE_NAMES)}")
        return v


class PhaseGrid(Frozen):
    nodes: StrictInt = Field(default=1, ge=1, le=50, description="multiple-shooting intervals")
    steps: StrictInt = Field(default=4, ge=1, le=500, description="steps of the 8th-order Runge-Kutta method per interval")


class DiscretisationSpec(Frozen):
    """Shooting grid of the contact phases (the flight is integrated exactly in one step)."""

    roll: PhaseGrid = PhaseGrid(nodes=2, steps=4)
    hop: PhaseGrid = PhaseGrid(nodes=1, steps=4)


class SimulationSpec(Frozen):
    rtol: StrictFloat = Field(default=1e-12, gt=0, lt=1e-3)
    atol: StrictFloat = Field(default=1e-13, gt=0, lt=1e-3)
    cycles: StrictInt = Field(default=30, ge=1, le=10000)


__all__ = ["DesignSpec", "DiscretisationSpec", "FeedbackSpec", "Frozen", "IntegralSpec", "Interval", "JitterSpec", "KeyPathError", "LimitsSpec", "MonteCarloSpec", "NoiseSpec", "OBJECTIVE_NAMES", "ObjectSpec", "PLATE_MODELS", "PhaseGrid", "PlateBase", "PlateSpec", "ProblemError", "STATE_NAMES", "STATE_UNITS", "ScalesSpec", "SimulationSpec", "StageSpec", "StateSpec", "TargetSpec", "UncertaintySpec"]
