"""Cycles that survive a real machine: a closed plate motion, integral action, the uncertainty set, the
Monte-Carlo judge and its figures (docs/model.md section 8)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from PIL import Image

import optcycle
from optcycle.cli import main
from optcycle.problem import ProblemError
from optcycle.result import load_result
from optcycle.montecarlo import draw, monte_carlo, summarise
from optcycle.verdict import verdict

from handcalc import meets_goals

from helpers import ROOT

RESULT = ROOT / "results" / "paper" / "cycle.json"


@pytest.fixture(scope="module")
def shipped():
    return load_result(RESULT)


# --- the stage ------------------------------------------------------------------------------------

def test_the_shipped_design_closes_the_stage(shipped):
    """Net travel zero at the fixed point (alpha solved for it), and the stage stays near its start over the
    verification's transient (re-centring)."""
    v = shipped.verification
    assert abs(shipped.plate_travel) <= 1e-6 and abs(v.plate_travel) <= 1e-6
    assert v.stage_excursion <= shipped.problem.limits.stroke
    p = shipped.plate_params()
    assert p.alpha != shipped.problem.plate.alpha                 # alpha was free for the closure


def test_recentring_keeps_the_stage_home(shipped):
    from optcycle.cycle import Cycle
    from optcycle.simulator import Simulator

    sim = Simulator(Cycle(shipped.problem, shipped.model))
    law = shipped.feedback_law()
    s0 = shipped.s_star_rel() + [math.radians(2), 0.0, 0.002]
    home = sim.run(s0, law.p_star, 20, feedback=law, recentre=True)
    walks = sim.run(s0, law.p_star, 20, feedback=law, recentre=False)
    assert np.all(np.abs(home.plate_starts) < 1e-12)              # back where it started after every cycle
    assert np.max(np.abs(walks.plate_starts)) > 1e-4              # without it the corrections make it walk
    assert home.excursion < 0.05


# --- integral action ------------------------------------------------------------------------------

def test_integral_law_accumulates_the_measured_errors(shipped):
    """p_k = p* + K (m_k - s*) + K_i z_k with z_{k+1} = z_k + e_k, e the theta and X errors."""
    law = shipped.feedback_law()
    assert law.integral is not None and law.integral.errors == ("theta", "X")
    ctl = law.controller()
    m1 = law.s_star + np.array([0.01, 0.1, 0.002])
    m2 = law.s_star + np.array([-0.004, 0.0, 0.001])
    p1 = ctl.plate(m1)
    np.testing.assert_allclose(ctl.z, [0.01, 0.002])
    p2 = ctl.plate(m2)
    np.testing.assert_allclose(ctl.z, [0.006, 0.003])
    expect = law.K @ (m2 - law.s_star) + law.integral.K_i @ np.array([0.01, 0.002])
    got = np.array([p2[k] - law.p_star[k] for k in law.parameters])
    np.testing.assert_allclose(got, expect, rtol=1e-12, atol=1e-15)
    assert p1 != p2


def test_the_result_file_states_the_law(shipped):
    fb = shipped.to_dict()["feedback"]
    assert set(fb) == {"parameters", "state", "K", "integral"}
    assert fb["integral"]["errors"] == ["theta", "X"]
    assert np.array(fb["integral"]["K_i"]).shape == (len(fb["parameters"]), 2)
    assert np.array(shipped.monodromy).shape == (5, 5)             # the augmented map (s, z)


def test_the_augmented_map_is_verified(shipped):
    """The simulator's finite differences of the closed loop on (s, z) agree with the designed map."""
    v = shipped.verification
    assert v.passed, v.failures
    assert v.monodromy_agreement < 1e-5
    assert len(v.fd_multipliers) == 5 and max(abs(z.value()) for z in v.fd_multipliers) < 1


# --- the uncertainty set --------------------------------------------------------------------------

@pytest.mark.parametrize("changes, pattern", [
    ({"mu": [0.9, 0.7]}, r"uncertainty\.mu.*need 0 < min <= max"),
    ({"monte_carlo": {"runs": 5, "cycles": 10, "transient": 10}}, r"transient = 10 must be smaller than cycles = 10"),
    ({"rc": 1.5}, r"uncertainty\.rc = 1\.5"),
    ({"noise": {"theta_deg": -1.0}}, r"uncertainty\.noise\.theta_deg = -1\.0"),
    ({"models": ["flexible"]}, r"uncertainty\.models"),
])
def test_bad_uncertainty_sets_are_one_line(changes, pattern, paper_dict):
    paper_dict["uncertainty"] = {**paper_dict.get("uncertainty", {}), **changes}
    with pytest.raises(ProblemError, match=pattern):
        optcycle.load_problem(paper_dict)


