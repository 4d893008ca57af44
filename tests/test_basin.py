"""basin.png's judgement of the committed paper design (results/paper/cycle.json): each start judged by where it
goes, after enough cycles for the designed rate (:func:`optcycle.basin.basin`)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from optcycle.result import load_result

RESULT = Path(__file__).resolve().parents[1] / "results" / "paper" / "cycle.json"


@pytest.fixture(scope="module")
def result():
    assert RESULT.exists(), f"{RESULT} missing: run `optcycle gallery` (the gallery is committed)"
    return load_result(RESULT)


BASIN_NEAR_DEG = np.linspace(-2.0, 2.0, 5)          # the perturbed start's +-2 deg region
BASIN_NEAR_DEGPS = np.array([-15.0, 0.0, 15.0])


def test_basin_runs_long_enough_for_the_designed_rate(result):
    """The cycle count follows the design: its linearisation's prediction M^k (d0, 0) of every start is within
    the settle tolerance by then (which a fixed dozen cycles is not), more for a slower loop, capped."""
    from optcycle.basin import BASIN_CAP, BASIN_SETTLE, basin_cycles

    k = basin_cycles(result, BASIN_NEAR_DEG, BASIN_NEAR_DEGPS)
    M, scales = np.array(result.monodromy), np.array(result.problem.design.scales.vector())

    def predicted(cycles):
        worst = 0.0
        for a in BASIN_NEAR_DEG:
            for b in BASIN_NEAR_DEGPS:
                d = np.r_[math.radians(a), math.radians(b), np.zeros(len(M) - 2)]
                worst = max(worst, np.linalg.norm((np.linalg.matrix_power(M, cycles) @ d)[:3] / scales))
        return worst
    assert predicted(k) < BASIN_SETTLE < predicted(15)
    slower = result.model_copy(update={"monodromy": (1.03 * M).tolist()})
    assert k < basin_cycles(slower, BASIN_NEAR_DEG, BASIN_NEAR_DEGPS) <= BASIN_CAP
    unstable = result.model_copy(update={"monodromy": (1.2 * M).tolist()})
    assert basin_cycles(unstable, BASIN_NEAR_DEG, BASIN_NEAR_DEGPS) == BASIN_CAP


def test_contraction_tells_a_converging_start_from_one_that_stays_away():
    from optcycle.basin import contracting

    k = np.arange(40)
    rho = 0.88
    assert contracting(3.0 * rho ** k * (1 + 0.3 * np.cos(2.0 * k)), rho)        # an oscillating decay
    assert not contracting(0.5 + 0.1 * np.cos(np.pi * k), rho)                   # a period-2 orbit nearby
    assert not contracting(0.05 * 1.01 ** k, rho)                                # slowly leaving
    assert not contracting(3.0 * 0.99 ** k, rho)                                 # far slower than designed


def test_basin_near_the_fixed_point_converges(result):
    """On the committed paper design (its +2 deg, +2 mm perturbed start converges, its Monte-Carlo keeps
    every run up) the starts within +-2 deg and +-15 deg/s of s* converge: judged after enough cycles for
    the designed rate, not after a fixed dozen."""
    from optcycle.basin import basin

    grid = basin(result, BASIN_NEAR_DEG, BASIN_NEAR_DEGPS)
    assert grid.shape == (3, 5)
    settled = np.isin(grid, (0, 1))
    assert settled.sum() >= 0.8 * grid.size, grid
    assert not np.any(grid >= 3), grid                       # none stays away, none falls
