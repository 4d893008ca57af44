"""The robust pipeline's pure pieces against hand computations (docs/model.md sections 8, 9): the scenario
copies of the shipped set, the ladder's simpler problem, the limited quantities, the back-off and the gains'
summary line. No NLP is built here."""

from __future__ import annotations


import numpy as np
import pytest

from optcycle.optimize.ladder import rungs
from optcycle.optimize.robust import backed_off, gain_text, limited_quantities
from optcycle.optimize.scenarios import NOMINAL_WEIGHT, scenarios, weights
from optcycle.problem import load_problem

from helpers import ROOT

I0 = 0.3 * 0.05**2 / 2
"""The article's disk: I = m r^2 / 2 = 3.75e-4 kg m^2 (problems/paper.yaml leaves I to the default)."""
CORNERS = [("rc-10%,I-10%", 0.027, 0.9 * I0), ("rc-10%,I+10%", 0.027, 1.1 * I0),
           ("rc+10%,I-10%", 0.033, 0.9 * I0), ("rc+10%,I+10%", 0.033, 1.1 * I0)]
"""problems/paper.yaml's set by hand: rc = 0.03 m and I within 10 %, every corner."""


def _listed(copies):
    return [(c.name, c.model, pytest.approx(c.obj.rc, abs=1e-15), pytest.approx(c.obj.inertia, rel=1e-12), not c.corner)
            for c in copies]


def test_the_scenarios_of_the_shipped_set_are_its_corners(paper_problem):
    assert not paper_problem.uncertainty.models                # the problem's own model only
    got = scenarios(paper_problem, "paper", robust=True)
    assert _listed(got) == [("nominal", "paper", 0.03, I0, True)] + [(n, "paper", rc, I, False) for n, rc, I in CORNERS]
    for c in got:                                                  # nothing else of the disk moves
        assert (c.obj.m, c.obj.r, c.obj.mu, c.obj.g) == (0.3, 0.05, 0.8, 9.81)
    assert _listed(scenarios(paper_problem, "paper", robust=False)) == [("nominal", "paper", 0.03, I0, True)]
    assert len(scenarios(paper_problem.with_changes(uncertainty=None), "paper", robust=True)) == 1


def test_the_scenarios_of_two_models_are_each_models_nominal_and_corners(paper_dict):
    paper_dict["uncertainty"]["models"] = ["paper", "rigid"]
    got = scenarios(load_problem(paper_dict), "paper", robust=True)
    assert _listed(got) == ([("nominal", "paper", 0.03, I0, True)] + [(n, "paper", rc, I, False) for n, rc, I in CORNERS]
                            + [("rigid", "rigid", 0.03, I0, True)]
                            + [(f"rigid:{n}", "rigid", rc, I, False) for n, rc, I in CORNERS])


def test_the_copies_weights_are_the_mean_over_the_set_as_the_monte_carlo_draws_it(paper_problem, paper_dict):
    """A quadratic of the relative errors drawn uniformly in the set (as the Monte-Carlo draws them) has the mean
    the copies' weights give: checked against the exact mean of random quadratics in 2 and 3 errors."""
    import itertools

    rng = np.random.default_rng(3)
    for d in (2, 3):
        corners = [np.array(c) for c in itertools.product((-1.0, 1.0), repeat=d)]
        for _ in range(5):
            g, H = rng.normal(size=d), rng.normal(size=(d, d))
            H = H + H.T
            f = lambda u: 1.0 + g @ u + 0.5 * u @ H @ u
            exact = 1.0 + np.trace(H) / 6                  # E[u_k^2] = 1/3 on [-1, 1], cross terms vanish
            corner_w = (1 - NOMINAL_WEIGHT) / len(corners)
            assert NOMINAL_WEIGHT * f(np.zeros(d)) + corner_w * sum(f(c) for c in corners) == pytest.approx(exact)
    w = weights(scenarios(paper_problem, "paper", robust=True))
    assert w == pytest.approx([2 / 3] + [1 / 12] * 4)
    paper_dict["uncertainty"]["models"] = ["paper", "rigid"]          # every model alike
    w2 = weights(scenarios(load_problem(paper_dict), "paper", robust=True))
    assert w2 == pytest.approx([1 / 3] + [1 / 24] * 4 + [1 / 3] + [1 / 24] * 4) and sum(w2) == pytest.approx(1.0)
    assert weights(scenarios(paper_problem, "paper", robust=False)) == [1.0]
    copies = scenarios(load_problem(paper_dict), "paper", robust=True)      # the weights follow the copies, not
    assert weights(copies[::-1]) == pytest.approx(w2[::-1])                 # their order
    with pytest.raises(ValueError, match="exactly one unperturbed copy"):
        weights(copies[1:])


