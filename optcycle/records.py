"""The typed records the output files share: their base (:class:`Strict`: numbers as numbers, no unknown key, no
NaN), and the Monte-Carlo's verdict that ``cycle.json`` stores under ``robustness`` (:class:`Robustness`: its
figures per model, the corners, the floors of missed error goals; docs/model.md section 8)."""

from __future__ import annotations

from typing import Literal

from pydantic import ConfigDict, Field, StrictBool

from .problem.schema import Frozen


class Strict(Frozen):
    """Result models take numbers as numbers: a string where a number belongs is an error."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False, strict=True)



class RobustnessStats(Strict):
    """Monte-Carlo figures of one model (shares are fractions, errors after the transient)."""

    runs: int
    survival: float = Field(description="share of runs that survive every cycle")
    slip_share: float = Field(description="share of simulated cycles where |f|/N > mu where N >= n_min")
    limit_share: float = Field(description="share of cycles where a corrected plate breaks a stage limit")
    limit_shares: dict[str, float] = Field(default_factory=dict, description="per limit key (limits.accel, ...): "
                                                                             "the share of cycles that break it")
    theta_err_median_deg: float | None = None
    theta_err_p95_deg: float | None = None
    X_err_median: float | None = Field(default=None, description="m")
    X_err_p95: float | None = Field(default=None, description="m")
    stage_excursion: float = Field(description="the stage's largest distance from its start, m")
    mean_cycles_to_failure: float | None = Field(default=None, description="mean cycles completed plus the failing "
                                                                           "one (survivors count as all cycles)")
    failures: dict[str, int] = Field(default_factory=dict, description="why runs ended, by phase")


class CornerRun(Strict):
    """A corner of the uncertainty set (the friction at its lowest), run like every Monte-Carlo run: from the
    nominal fixed point, with sensing noise and timing jitter."""

    model: str
    corner: str = Field(description="its relative errors, e.g. 'rc +10 %, I -10 %'")
    survived: StrictBool
    stopped: str | None = None
    cycles: int
    max_theta_err_deg: float | None = Field(default=None, description="largest |theta - target| over the run, deg")


class SteadyFloor(Strict):
    """The smallest Monte-Carlo median of an error the design's own prediction gives over the plate and the gains:
    the joint NLP from the design minimising the steady median of that error (the copies' mixture) beside 1/100 of
    the design's cost (every copy's radius below ``design.rho_max``, every limit's chance constraint), a local
    minimum (docs/model.md section 9)."""

    median: float | None = Field(description="the predicted median |error| there, in the goal's unit (None: not "
                                             "solved)")
    status: str = Field(description="the joint NLP's IPOPT status, or why no round solved")
    radius: float | None = Field(default=None, description="the worst copy's closed-loop spectral radius there")
    binding: list[str] = Field(default_factory=list, description="what binds there: problem-file keys (NLP names)")
    limits_broken: list[str] = Field(default_factory=list,
                                     description="chance constraints broken there (copy/quantity): a figure that "
                                                 "breaks a limit is no floor")
    measured: float | None = Field(default=None, description="tried as the design (where it breaks no limit), with "
                                   "the design nearest it that minimises the median in the Monte-Carlo's window: the "
                                   "smallest median |error| their own Monte-Carlos measured, in the goal's unit (None: "
                                   "not tried, or not verified)")
    measured_interval: list[float] | None = Field(
        default=None, min_length=2, max_length=2,
        description="the 90 % interval of `measured` over its Monte-Carlo's runs resampled, in the goal's unit")
    measured_missed: list[str] = Field(default_factory=list, description="tried as the design: the goals missed by the "
                                       "Monte-Carlo that measured `measured` ('verification' where none was verified); "
                                       "none: it is the design")


class GoalFloor(Strict):
    """The smallest spread of an error after one cycle that the stage's timing jitter alone gives, over the plate
    motions the floor NLP finds inside the bounds and limits (:mod:`optcycle.optimize.floor`, a local minimum):
    whatever the gains, the Monte-Carlo's median error is predicted at least ``median``; and ``steady``, the
    smallest median the design's own prediction reaches over the plate and the gains."""

    unit: Literal["deg", "m"]
    sd: float = Field(description="one cycle's spread from the jitter (sd), in unit")
    median: float = Field(description="the median |error| of a Gaussian of that spread, in unit")
    status: str = Field(description="the floor NLP's IPOPT status")
    plate: dict[str, float] = Field(description="the plate with the smallest spread found")
    at_bounds: list[str] = Field(default_factory=list, description="plate parameters of that plate at their bounds")
    steady: SteadyFloor | None = Field(default=None, description="the steady floor (a joint design only)")


class Robustness(Strict):
    """The Monte-Carlo verification against the problem's uncertainty set (docs/model.md section 8)."""

    runs: int
    cycles: int
    transient: int
    seed: int
    models: dict[str, RobustnessStats]
    passed: StrictBool
    failures: list[str] = Field(default_factory=list, description="the goals missed")
    goals: dict[str, float] = Field(default_factory=dict)
    corners: list[CornerRun] = Field(default_factory=list, description="the set's corners, each run once: one "
                                                                      "that falls misses the survival goal")
    corners_hold: dict[str, float] = Field(
        default_factory=dict, exclude_if=lambda v: not v,
        description="per model with a corner that falls: the largest share of the declared set (bisection, 1/32) at "
                    "which every corner, scaled to it, survives")
    floors: dict[str, dict[str, GoalFloor]] = Field(
        default_factory=dict, exclude_if=lambda v: not v,
        description="per model and missed error goal (theta_err_deg, X_err): its floor, the certificate where it "
                    "lies above the goal")


__all__ = ["CornerRun", "GoalFloor", "Robustness", "RobustnessStats", "SteadyFloor", "Strict"]
