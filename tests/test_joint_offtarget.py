"""The joint robust NLP off the shipped targets, from starts the designer reached there (committed in
tests/data): what made it fail, fixed and kept fixed."""

import json
from pathlib import Path

import numpy as np
import pytest

from optcycle.optimize.joint import JointNLP

pytestmark = pytest.mark.slow


def test_the_joint_nlp_solves_where_a_far_infeasible_step_sent_it_into_restoration():
    """The joint NLP's first solve at paper -15 deg, from the start ``optcycle solve --theta -15`` reaches
    (committed: the designer's problem, on the steps its refinement doubled, the sequential design, the rows): with
    IPOPT's default filter bound
    (``theta_max_fact`` 1e4) one step went to a constraint violation of 232, restoration followed and the solve
    ended at its iteration limit, twice; with :data:`~optcycle.optimize.jointipopt.THETA_MAX_FACT` it solves, to a design
    that needs no slack."""
    from optcycle.optimize.jointpoints import Rounds
    from optcycle.problem import Problem

    data = json.loads((Path(__file__).parent / "data" / "joint_m15_start.json").read_text())
    J = JointNLP(Problem.model_validate(data["problem"]), data["model"])
    arr = lambda v: np.array(v, float)                                     # noqa: E731 - "inf" strings too
    assert np.array_equal(J.lbx, arr(data["lbx"])) and np.array_equal(J.ubx, arr(data["ubx"]))
    rows = Rounds(*([arr(m) for m in data["rows"][k]] for k in ("Rs", "Rp", "Rj")))
    sol = J.solve(arr(data["x0"]), data["theta"], rows)
    assert sol.status == "Solve_Succeeded" and sol.iterations < 250
    assert not J.slacks(sol) and J.problem.target.theta_deg == pytest.approx(-15)
