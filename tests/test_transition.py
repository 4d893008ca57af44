"""Transitions between designed cycles (issue 17 item 4): the multi-cycle NLP, the simulator's verdict on its
plan, the Monte-Carlo, transition.json, the setpoints and the verb. On the nominal paper problem (designs of
seconds); the robust cases are measured by bench/transition_cases.py."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from optcycle import api
from optcycle.cli import main
from optcycle.result import ResultError
from optcycle.transitions import Schedule, TransitionError, monte_carlo, plan_between, shifted_law
from optcycle.transitionfile import load_transition
from optcycle.verification import SETTLED

PROBLEM = "problems/paper_nominal.yaml"


@pytest.fixture(scope="module")
def ends():
    pb = api.load_problem(PROBLEM)
    return pb, api.design(pb, 5.0), api.design(pb, -5.0)


@pytest.fixture(scope="module")
def move(ends):
    pb, A, B = ends
    return api.transition(pb, (5.0, None), (-5.0, None), 10, designs=(A, B))


def test_the_plan_joins_the_two_fixed_points_inside_the_bounds(ends, move):
    pb, A, B = ends
    assert move.solver["status"] == "Solve_Succeeded"
    S = move.plan_states()
    assert S.shape == (11, 3)
    assert np.allclose(S[0], A.s_star(), atol=1e-12) and np.allclose(S[-1], B.s_star(), atol=1e-12)
    assert math.degrees(S[5, 0]) < 4.0                       # it does move: halfway is well below the start
    for plate in move.plates():
        for k, (lo, hi) in pb.bounds.items():
            assert lo - 1e-9 <= plate[k] <= hi + 1e-9


def test_the_simulator_runs_the_plan_into_the_end_cycle(move):
    v = move.verification
    assert v.passed, v.failures
    assert v.arrival_distance < SETTLED and v.final_theta_error < 1e-4
    assert len(v.states) == v.pre + move.cycles + v.settle + 1
    # every cycle of the noise-free run starts where the plan says (the simulator, not the NLP's integration)
    S = np.asarray(v.states)[v.pre:v.pre + move.cycles + 1]
    assert np.max(np.abs(S[:, 0] - move.plan_states()[:, 0])) < 1e-6


def test_one_cycle_is_not_enough_and_says_what_to_try(ends):
    pb, A, B = ends
    with pytest.raises(TransitionError, match=r"no transition from theta 5 deg.*within 1 cycle \(IPOPT: .*\); try --cycles 2"):
        api.transition(pb, (5.0, None), (-5.0, None), 1, designs=(A, B))


def test_schedule_runs_the_start_law_then_the_plan_then_the_end_law(ends, move):
    _, A, B = ends
    plates = move.plates()
    from optcycle.optimize.transition import Plan
    plan = Plan("", True, 0, 0.0, plates, move.plan_states() - [0, 0, B.origin], np.array([c.dt3 for c in move.plan]))
    from optcycle.transitions import schedule
    ctl = schedule(plan, shifted_law(A, B.origin), B, 2).controller()
    sA, sB = A.s_star_rel(), B.s_star_rel()
    got = [ctl.plate(sA), ctl.plate(sA)] + [ctl.plate(s) for s in plan.states[:-1]] + [ctl.plate(sB)]
    assert got[0].floats() == pytest.approx(A.plate_params().floats())          # at A's fixed point: A's p*
    assert got[2].floats() == pytest.approx(plates[0].floats())                 # on the plan: the plan's plate
    assert got[-1].floats() == pytest.approx(B.plate_params().floats())         # then B's p*
    off = ctl.controller()
    off.k = 2
    moved = off.plate(plan.states[0] + [0.01, 0.0, 0.0])                        # off the plan: K_B corrects it
    K = np.array(B.feedback.K)
    for name, dk in zip(B.feedback.parameters, K @ [0.01, 0.0, 0.0]):
        assert moved[name] == pytest.approx(plates[0][name] + dk)
    assert isinstance(Schedule(None, 0, [], plates[0]).controller().plate(sB), type(plates[0]))


def test_monte_carlo_with_little_noise_reaches_the_end_cycle(ends, move):
    pb, A, B = ends
    small = {"noise": {"theta_deg": 0.01, "dtheta_degps": 0.1, "X": 1e-5}, "jitter": {"dt1": 1e-6, "dt2": 1e-7}}
    pbu = B.problem.with_changes(uncertainty=small)
    Bu = B.model_copy(update={"problem": pbu})
    plan = plan_between(pbu, A.s_star_rel(), Bu, 10, A.plate_params())
    mc = monte_carlo(pbu, Bu, plan, shifted_law(A, B.origin), runs=2)
    assert mc.share == 1.0 and mc.passed and mc.slipped == 0.0
    assert len(mc.theta) == 2 and len(mc.theta[0]) == mc.pre + 10 + mc.settle + 1
    assert abs(mc.theta[0][-1] - B.fixed_point["theta"]) < math.radians(0.1)


def test_transition_json_round_trips_and_a_bad_one_is_one_line(move, tmp_path):
    path = move.save(tmp_path / "transition.json")
    back = load_transition(path)
    assert back == move
    data = json.loads(path.read_text())
    data["plan"][0]["dt3"] = -1.0
    (tmp_path / "bad.json").write_text(json.dumps(data))
    with pytest.raises(ResultError) as exc:
        load_transition(tmp_path / "bad.json")
    assert "plan.0.dt3" in str(exc.value).replace("[", ".").replace("]", "") and "\n" not in str(exc.value)
    (tmp_path / "cycle.json").write_text(json.dumps({"version": 2}))
    with pytest.raises(ResultError, match="not an optcycle transition"):
        load_transition(tmp_path / "cycle.json")


def test_setpoints_are_the_planned_plates_in_sequence(move):
    sp = move.setpoints(rate_hz=1000.0)
    periods = [sum(float(s.T) for s in (p.segment("roll"), p.segment("hop"))) + c.dt3
               for p, c in zip(move.plates(), move.plan)]
    assert sp.info["cycles"] == 10 and sp.info["period_s"] == pytest.approx(sum(periods))
    assert sp.X[-1, 0] == pytest.approx(sp.X[0, 0], abs=1e-9) and abs(sp.X[-1, 1]) < 1e-9    # back, at rest
    i = int(np.searchsorted(sp.t, periods[0] + 0.5 * move.plates()[1]["dt1"]))   # mid-roll of the second cycle
    assert sp.X[i, 1] > 0 and sp.Y[i, 0] == pytest.approx(move.problem.plate.y1)
    assert "cycle 10: dt1 = " in sp.to_csv()


def test_the_verb_writes_its_files_or_one_line(ends, tmp_path, capsys):
    _, A, B = ends
    A.save(tmp_path / "a.json")
    B.save(tmp_path / "b.json")
    out = tmp_path / "move"
    code = main(["transition", PROBLEM, "--from", "5", "--to", "-5", "--from-result", str(tmp_path / "a.json"),
                 "--to-result", str(tmp_path / "b.json"), "--out", str(out), "--no-plots", "--quiet"])
    assert code == 0 and load_transition(out / "transition.json").verification.passed
    assert (out / "setpoints.csv").is_file()
    capsys.readouterr()
    code = main(["transition", PROBLEM, "--from", "5,abc", "--to", "-5", "--out", str(tmp_path / "bad")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and err.count("\n") == 0 and "--from '5,abc'" in err and not (tmp_path / "bad").exists()
    code = main(["transition", PROBLEM, "--from", "5", "--to=-5", "--cycles", "0", "--out", str(tmp_path / "bad")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and err.count("\n") == 0 and "cycles = 0" in err and not (tmp_path / "bad").exists()


@pytest.fixture(scope="module")
def into_cycle():
    pb = api.load_problem(PROBLEM)
    return pb, api.design(pb, 5.0, 0.1)


def test_start_up_from_rest_reaches_the_cycle_in_the_fewest_cycles_tried(into_cycle):
    pb, B = into_cycle
    su = api.startup(pb, (5.0, 0.1), design_=B)
    assert su.kind == "start-up" and su.start is None and su.cycles == 5          # 5 is the first of the ladder
    assert su.start_state == {"theta": 0.0, "dtheta": 0.0, "X": 0.0}              # the problem's initial: state
    assert su.verification.passed and su.verification.pre == 0
    S = np.asarray(su.verification.states)
    assert np.allclose(S[0], 0.0) and abs(S[5, 2] - 0.1) < 1e-6 and abs(S[-1, 0] - B.fixed_point["theta"]) < 1e-4


def test_a_start_up_that_cannot_be_found_says_so(into_cycle):
    pb, B = into_cycle
    far = pb.with_changes(initial={"theta_deg": 0.0, "dtheta_degps": 0.0, "X": -50.0})  # 50 m in one cycle
    with pytest.raises(TransitionError, match=r"start-up: no start-up from the initial state .* within 1 cycles "
                                              r"\(IPOPT: .*\); try more cycles"):
        api.startup(far, (5.0, 0.1), (1,), design_=B)


def test_solve_startup_reports_the_start_up_in_its_summary(tmp_path, capsys):
    out = tmp_path / "solve"
    code = main(["solve", PROBLEM, "--x", "0.1", "--startup", "--no-plots", "--json", "--out", str(out)])
    data = json.loads(capsys.readouterr().out)
    assert code == 0 and data["startup"].startswith("start-up: 5 cycles from the initial state (Solve_Succeeded; "
                                                    "simulator PASSED)")
    su = load_transition(out / "startup" / "transition.json")
    assert su.kind == "start-up" and su.end.fixed_point == data["fixed_point"]


@pytest.mark.parametrize("folder", ["rigid/transition_5_-5", "paper/transition_5_15", "paper/startup"])
def test_a_committed_transitions_share_is_its_runs_outcomes_and_every_miss_names_its_machines_own_errors(folder):
    """results/<folder>/transition.json: the share is the count of runs 'reached' over the runs, judged against the
    goal; a run 'not there' states its errors and the same machine's on the end cycle, and is beyond both the band
    and those (docs/transition.md, the Monte-Carlo)."""
    import re
    from pathlib import Path

    from optcycle.transitionfile import load_transition

    path = Path(__file__).resolve().parents[1] / "results" / folder / "transition.json"
    mc = load_transition(path).monte_carlo
    assert mc.share == pytest.approx(sum(o == "reached" for o in mc.outcomes) / mc.runs)
    assert mc.passed == (mc.share >= mc.goal) and mc.runs == 60
    for o in mc.outcomes:
        if o.startswith("not there"):
            th, X, own_th, own_X = map(float, re.findall(r"([\d.]+) (?:deg|mm)", o))
            assert (th > max(mc.band_deg, own_th) - 0.005
                    or X > max(1e3 * mc.band_X, own_X) - 0.005), o