def test_the_ladder_starts_a_robust_or_integral_design_from_the_blind_optimum(paper_problem):
    """docs/model.md section 8 step 1: the nominal open-loop cycle with jury and no start-up defect, nothing else
    of the problem changed; the simple problems have no rung."""
    ((simple, open_loop),) = rungs(paper_problem)
    assert open_loop is True
    assert simple.uncertainty is None and simple.feedback is None
    assert (simple.design.objective, simple.design.defect_weight) == ("jury", 0.0)
    assert simple.design.model_dump() == {**paper_problem.design.model_dump(), "objective": "jury", "defect_weight": 0.0}
    assert (simple.plate, simple.limits, simple.object, simple.target) == \
        (paper_problem.plate, paper_problem.limits, paper_problem.object, paper_problem.target)
    integral_only = paper_problem.with_changes(uncertainty=None)
    assert len(rungs(integral_only)) == 1
    for name in ("paper_nominal", "paper_open_loop"):
        assert rungs(load_problem(f"problems/{name}.yaml")) == []
    assert rungs(paper_problem.with_changes(feedback=None)) == []   # a blind robust design: nothing simpler


def test_the_limited_quantities_are_the_documented_rows(paper_problem):
    """docs/model.md section 9: the roll's and the hop's friction ratios against object.mu, the apex, the landing
    inclination, the peak speed, acceleration and stroke of roll, hop and return (problems/paper.yaml's limits)."""
    expect = [("roll_friction_ratio", "object.mu", 0.8), ("hop_friction_ratio", "object.mu", 0.8),
              ("apex", "limits.apex", 1.0), ("landing_deg", "limits.max_landing_deg", 80.0)]
    for seg in ("roll", "hop", "return"):
        expect += [(f"{seg}_speed", "limits.speed", 4.0), (f"{seg}_accel", "limits.accel", 400.0),
                   (f"{seg}_stroke", "limits.stroke", 0.3)]
    assert limited_quantities(paper_problem) == expect


def _row(key, value, sd, limit, quantity="q", copy="sc1"):
    return {"copy": copy, "quantity": quantity, "key": key, "value": value, "sd": sd, "limit": limit}


def test_back_off_raises_the_friction_margin_by_the_predicted_spread(paper_problem):
    """|f|/N at 0.7 with sd 0.1 against mu = 0.8: 3 sd reach 1.0, 0.2 beyond; the cone must keep the mean at
    0.7 - 0.2 = 0.5, a margin of 1 - 0.5 / 0.8 = 0.375 (above the problem's 0.25)."""
    tighter = backed_off(paper_problem, {"rows": [_row("object.mu", 0.7, 0.1, 0.8)]})
    assert tighter.design.friction_margin == pytest.approx(0.375, abs=1e-12)
    assert tighter.limits == paper_problem.limits
    # a spread that needs less than the problem's own margin leaves it: 0.75 + 0.03 is inside 0.8
    assert backed_off(paper_problem, {"rows": [_row("object.mu", 0.75, 0.01, 0.8)]}) is None


def test_back_off_takes_the_worst_row_of_a_key_and_leaves_a_limit_the_spread_alone_exceeds(paper_problem):
    rows = [_row("limits.speed", 3.9, 0.1, 4.0, copy="sc1"),      # 0.2 beyond: 4 - 1.05 x 0.2 = 3.79
            _row("limits.speed", 3.95, 0.1, 4.0, copy="sc2"),     # 0.25 beyond: 4 - 1.05 x 0.25 = 3.7375 (worst)
            _row("limits.accel", 390.0, 200.0, 400.0)]             # 590 beyond: 400 - 619.5 < 0, left at 400
    tighter = backed_off(paper_problem, {"rows": rows})
    assert tighter.limits.speed == pytest.approx(3.7375, abs=1e-12)
    assert tighter.limits.accel == 400.0 and tighter.limits.stroke == 0.3
    assert tighter.design.friction_margin == 0.25