def test_draws_stay_inside_the_set(paper_problem):
    pb = optcycle.load_problem()
    rng = np.random.default_rng(1)
    for _ in range(200):
        d = draw(pb, "paper", rng)
        assert abs(d.rel["rc"]) <= pb.uncertainty.rc and abs(d.rel["I"]) <= pb.uncertainty.I
        assert d.obj.rc == pytest.approx(pb.object.rc * (1 + d.rel["rc"]))
        assert d.obj.I == pytest.approx(pb.object.inertia * (1 + d.rel["I"]))


# --- the Monte-Carlo ------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def small_mc(shipped):
    return monte_carlo(shipped, runs=4, cycles=25, transient=10)


def test_monte_carlo_is_reproducible_and_order_free(shipped, small_mc):
    """Runs are seeded by (seed, run): the same figures whatever order (or worker) runs them."""
    again = monte_carlo(shipped, runs=4, cycles=25, transient=10,
                        mapper=lambda fn, tasks: [fn(*t) for t in tasks[::-1]][::-1])
    assert again["models"] == small_mc["models"]
    other = monte_carlo(shipped, runs=4, cycles=25, transient=10, seed=7)
    assert other["models"]["paper"]["theta_err_median_deg"] != small_mc["models"]["paper"]["theta_err_median_deg"]


def test_summary_counts_what_happened():
    runs = [{"survived": True, "stopped": None, "cycles": 10, "theta_err": [0.1] * 10, "X_err": [0.001] * 10,
             "slips": [False] * 9 + [True], "limits": [False] * 10, "excursion": 0.02},
            {"survived": False, "stopped": "cycle 4: collision: the disk lands at theta = 91 deg", "cycles": 3,
             "theta_err": [0.2] * 3, "X_err": [0.002] * 3, "slips": [True] * 3, "limits": [True, False, False],
             "excursion": 0.05}]
    s = summarise(runs, cycles=10, transient=2)
    assert s["survival"] == 0.5
    assert s["slip_share"] == pytest.approx(4 / 13)
    assert s["limit_share"] == pytest.approx(1 / 13)
    assert s["stage_excursion"] == 0.05
    assert s["mean_cycles_to_failure"] == pytest.approx((10 + 4) / 2)
    assert s["failures"] == {"collision": 1}
    assert s["theta_err_median_deg"] == pytest.approx(math.degrees(0.1))


def _run(cycles: int, accel_on: set[int], survived: bool = True) -> dict:
    """A hand-made run: quiet errors, no slip, ``limits.accel`` broken on the cycles ``accel_on``."""
    keys = [["limits.accel"] if k in accel_on else [] for k in range(cycles)]
    return {"survived": survived, "stopped": None, "cycles": cycles, "theta_err": [1e-3] * cycles,
            "X_err": [1e-4] * cycles, "slips": [False] * cycles, "limits": [bool(b) for b in keys],
            "limit_keys": keys, "limits_checked": ["limits.accel", "limits.apex", "limits.speed", "limits.stroke"],
            "excursion": 0.01}


def _mc(runs: list[dict], cycles: int) -> dict:
    return {"runs": len(runs), "cycles": cycles, "transient": 10, "seed": 0,
            "models": {"paper": summarise(runs, cycles=cycles, transient=10)}}


def test_broken_limits_are_counted_per_key():
    s = summarise([_run(100, {3, 50}), _run(100, set())], cycles=100, transient=10)
    assert s["limit_share"] == pytest.approx(2 / 200)
    assert s["limit_shares"] == {"limits.accel": pytest.approx(2 / 200), "limits.apex": 0.0, "limits.speed": 0.0,
                                 "limits.stroke": 0.0}


def test_a_limit_broken_on_2_of_100_cycles_misses_the_1_percent_goal(paper_problem):
    """uncertainty.goals.limits (default 1 %) judges the share of cycles breaking any limit; the failure names the
    worst key and its share; 1 of 100 meets it."""
    assert paper_problem.uncertainty.goals.limits == 0.01
    bad = verdict(paper_problem, _mc([_run(100, {3, 50})], 100))
    assert not bad.passed
    assert bad.failures == ["cycles that break a limit 2 %, goal <= 1 % (uncertainty.goals.limits): "
                            "limits.accel on 2 %"]
    assert bad.models["paper"].limit_shares["limits.accel"] == pytest.approx(0.02)
    assert bad.goals["limits"] == 0.01
    ok = verdict(paper_problem, _mc([_run(100, {7})], 100))
    assert ok.passed, ok.failures
    text = optcycle.report.robustness_summary(None, bad)
    assert "limits.accel" in text and "uncertainty.goals.limits" in text
    lines = text.splitlines()
    head = next(i for i, ln in enumerate(lines) if "limits broken, share of cycles per key" in ln)
    assert lines[head + 1].split() == ["model", "any", "limits.accel", "limits.apex", "limits.speed", "limits.stroke"]
    assert lines[head + 3].split() == ["paper", "2", "%", "2", "%", "0", "%", "0", "%", "0", "%"]


