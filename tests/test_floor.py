"""A target's floor (optcycle.optimize.floor): the smallest one-cycle spread the timing jitter leaves, checked by
the independent simulator, and how the Monte-Carlo's verdict states it."""

import math

import numpy as np
import pytest

import optcycle
from optcycle.cycle import Cycle
from optcycle.verdict import measured, missed_goals, verdict
from optcycle.optimize.floor import MEDIAN, FloorNLP
from optcycle.result import Result
from optcycle.simulator import Simulator

from helpers import ROOT

POINT = ROOT / "results" / "paper" / "range_robust" / "points" / "theta_+20.00" / "cycle.json"
"""A committed robust design whose theta goal is missed (paper 20 deg)."""


def jitter_sd(problem, model, plate, s) -> tuple[float, float]:
    """The simulator's one-cycle spread of theta (deg) and X (m) from the declared jitter, by central
    differences of its cycle map along dt1, dt2."""
    sim = Simulator(Cycle(problem, model))
    var = np.zeros(3)
    for k in ("dt1", "dt2"):
        sig = getattr(problem.uncertainty.jitter, k)
        h = 1e-6
        up = sim.cycle_map(s, plate.replace(**{k: plate[k] + h})).s1
        dn = sim.cycle_map(s, plate.replace(**{k: plate[k] - h})).s1
        var += ((np.asarray(up) - np.asarray(dn)) / (2 * h) * sig) ** 2
    return math.degrees(math.sqrt(var[0])), math.sqrt(var[2])


@pytest.fixture(scope="module")
def point():
    r = optcycle.load_result(POINT)
    return r, FloorNLP(r.problem, r.model)


@pytest.mark.parametrize("goal", ["theta_err_deg", "X_err"])
def test_the_floor_is_a_cycle_at_the_target_whose_jitter_spread_the_simulator_measures(point, goal):
    """At the plate the floor NLP returns, the independent simulator finds the cycle at the target (a fixed point
    with theta = theta*, X = 0), and its own finite differences along the jittered durations give the floor's
    spread; the floor is no larger than the design's own spread (it starts there); every plate parameter it
    names at a bound is there."""
    r, F = point
    plate, s = r.plate_params(), r.s_star_rel()
    floor, x = F.solve(goal, float(s[0]), plate, s)
    assert floor["status"] == "Solve_Succeeded"
    fp, fs = F.point(x)
    sim = Simulator(F.cycle)
    assert np.max(np.abs(np.asarray(sim.cycle_map(fs, fp).s1) - fs)) < 1e-8
    assert fs[0] == pytest.approx(s[0], abs=1e-9) and abs(fs[2]) < 1e-9
    sd_th, sd_X = jitter_sd(r.problem, r.model, fp, fs)
    measured = sd_th if goal == "theta_err_deg" else sd_X
    assert floor["sd"] == pytest.approx(measured, rel=1e-4)
    assert floor["median"] == pytest.approx(MEDIAN * floor["sd"])
    own = jitter_sd(r.problem, r.model, plate, s)[0 if goal == "theta_err_deg" else 1]
    assert floor["sd"] <= own * (1 + 1e-6)
    bounds = r.problem.bounds
    for k in floor["at_bounds"]:
        assert min(abs(floor["plate"][k] - b) for b in bounds[k]) < 1e-6 * (bounds[k][1] - bounds[k][0])


def test_a_missed_error_goal_names_its_floor_and_the_result_keeps_it(point):
    """The verdict of a Monte-Carlo whose theta goal is missed, with a floor above the goal, says so in the
    failure (the floor's spread, its median, the bounds it rests on) and keeps the floor in the typed result,
    which a result file reads back; a floor below the goal is said to be below it."""
    r, F = point
    rob = r.robustness
    mc = {"runs": rob.runs, "cycles": rob.cycles, "transient": rob.transient, "seed": rob.seed,
          "models": {m: st.model_dump() for m, st in rob.models.items()}, "corners": []}
    st = mc["models"][r.model]
    goal = st["theta_err_median_deg"] / 2                      # a goal the shipped design misses
    pb = r.problem.model_copy(update={"uncertainty": r.problem.uncertainty.model_copy(update={
        "goals": r.problem.uncertainty.goals.model_copy(update={"theta_err_deg": goal})})})
    assert missed_goals(pb, mc, r.model) == ["theta_err_deg"]
    floor, _ = F.solve("theta_err_deg", float(r.s_star_rel()[0]), r.plate_params(), r.s_star_rel())
    cases = ((2 * goal / floor["median"], "Solve_Succeeded", "its floor is above the goal"),
             (0.5 * goal / floor["median"], "Solve_Succeeded", "its floor is below the goal"),
             (2 * goal / floor["median"], "Maximum_Iterations_Exceeded", "its floor not found"))
    for scale, status, words in cases:
        fl = {**floor, "sd": floor["sd"] * scale, "median": floor["median"] * scale, "status": status}
        v = verdict(pb, {**mc, "floors": {r.model: {"theta_err_deg": fl}}})
        assert not v.passed
        text = [f for f in v.failures if "uncertainty.goals.theta_err_deg" in f]
        assert len(text) == 1 and words in text[0]
        assert f"{fl['median']:.3g} deg" in text[0]
        assert (f"{fl['sd']:.3g} deg (sd)" in text[0]) == (words == "its floor is above the goal")
        assert v.floors[r.model]["theta_err_deg"].median == pytest.approx(fl["median"])
        back = Result.model_validate_json(r.model_copy(update={"robustness": v}).model_dump_json())
        assert back.robustness.floors == v.floors
    plain = verdict(pb, mc)
    assert not plain.floors and "floors" not in plain.model_dump(mode="json")