def test_the_gain_summary_states_the_worst_copy_and_the_broken_rows():
    info = {"status": "Solve_Succeeded", "iterations": 12, "radii": [0.9, 0.93], "sd_theta_deg": [0.2, 0.31],
            "rows": [_row("limits.accel", 300.0, 10.0, 400.0, quantity="hop_accel")]}
    assert gain_text(info) == ("gains by the H2 NLP on 2 copies (Solve_Succeeded, 12 iterations; worst closed-loop "
                               "radius 0.93, predicted sd(theta) up to 0.31 deg; every limit held at mean + 3 sd)")
    info["rows"].append(_row("limits.speed", 3.9, 0.1, 4.0, quantity="hop_speed", copy="sc3"))
    info["unreachable"] = ["copy sc1: the multiplier +1 is out of reach"]
    assert gain_text(info).endswith("predicted sd(theta) up to 0.31 deg; mean + 3 sd beyond limits.speed (hop_speed, "
                                    "copy sc3)); copy sc1: the multiplier +1 is out of reach")
    failed = {"status": "no stabilising gain found", "iterations": 3, "radii": [1.2], "sd_theta_deg": [float("inf")],
              "rows": [], "note": "the smallest worst radius the certifying phase found is 1.2"}
    assert gain_text(failed) == ("gains by the H2 NLP on 1 copy (no stabilising gain found, 3 iterations; worst "
                                 "closed-loop radius 1.2, predicted sd(theta) up to inf deg; the smallest worst radius "
                                 "the certifying phase found is 1.2)")


def test_the_monte_carlo_runs_every_corner_and_a_fall_misses_the_survival_goal():
    """paper.yaml's set (rc and I within 10 %): four corners, each sign of each; a corner that falls is a
    missed goal named by its corner, one that survives is not."""
    from optcycle import montecarlo, verdict

    pb = load_problem()                                   # the shipped paper problem
    got = sorted(tuple(sorted(c.items())) for c in montecarlo.corners(pb))
    assert got == sorted(tuple(sorted({"rc": a, "I": b, "r": 0.0}.items())) for a in (-0.1, 0.1) for b in (-0.1, 0.1))
    st = {"runs": 2, "survival": 1.0, "slip_share": 0.0, "limit_share": 0.0, "limit_shares": {},
          "theta_err_median_deg": 0.1, "theta_err_p95_deg": 0.2, "X_err_median": 1e-4, "X_err_p95": 2e-4,
          "stage_excursion": 0.01, "mean_cycles_to_failure": 10.0, "failures": {}}
    corner = {"model": "paper", "corner": "rc +10 %, I -10 %", "survived": True, "stopped": None, "cycles": 10,
              "max_theta_err_deg": 3.0}
    mc = {"runs": 2, "cycles": 10, "transient": 2, "seed": 0, "models": {"paper": st}, "corners": [corner]}
    assert verdict.verdict(pb, mc).passed
    fell = {**corner, "survived": False, "stopped": "cycle 5: collision: ...", "cycles": 4}
    v = verdict.verdict(pb, {**mc, "corners": [corner, fell]})
    assert not v.passed and v.failures == ["the set's corner rc +10 %, I -10 %, started on the nominal cycle, falls "
                                           "in cycle 5: collision: ... (uncertainty.goals.survival)"]
    assert [c.survived for c in v.corners] == [True, False]
    held = verdict.verdict(pb, {**mc, "corners": [corner, fell], "corners_hold": {"paper": 0.6875}})
    assert held.failures == ["the set's corner rc +10 %, I -10 %, started on the nominal cycle, falls in cycle 5: "
                             "collision: ... (uncertainty.goals.survival); every corner survives within 68.8 % of "
                             "the set: rc within 6.9 %, I within 6.9 %"]
    assert held.corners_hold == {"paper": 0.6875}