def test_the_monte_carlo_records_which_limit_a_run_breaks(shipped):
    """The stage's own limits tightened below the hop's peak speed: the runs name limits.speed, not a bare count."""
    lim = shipped.problem.limits
    speed = max(c.value for c in shipped.verification.checks if c.key == "limits.speed")
    tight = shipped.model_copy(update={"problem": shipped.problem.with_changes(
        limits={**lim.model_dump(), "speed": 0.999 * speed})})
    mc = monte_carlo(tight, runs=2, cycles=12, transient=5)
    st = mc["models"]["paper"]
    assert set(st["limit_shares"]) >= {"limits.accel", "limits.apex", "limits.speed", "limits.stroke"}
    assert st["limit_shares"]["limits.speed"] > 0 and st["limit_shares"]["limits.stroke"] == 0
    assert st["limit_share"] >= max(st["limit_shares"].values())          # any limit: at least the worst key
    rob = verdict(tight.problem, mc)
    assert any("limits.speed on" in f for f in rob.failures) == (st["limit_share"] > 0.01)


def test_the_designer_hands_out_the_monte_carlo_it_judged(shipped, monkeypatch):
    """The design's Monte-Carlo reports its runs (``mc_progress``) and gives its data to ``on_monte_carlo`` (what
    solve draws robustness.png from): the very runs its verdict judged."""
    from types import SimpleNamespace

    from optcycle.optimize.solve import Designer

    unc = shipped.problem.uncertainty.model_dump(mode="json")
    pb = shipped.problem.with_changes(uncertainty={**unc, "monte_carlo": {"runs": 2, "cycles": 12, "transient": 5}})
    designed = shipped.model_copy(update={"problem": pb, "robustness": None})
    d = Designer(pb, SimpleNamespace(plate_only=False), None)
    monkeypatch.setattr(d, "solve", lambda theta, warm, fallback: ("solution", "how"))
    monkeypatch.setattr(d, "_refine", lambda sol, how, theta: (sol, how, d))
    monkeypatch.setattr(d, "result", lambda *a, **k: designed)
    seen, counts, said = [], [], []
    d.on_monte_carlo, d.mc_progress, d.say = seen.append, lambda i, n: counts.append((i, n)), said.append
    result, _ = d.design_with_solution()
    assert counts == [(k, 6) for k in range(1, 7)]             # its 2 drawn runs and the set's 4 corners
    assert len(seen) == 1 and [r["run"] for r in seen[0]["samples"]] == [0, 1]
    assert result.robustness == verdict(pb, seen[0])
    assert said == ["verifying by simulation", "Monte-Carlo against the uncertainty set ..."]


def test_the_verdict_names_the_missed_goals(shipped, small_mc):
    bad = json.loads(json.dumps(small_mc))
    bad["models"]["paper"].update(survival=0.5, slip_share=0.2, X_err_median=0.00312)
    del bad["samples"]                                 # figures set by hand: no runs to resample behind them
    rob = verdict(shipped.problem, bad)
    assert not rob.passed
    assert any("runs surviving every cycle 50 %" in f for f in rob.failures)
    assert any("cycles that slip 20 %" in f for f in rob.failures)
    goal = shipped.problem.uncertainty.goals.X_err
    assert goal < 0.00312                          # the X goal is missed too, and said in mm as every text says it
    assert f"median |X - target| 3.12 mm, goal <= {1e3 * goal:.3g} mm (uncertainty.goals.X_err)" in rob.failures


def test_the_shipped_design_meets_its_goals(shipped):
    """The committed design's own Monte-Carlo (20 runs x 150 cycles, rc and I within 10 %, noise, jitter)."""
    rob = shipped.robustness
    assert rob is not None and rob.runs == 20 and rob.cycles == 150
    st = rob.models["paper"]
    assert rob.passed, rob.failures
    assert st.survival >= 0.975 and st.slip_share <= 0.01
    assert st.theta_err_median_deg <= 0.5 and st.X_err_median <= 0.002 and st.stage_excursion <= 0.15