def test_the_steady_floor_is_said_above_or_below_the_goal_and_kept(point):
    """Beside a jitter floor below the goal, the steady floor (the design's prediction minimised over the plate and
    the gains): above the goal it is the certificate, naming what binds; below it (with what its own design measured
    where it was tried as the design), or breaking a limit, or not solved, the goal is not shown out of reach; the
    result file keeps it."""
    r, F = point
    rob = r.robustness
    mc = {"runs": rob.runs, "cycles": rob.cycles, "transient": rob.transient, "seed": rob.seed,
          "models": {m: st.model_dump() for m, st in rob.models.items()}, "corners": []}
    goal = mc["models"][r.model]["theta_err_median_deg"] / 2
    pb = r.problem.model_copy(update={"uncertainty": r.problem.uncertainty.model_copy(update={
        "goals": r.problem.uncertainty.goals.model_copy(update={"theta_err_deg": goal})})})
    floor, _ = F.solve("theta_err_deg", float(r.s_star_rel()[0]), r.plate_params(), r.s_star_rel())
    floor = {**floor, "sd": 0.5 * goal / 0.6745, "median": 0.5 * goal}            # the jitter's: below the goal
    above = {"median": 1.5 * goal, "status": "Solve_Succeeded", "radius": 0.95,
             "binding": ["bounds.dt2 (p.dt2)"], "limits_broken": []}
    cases = ((above, "its floor is above the goal: the smallest median the design's prediction reaches"),
             ({**above, "median": 0.8 * goal}, "its floor is below the goal (the design's prediction reaches"),
             ({**above, "median": 0.8 * goal, "measured": 1.1 * goal, "measured_missed": ["theta_err_deg"]},
              f"tried as the design, its own Monte-Carlo measured at best {1.1 * goal:.3g} deg and missed theta_err_deg"),
             ({**above, "measured": 1.1 * goal, "measured_missed": ["theta_err_deg", "X_err"]},
              f"tried as the design, its own Monte-Carlo measured at best {1.1 * goal:.3g} deg and missed theta_err_deg, X_err"),
             ({**above, "limits_broken": ["sc3/hop_friction_ratio"]}, "its steady floor breaks a limit"),
             ({"median": None, "status": "IPOPT reached its iteration limit"}, "its steady floor not found"))
    for steady, words in cases:
        v = verdict(pb, {**mc, "floors": {r.model: {"theta_err_deg": {**floor, "steady": steady}}}})
        text = [f for f in v.failures if "uncertainty.goals.theta_err_deg" in f]
        assert len(text) == 1 and words in text[0], text
        certifies = steady["median"] is not None and steady["median"] > goal and not steady["limits_broken"]
        assert ("bounds.dt2" in text[0]) == certifies
        assert ("not shown out of reach" in text[0]) == (not certifies and steady["median"] is not None)
        back = Result.model_validate_json(r.model_copy(update={"robustness": v}).model_dump_json())
        kept = back.robustness.floors[r.model]["theta_err_deg"].steady
        assert kept.median == steady["median"] and kept.measured == steady.get("measured")


