"""The committed range maps, checked from their files (nothing is re-designed): results/paper/range_robust/ (robust
points, each with its Monte-Carlo) and results/paper_nominal/range_weak_stage/ (nominal points on weak stages).

A point's status is re-judged by the independent simulator from its own cycle.json, a robust point's verdict by
hand against its problem's goals, and a weak stage's points against the acceleration limit they were designed for.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

import optcycle
from optcycle.result import load_result

from handcalc import meets_goals

from helpers import ROOT

ROBUST = ROOT / "results" / "paper" / "range_robust"
WEAK = ROOT / "results" / "paper_nominal" / "range_weak_stage"


def _map(folder: Path) -> dict:
    return json.loads((folder / "range.json").read_text())


def _point(data: dict, theta: float, limit: float | None = None) -> dict:
    return next(p for p in data["points"] if p["theta_deg"] == theta and p["limit_value"] == limit)


@pytest.mark.parametrize("folder, theta, limit", [(ROBUST, 10.0, None), (ROBUST, 0.0, None), (WEAK, 6.75, 60.0)],
                         ids=["robust-10deg", "robust-0deg-failed", "weak-stage-edge"])
def test_a_committed_point_is_judged_again_by_the_simulator(folder, theta, limit):
    """The simulator re-verifies the point's cycle.json and reaches the map's verdict: verified where the map says
    so (the weak stage's outermost point at 60 m/s^2 too), failed where it says 'verification failed'."""
    p = _point(_map(folder), theta, limit)
    r = load_result(folder / p["cycle"])
    assert math.degrees(r.target["theta"]) == pytest.approx(theta, abs=1e-9)
    assert r.spectral_radius == pytest.approx(p["spectral_radius"], rel=1e-12)
    again = optcycle.verify(r)
    assert again.passed == (p["status"] == "verified"), again.failures


def test_every_robust_point_states_its_own_monte_carlo_and_the_verdict_of_its_goals():
    """Each verified point's survival, slip and theta error are its cycle.json's Monte-Carlo figures, and its
    goals_met is those figures judged by hand against the goals of the problem inside the file."""
    data = _map(ROBUST)
    assert data["robust"] is True and data["limit"] is None
    verified = [p for p in data["points"] if p["status"] == "verified"]
    assert len(verified) >= 5
    for p in verified:
        r = load_result(ROBUST / p["cycle"])
        rob = r.robustness
        st = rob.models[r.model]
        mc = r.problem.uncertainty.monte_carlo
        assert (rob.runs, rob.cycles) == (mc.runs, mc.cycles)
        assert (p["survival"], p["slip_share"], p["theta_err_deg"]) == \
            (st.survival, st.slip_share, st.theta_err_median_deg), p["theta_deg"]
        goals = r.problem.uncertainty.goals.model_dump()
        corners = [c.model_dump() for c in rob.corners]
        assert p["goals_met"] == rob.passed == all(meets_goals(goals, s.model_dump(), corners)
                                                   for s in rob.models.values()), p["theta_deg"]
    assert any(p["goals_met"] for p in verified) and not all(p["goals_met"] for p in verified)


def test_a_weaker_stage_reaches_less_and_its_points_keep_its_limit():
    """range_weak_stage: a point designed for accel = 60, 70 or 80 m/s^2 holds that limit (its hop's closed-form
    peak 10/sqrt(3) |(dx2, dy2)| / dt2^2, docs/model.md section 2), and a weaker stage's reachable interval lies
    inside a stronger one's."""
    data = _map(WEAK)
    assert data["robust"] is False and data["limit"]["name"] == "accel"
    values = data["limit"]["values"]
    for p in data["points"]:
        if p["status"] != "verified":
            continue
        r = load_result(WEAK / p["cycle"])
        assert r.problem.limits.accel == p["limit_value"]
        hop = 10 / math.sqrt(3) * math.hypot(r.plate["dx2"], r.plate["dy2"]) / r.plate["dt2"] ** 2
        assert hop <= p["limit_value"] * (1 + 1e-6), (p["theta_deg"], p["limit_value"])
        assert p["peak_accel"] == pytest.approx(hop, rel=1e-6)
    spans = {r["limit_value"]: r["interval"] for r in data["reach"]}
    for weak, strong in zip(values, values[1:]):
        assert spans[strong][0] <= spans[weak][0] and spans[weak][1] <= spans[strong][1], spans
    assert spans[values[0]] != spans[values[-1]]                      # the weakest stage ends inside the grid


def test_why_a_15_deg_joint_designs_corner_falls_gains_too_strong_where_its_first_landing_puts_the_disk():
    """docs/model.md section 9, checked on a 15 deg joint design where the shot corner cycles did not solve and
    the joint design was kept (the committed map's point until 2026-12-18, kept as ``tests/data/``): the corner
    rc +10 %, I -10 % started on the nominal cycle lands near 27.5 deg, where the next landing's sensitivity to the
    hop rise dy2 is about twice what it is at the target; with the design's gains the noise-free run falls, with a
    quarter of the proportional gains it survives. The Monte-Carlo names the share of the set that does hold."""
    import numpy as np

    from optcycle.cycle import Cycle
    from optcycle.optimize.scenarios import _perturbed
    from optcycle.simulator import Simulator

    r = load_result(ROOT / "tests" / "data" / "joint_15deg_corner_falls.json")
    assert "their first 3 cycles shot, which did not solve" in r.solver["start"]
    pb, law, plate, s = r.problem, r.feedback_law(), r.plate_params(), r.s_star_rel()
    sim = Simulator(Cycle(pb, r.model, _perturbed(pb.object, {"rc": 0.1, "I": -0.1})))
    first = sim.cycle_map(s, plate).s1
    assert math.degrees(first[0]) == pytest.approx(27.5, abs=0.3)

    def d_dy2(theta_deg: float) -> float:
        m = np.array(first, float)
        m[0] = math.radians(theta_deg)
        up, down = (sim.cycle_map(m, plate.replace(dy2=plate["dy2"] + h)).s1[0] for h in (1e-6, -1e-6))
        return (up - down) / 2e-6
    assert d_dy2(27.5) > 1.8 * d_dy2(15.0) > 0
    assert sim.run(s, plate, 30, feedback=law).stopped is not None
    quarter = type(law)(law.parameters, law.K / 4, law.s_star, law.p_star, law.integral)
    assert sim.run(s, plate, 30, feedback=quarter).stopped is None
    assert r.robustness.corners_hold == {"paper": 0.5625}
    assert any("every corner survives within 56.2 % of the set: rc within 5.6 %, I within 5.6 %" in f
               for f in r.robustness.failures)


@pytest.mark.parametrize("theta", [10.0, 15.0])
def test_the_committed_10_and_15_deg_designs_shot_their_corners_first_cycles_and_every_corner_survives(theta):
    """The committed 10 and 15 deg points: the joint design's corner fell from the nominal cycle, so the corners'
    first cycles were shot, the ramp stopping at 0.3 of their start-up cost (docs/model.md section 9); under the
    committed law every corner's noise-free run from the nominal fixed point survives (the independent simulator)
    and every Monte-Carlo run survives. At 10 deg every goal is met; at 15 deg the theta error is missed and the
    verdict shows why with the steady floor, above the goal."""
    from optcycle.cycle import Cycle
    from optcycle.optimize.scenarios import _perturbed
    from optcycle.simulator import Simulator

    r = load_result(ROBUST / _point(_map(ROBUST), theta)["cycle"])
    assert "the corners' runs from the nominal cycle fell (rc+10%,I-10%): their first 3 cycles shot (share 0.3" in \
        r.solver["start"]
    pb, law, plate, s = r.problem, r.feedback_law(), r.plate_params(), r.s_star_rel()
    for c in pb.uncertainty.corners():
        assert Simulator(Cycle(pb, r.model, _perturbed(pb.object, c))).run(s, plate, 30, feedback=law).stopped is None
    assert r.solver["status"] == "Solve_Succeeded" and r.verification.passed
    stats, goal = r.robustness.models["paper"], pb.uncertainty.goals.theta_err_deg
    assert all(c.survived for c in r.robustness.corners) and stats.survival == 1.0
    if theta == 10.0:
        assert r.robustness.passed and stats.theta_err_median_deg < goal
    else:
        steady = r.robustness.floors["paper"]["theta_err_deg"].steady
        assert not r.robustness.passed and stats.theta_err_median_deg > goal
        assert steady.status == "Solve_Succeeded" and not steady.limits_broken and goal < steady.median
        assert any("its floor is above the goal" in f for f in r.robustness.failures)
