"""Shared, expensive objects: built once per test session.

The paper problem's Cycle, Simulator and analysis (~2 s) and the rigid model's fixed point
are used by several test files; building them here keeps the suite fast.
"""

from __future__ import annotations

import copy

import numpy as np
import pytest
import yaml

from optcycle.analysis import analyze
from optcycle.cycle import Cycle
from optcycle.problem import default_problem_path, load_problem
from optcycle.simulator import Simulator

from helpers import ROOT

RIGID_GUESS = (0.005, 3.49, 0.0)
"""Start of the fixed-point search for the rigid model with the shipped plate motion.

The rigid disk spins fast in flight: from (theta, dtheta) = (-0.05, 0) it lands after more than
a full turn (459 deg), so the only nearby rigid fixed point has a large forward spin at the
section, theta* = 0.296 deg, dtheta* = 3.488 rad/s.
"""


def classic(problem):
    """The problem as the nominal design NLP takes it alone: no uncertainty set, proportional feedback on
    (dx1, dx2), the default design settings (the NLP's own behaviour, without the robust pipeline)."""
    from optcycle.problem import DesignSpec, SimulationSpec

    fb = None if problem.feedback is None else {"parameters": ["dx1", "dx2"], "max_correction": 0.02}
    return problem.with_changes(uncertainty=None, feedback=fb, design=DesignSpec().model_dump(),
                                simulation=SimulationSpec().model_dump())


@pytest.fixture(scope="session")
def paper_problem():
    return load_problem()


@pytest.fixture(scope="session")
def paper_classic(paper_problem):
    return classic(paper_problem)


@pytest.fixture(scope="session")
def paper_text() -> str:
    return default_problem_path().read_text()


@pytest.fixture()
def paper_dict(paper_text):
    """A fresh, mutable copy of the shipped problem as a plain dict."""
    return copy.deepcopy(yaml.safe_load(paper_text))


@pytest.fixture(scope="session")
def paper_plate(paper_cycle, paper_problem):
    return paper_cycle.plate(paper_problem.plate.values())


@pytest.fixture(scope="session")
def paper_cycle(paper_problem):
    return Cycle(paper_problem)


@pytest.fixture(scope="session")
def paper_sim(paper_cycle):
    return Simulator(paper_cycle)


@pytest.fixture(scope="session")
def paper_first_cycle(paper_sim, paper_problem, paper_plate):
    """The first simulated cycle from the problem's initial state (theta = dtheta = X = 0)."""
    return paper_sim.cycle_map(np.array(paper_problem.initial.vector()), paper_plate)


@pytest.fixture(scope="session")
def paper_analysis(paper_problem):
    return analyze(paper_problem)


@pytest.fixture(scope="session")
def rigid_cycle(paper_problem):
    return Cycle(paper_problem, "rigid")


@pytest.fixture(scope="session")
def rigid_sim(rigid_cycle):
    return Simulator(rigid_cycle)


@pytest.fixture(scope="session")
def rigid_analysis(paper_problem):
    return analyze(paper_problem, model="rigid", guess=RIGID_GUESS)


@pytest.fixture(scope="session")
def paper_map():
    """The committed map of paper_nominal.yaml (results/paper_nominal/range/range.json), read and validated."""
    from optcycle.ranges import load_range

    path = ROOT / "results" / "paper_nominal" / "range" / "range.json"
    assert path.is_file(), "results/paper_nominal/range/range.json missing: run `optcycle gallery`"
    return load_range(path)
