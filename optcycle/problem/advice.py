"""What ``validate`` catches before any NLP (beyond the schema): errors that would make every solve fail
(among them sizes that are implausible in SI units, a radius typed in centimetres, unless the file confirms
them under ``confirm_unusual``), and warnings about what is allowed but probably not meant (a starting plate
motion that breaks the stage's limits). Each message names the problem-file key."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Iterator

from ..plates import PEAK_ACCEL, PEAK_JERK, peaks
if TYPE_CHECKING:
    from .schema import Problem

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


def starting_plate(problem: Problem) -> Iterator[str]:
    """The problem's plate motion (the design's start, or the fixed motion where there are no bounds)
    against the stage's limits."""
    from ..plates import Plate

    p = Plate(problem.plate_family, problem.plate.values())
    lim = problem.limits
    for seg in ("roll", "hop"):
        pk = peaks(p.segment(seg))
        for q, limit, unit in (("speed", lim.speed, "m/s"), ("accel", lim.accel, "m/s^2"), ("stroke", lim.stroke, "m"),
                               ("jerk", lim.jerk, "m/s^3")):
            if limit is not None and pk[q] > limit * (1 + 1e-9):
                yield (f"the starting plate motion (plate:) breaks limits.{q}: its {seg} peaks at {pk[q]:.4g} {unit} > "
                       f"{limit:g} {unit}; the design starts from it and has to move away")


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


def warnings(problem: Problem) -> list[str]:
    """What is allowed but probably not meant: a starting plate outside the limits. (An implausible size is an
    error unless the file confirms it, :func:`unit_errors`.)"""
    return list(starting_plate(problem))


__all__ = ["checked_keys", "errors", "plausibility", "starting_plate", "unit_errors", "warnings"]
