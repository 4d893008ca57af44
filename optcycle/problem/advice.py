"""What ``validate`` warns about before any NLP: what is allowed but probably not meant (a starting plate motion
that breaks the stage's limits). Each message names the problem-file key. The errors that would make every
solve fail are the schema's rules (:mod:`.schema`, re-exported here)."""

from __future__ import annotations

from typing import Iterator

from ..plates import SEGMENTS, peaks
from .schema import Problem, checked_keys, errors, plausibility, unit_errors


def starting_plate(problem: Problem) -> Iterator[str]:
    """The problem's plate motion (the design's start, or the fixed motion where there are no bounds)
    against the stage's limits."""
    p = problem.plate_motion()
    lim = problem.limits
    for seg in SEGMENTS:
        pk = peaks(p.segment(seg))
        for q, limit, unit in (("speed", lim.speed, "m/s"), ("accel", lim.accel, "m/s^2"), ("stroke", lim.stroke, "m"),
                               ("jerk", lim.jerk, "m/s^3")):
            if limit is not None and pk[q] > limit * (1 + 1e-9):
                yield (f"the starting plate motion (plate:) breaks limits.{q}: its {seg} peaks at {pk[q]:.4g} {unit} > "
                       f"{limit:g} {unit}; the design starts from it and has to move away")


def warnings(problem: Problem) -> list[str]:
    """What is allowed but probably not meant: a starting plate outside the limits. (An implausible size is an
    error unless the file confirms it, :func:`unit_errors`.)"""
    return list(starting_plate(problem))


__all__ = ["checked_keys", "errors", "plausibility", "starting_plate", "unit_errors", "warnings"]