def test_robustness_verb_writes_its_files(tmp_path, capsys, monkeypatch):
    from optcycle.plots import robustness as figure
    monkeypatch.setattr(figure, "BASIN_DEG", figure.BASIN_DEG[::4])       # a 3 x 3 basin (the figure's 9 x 9 is
    monkeypatch.setattr(figure, "BASIN_DEGPS", figure.BASIN_DEGPS[::4])   # about 10,000 simulated cycles)
    out = tmp_path / "rob"
    code = main(["robustness", str(RESULT), "--runs", "2", "--cycles", "12", "--out", str(out)])
    text = capsys.readouterr().out
    data = json.loads((out / "robustness.json").read_text())
    assert data["runs"] == 2 and data["cycles"] == 12 and "paper" in data["models"]
    # the verdict is the goals judged by hand on the file's own figures, and the exit code is the verdict's
    goals = load_result(RESULT).problem.uncertainty.goals.model_dump()
    assert data["goals"] == goals
    assert data["passed"] == all(meets_goals(goals, st, data.get("corners", [])) for st in data["models"].values())
    assert code == (0 if data["passed"] else 3)
    st = data["models"]["paper"]
    assert f"{100 * st['survival']:.3g} %" in text and ("goals MET" if data["passed"] else "goals MISSED") in text
    for name in ("robustness.png", "basin.png"):
        with Image.open(out / name) as im:
            assert im.size[0] >= 600 and len(im.convert("RGB").getcolors(1 << 20)) > 50


def test_robustness_of_a_problem_without_a_set_is_an_error(tmp_path, capsys):
    r = load_result(ROOT / "results" / "paper_open_loop" / "cycle.json")
    assert r.problem.uncertainty is None
    assert main(["robustness", str(ROOT / "results" / "paper_open_loop" / "cycle.json"), "--no-plots",
                 "--out", str(tmp_path)]) == 2
    assert "declares no uncertainty set" in capsys.readouterr().err


def test_the_shipped_designs_corners_survive_as_the_readme_says(shipped):
    """results/paper: every corner of the set, started on the nominal cycle, survives its 150 cycles; the README
    quotes the largest excursion among them."""
    cs = shipped.robustness.corners
    assert sorted(c.corner for c in cs) == sorted(f"rc {a} %, I {b} %" for a in ("-10", "+10") for b in ("-10", "+10"))
    assert all(c.survived and c.cycles == shipped.robustness.cycles for c in cs)
    worst = max(c.max_theta_err_deg for c in cs)
    readme = " ".join((ROOT / "README.md").read_text().split())
    assert f"every corner survives (the largest excursion {worst:.2g} deg)" in readme


def test_a_floor_just_above_the_goal_is_said_with_the_digits_that_tell_them_apart():
    """At the user's disk, 10 deg, the steady floor was 0.50019 deg against the 0.5 goal: three digits said
    '0.5 deg' above a goal of 0.5 deg."""
    from optcycle.verdict import floor_text, value_text

    steady = {"median": 0.50019, "status": "Solve_Succeeded", "radius": 0.95, "binding": [], "limits_broken": []}
    floor = {"unit": "deg", "sd": 0.038, "median": 0.0256, "status": "Solve_Succeeded", "plate": {}, "at_bounds": [],
             "steady": steady}
    text = floor_text(floor, 0.5)
    assert text.startswith("its floor is above the goal") and "is 0.5002 deg" in text
    assert "a median of 0.0256 deg" in text                   # far from the goal: three digits
    assert value_text(0.0010004, "m", 0.001) == "1.0004 mm" and value_text(0.5, "deg", 0.5) == "0.5 deg"