@pytest.mark.slow
def test_the_steady_floor_at_a_committed_design_lowers_its_predicted_error_and_serves_as_a_design():
    """The steady floor from the committed paper 20 deg joint design (its plate, fixed point and gains): the joint
    NLP minimising the predicted theta error solves, to a median not above the design's own prediction, with
    every copy's radius below rho_max and every limit held at mean + 3 sd; what binds is named by key. As a design
    it is verified and judged by its own Monte-Carlo: taken where that meets every goal, and not where it misses
    one."""
    from types import SimpleNamespace

    from optcycle.optimize import robust
    from optcycle.optimize.prediction import predicted
    from optcycle.optimize.ladder import _copy_orbit
    from optcycle.optimize.solve import Designer

    r = optcycle.load_result(POINT)
    d = Designer.build(r.problem)
    J = d._joint_nlp()
    plate, s0 = r.plate_params(), np.asarray(r.s_star_rel(), float)
    law = r.feedback_law()
    states, qs = [s0], [np.array([plate[k] for k in J.fb_params])]
    for j in range(1, len(J.scenarios)):
        s_j, _, q_j = _copy_orbit(J, j, plate, s0, None)
        states.append(np.asarray(s_j, float))
        qs.append(np.asarray(q_j, float))
    x0, _, gp, _ = J.start(plate, states, qs, law.K, law.integral.K_i)
    own = predicted(gp, law.K, law.integral.K_i)["steady_median_theta_deg"]
    st, at = d._steady_floor(J, SimpleNamespace(x=x0, values=J.vars.unpack(x0), plate=plate, shot=0.0),
                             r.target["theta"], "theta_err_deg")
    assert st["status"] == "Solve_Succeeded" and st["limits_broken"] == []
    assert 0 < st["median"] < own
    assert st["radius"] < r.problem.design.rho_max
    assert st["binding"] and all(b.split(" ")[0].count(".") == 1 for b in st["binding"])
    Jm = d.joint_medians                                     # the floor's last step: the NLP with the medians
    gp_at = robust.gain_problem(Jm, at, Jm.maps(at))           # the floor's prediction is linearised at its point
    at_floor = predicted(gp_at, *J.gains_of(at.values))
    assert at.success and at_floor["steady_median_theta_deg"] == pytest.approx(st["median"])
    # what the floor minimised is that figure: its median variable, the copies' mixture median of its covariances
    from optcycle.optimize.gains import SIZES
    assert np.degrees(float(at.values["median_theta"][0]) * SIZES["theta"]) == pytest.approx(st["median"], rel=1e-5)
    # the floor weighs the start-up at 1/100 of the design's cost: what of it the Monte-Carlo's window holds is
    # predicted on top of the steady figure (at the map's 20 deg point before its regeneration on 2026-12-18:
    # 0.79 deg beside 0.71)
    assert at_floor["median_theta_deg"] > at_floor["steady_median_theta_deg"]
    # the design nearest the floor minimises the median the Monte-Carlo's window holds: below the floor's own there
    near = d._window_design(at, r.target["theta"], "theta_err_deg")
    assert near is not None and near.success and not Jm.slacks(near)
    at_near = predicted(robust.gain_problem(Jm, near, Jm.maps(near)), *Jm.gains_of(near.values))
    assert at_near["median_theta_deg"] < at_floor["median_theta_deg"]
    assert max(at_near["radii"]) < r.problem.design.rho_max

    rob = r.robustness
    mc = {"models": {m: s.model_dump() for m, s in rob.models.items()}, "runs": rob.runs}
    unc, cycles = r.problem.uncertainty, r.problem.simulation.cycles
    lenient = {"survival": 0.0, "slip": 1.0, "X_err": 1.0, "excursion": 10.0, "limits": 1.0}   # theta alone judges
    # a short Monte-Carlo (6 runs, 30 cycles measured): the goals below sit a factor 4 from the floor either way
    short = unc.monte_carlo.model_copy(update={"runs": 6, "cycles": unc.monte_carlo.transient + 30})
    # the candidates in turn: the design nearest the floor, then the floor's own solution. With a goal they cannot
    # meet, one is still the design where it misses nothing new and measures less than the optimum (here a
    # committed figure of 100 deg), and none is where the optimum measured less (just above that goal).
    def committed(theta_deg):
        return {**mc, "models": {m: {**st_m, "theta_err_median_deg": theta_deg} for m, st_m in mc["models"].items()}}
    cases = ((4 * st["median"], mc, near, True), (st["median"] / 4, committed(100.0), near, False),
             (st["median"] / 4, committed(st["median"] / 4 * 1.0001), None, None), (4 * st["median"], mc, at, True))
    for goal, mc_opt, taken, every in cases:
        pb = r.problem.model_copy(update={"uncertainty": unc.model_copy(update={
            "monte_carlo": short, "goals": unc.goals.model_copy(update={**lenient, "theta_err_deg": goal})})})
        found = {"theta_err_deg": {"steady": dict(st)}}
        candidates = [at] if taken is at else [near, at]
        met = d.variant(pb)._floor_design({"theta_err_deg": candidates}, found, mc_opt, r, "the committed design",
                                          cycles, None, False, Jm)
        assert (met is not None) == (taken is not None)
        kept = found["theta_err_deg"]["steady"]
        assert kept["measured_missed"] == ([] if every else ["theta_err_deg"]) and kept["measured"] > 0
        lo, hi = kept["measured_interval"]
        assert lo <= kept["measured"] <= hi
        if taken is not None:
            res, mc2, sol, all_met = met
            assert all_met is every and res.verification.passed and (not missed_goals(pb, mc2, res.model)) is every
            if every:
                assert sol is taken
            else:                                     # the candidate that measured least, below the optimum's
                assert sol in (near, at) and measured(pb, mc2, res.model, "theta_err_deg") == kept["measured"] < 100
            taken = sol
            what = "the steady floor" if taken is at else "the one nearest the steady floor"
            assert f"the design is {what} of theta_err_deg" in res.solver["start"]
            assert res.plate_params().floats() == pytest.approx(taken.plate.floats())