def test_the_largest_share_of_the_set_that_holds_is_bisected_on_the_corner_runs(monkeypatch):
    """A machine whose every corner survives up to 7 % errors and falls beyond: the share found is the largest
    bisection point at or below 0.7 of paper.yaml's 10 % set, each step running every corner scaled to it with
    the corner runs' own noise streams (run numbers after the drawn runs)."""
    from types import SimpleNamespace

    from optcycle import montecarlo, verdict

    pb = load_problem()
    calls = []

    def fake_run(result, run, cycles, seed, model, rel):
        calls.append((run, rel))
        return {"survived": max(abs(v) for v in rel.values()) <= 0.07 + 1e-12}
    monkeypatch.setattr(montecarlo, "run_one", fake_run)
    share = montecarlo._largest_share(SimpleNamespace(problem=pb), 20, 150, 0, "paper", None)
    step = 1 / 2 ** montecarlo.HOLD_STEPS
    assert 0.7 - step < share <= 0.7
    assert len(calls) == 4 * montecarlo.HOLD_STEPS
    assert sorted({run for run, _ in calls}) == [20, 21, 22, 23]
    assert verdict.hold_text(pb.uncertainty, 0.0).startswith("no share of the set")


def test_a_mode_out_of_reach_is_named_in_the_one_line_of_an_exit_4(tmp_path, capsys, monkeypatch):
    """A design whose best cycle is unstable because a mode is out of reach of the declared feedback (rigid 0 deg
    with dx1, dy2, measured 2026-12-18): the exit-4 line names the mode, the copies and the parameter that would reach
    it, as the result records it (``solver.unreachable``, read back from the written file). The design is stubbed:
    the committed paper design with an unstable radius and that record."""
    import optcycle
    from optcycle import api
    from optcycle.cli import main
    from optcycle.optimize.robust import _unreachable_text

    said = "copies nominal, sc1: " + _unreachable_text(1.0 + 0j, ("dx1", "dy2"), ["dx2"])
    r = optcycle.load_result(ROOT / "results" / "paper" / "cycle.json")
    assert api.unreachable_modes(r) == []
    bad = r.model_copy(update={"spectral_radius": 1.47, "solver": {**r.solver, "unreachable": [said]}})
    assert api.unreachable_modes(bad) == [said]
    monkeypatch.setattr(api, "design", lambda *a, **k: bad)
    code = main(["solve", "--no-plots", "--quiet", "--out", str(tmp_path)])
    err = capsys.readouterr().err
    assert code == 4 and err.count("\n") == 1
    assert "spectral radius 1.47; copies nominal, sc1: the multiplier +1 (|z| = 1) is out of reach of feedback on dx1, dy2 " \
           "(feedback.parameters); feedback on dx2 would reach it (written to" in err
    assert api.unreachable_modes(tmp_path / "cycle.json") == [said]          # the written file keeps it


def test_every_monte_carlo_goal_is_one_row_of_the_goals_table():
    """`montecarlo.GOALS` holds each goal of `uncertainty.goals` once, and each row's figures are what `summarise`
    computes and the result file keeps: a goal added to the problem file without its row fails here."""
    from optcycle import montecarlo
    from optcycle.problem.sections import GoalsSpec
    from optcycle.records import RobustnessStats

    keys = [g.key for g in montecarlo.GOALS]
    assert sorted(keys) == sorted(GoalsSpec.model_fields) and len(set(keys)) == len(keys)
    run = {"survived": True, "cycles": 4, "slips": [0, 1, 0, 0], "limits": [0] * 4, "excursion": 0.01,
           "theta_err": [0.1, 0.02, 0.01, 0.03], "X_err": [0.5, 0.001, 0.002, 0.003], "stopped": None}
    st = montecarlo.summarise([run], 4, 1)
    figures = [g.figure for g in montecarlo.GOALS] + [g.p95 for g in montecarlo.ERRORS.values()]
    assert set(figures) <= set(st) & set(RobustnessStats.model_fields)
    assert st["theta_err_median_deg"] == pytest.approx(np.degrees(0.02))       # after the transient, in degrees
    assert st["X_err_median"] == pytest.approx(0.002) and st["slip_share"] == pytest.approx(0.25)