def _runs(n: int, cycles: int, seed: int, scale: float = 1.0) -> list[dict]:
    """``n`` synthetic runs, each with its own level of |theta| errors (rad) and |X| errors (m) over ``cycles``."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(n):
        level = scale * (1 + 0.5 * rng.standard_normal())
        out.append({"model": "paper", "theta_err": np.abs(level * 0.01 * rng.standard_normal(cycles)).tolist(),
                    "X_err": np.abs(level * 1e-3 * rng.standard_normal(cycles)).tolist()})
    return out


def test_a_medians_sampling_interval_holds_it_narrows_with_more_runs_and_repeats():
    """The interval of a pooled median over the runs resampled contains the median itself, is the same for the same
    runs, narrows as runs are added, and needs two runs."""
    from optcycle.montecarlo import median_interval

    runs = _runs(20, 150, 0)
    lo, hi = median_interval(runs, "theta_err_deg", 30)
    med = math.degrees(np.median(np.concatenate([r["theta_err"][30:] for r in runs])))
    assert lo < med < hi
    assert median_interval(runs, "theta_err_deg", 30) == (lo, hi)
    lo4, hi4 = median_interval(_runs(80, 150, 0), "theta_err_deg", 30)
    assert hi4 - lo4 < 0.75 * (hi - lo)
    xlo, xhi = median_interval(runs, "X_err", 30)
    assert 0 < xlo < np.median(np.concatenate([r["X_err"][30:] for r in runs])) < xhi < 1e-2   # in m
    assert median_interval(runs[:1], "theta_err_deg", 30) is None


def test_a_missed_error_goal_says_its_sampling_interval_and_whether_the_goal_is_inside():
    """A median |theta - target| that misses its goal is said with its 90 % interval over the runs resampled; a goal
    inside it is said to be within the Monte-Carlo's own sampling spread, and a floor's measured design likewise."""
    from optcycle.montecarlo import median_interval
    from optcycle.problem import load_problem
    from optcycle.verdict import floor_text

    pb = load_problem(ROOT / "problems" / "paper.yaml")
    runs = _runs(20, 150, 1)
    for r in runs:
        r.update(survived=True, stopped=None, cycles=150, slips=[False] * 150, limits=[False] * 150, excursion=0.0)
    st = summarise(runs, 150, 30)
    lo, hi = median_interval(runs, "theta_err_deg", 30)
    for goal, inside in ((0.5 * (st["theta_err_median_deg"] + lo), True), (0.5 * lo, False)):
        unc = pb.uncertainty.model_copy(update={"goals": pb.uncertainty.goals.model_copy(update={
            "theta_err_deg": goal, "X_err": 1.0})})
        v = verdict(pb.model_copy(update={"uncertainty": unc}),
                    {"runs": 20, "cycles": 150, "transient": 30, "seed": 0, "models": {"paper": st}, "samples": runs})
        missed = [f for f in v.failures if f.startswith("median |theta - target|")]
        assert len(missed) == 1 and "90 % interval" in missed[0] and "over its runs resampled" in missed[0]
        assert ("within the Monte-Carlo's own sampling spread" in missed[0]) == inside
    steady = {"median": 0.477, "status": "Solve_Succeeded", "radius": 0.95, "binding": [], "limits_broken": [],
              "measured": 0.51, "measured_interval": [0.47, 0.55], "measured_missed": ["theta_err_deg"]}
    floor = {"unit": "deg", "sd": 0.1, "median": 0.253, "status": "Solve_Succeeded", "plate": {}, "at_bounds": [],
             "steady": steady}
    text = floor_text(floor, 0.5)
    assert "measured at best 0.51 deg (90 % interval 0.47 deg to 0.55 deg over its runs resampled: the goal inside" in text
    assert text.endswith("so the goal is not shown out of reach")
    assert floor_text(floor, 0.5, 0.52) == text                   # another design: the candidate's figure said
    mine = floor_text(floor, 0.5, 0.51)                            # the candidate is the design: said once, in the verdict
    assert "0.51" not in mine and "this design is the one nearest it that the Monte-Carlo measured least" in mine
    assert mine.endswith("so the goal is not shown out of reach")


def test_the_monte_carlo_on_two_dask_workers_runs_the_same_runs_as_here(shipped):
    """The runs are plain data to their workers and seeded by (seed, run): two local Dask workers give the figures,
    the verdict and every run's cycles that one process gives, and the progress counts every run."""
    import optcycle.api as api

    assert api.monte_carlo_mapper(0, None) is None
    here, mc_here = api.robustness(shipped, runs=3, cycles=12)
    seen = []
    there, mc_there = api.robustness(shipped, runs=3, cycles=12, workers=2, progress=lambda i, n: seen.append((i, n)))
    assert there == here and mc_there["samples"] == mc_here["samples"] and mc_there["corners"] == mc_here["corners"]
    assert seen == [(k, 7) for k in range(1, 8)]                # 3 drawn runs and the set's 4 corners


@pytest.mark.parametrize("argv, says", [(["--workers", "-1"], "--workers = -1"),
                                        (["--workers", "2", "--scheduler", "tcp://127.0.0.1:1"], "give one")])
def test_bad_executor_options_are_one_line_and_exit_2(capsys, argv, says):
    code = main(["robustness", str(ROOT / "results" / "paper" / "cycle.json"), "--no-plots", *argv])
    err = capsys.readouterr().err
    assert code == 2 and says in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err
    code = main(["solve", "--no-plots", *argv])
    err = capsys.readouterr().err
    assert code == 2 and says in err and len(err.strip().splitlines()) == 1
