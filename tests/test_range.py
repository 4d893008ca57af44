"""The controllable range (issue 8): ``optcycle range`` / ``optcycle.range_map``, ``range.json``, the Dask
the committed paper map (the Dask executor: test_range_parallel.py).

Sized for CI on 2 cores: the committed map is checked from its files (three of its points re-verified by
the simulator).
"""

from __future__ import annotations

import copy
import json
import math

import pytest

import optcycle
from optcycle.continuation import parse_limit, parse_theta, point_dir, seed_of
from optcycle.rangepoint import attempt, classify, problem_at, structure_key
from optcycle.ranges import (RESOLUTION_DEG, STATUSES, RangeError, RangePoint, load_range, reach_of)

from helpers import ROOT, NOMINAL, run as _run

PAPER_MAP = ROOT / "results" / "paper_nominal" / "range"


# --- input ---------------------------------------------------------------------------------------------

def test_theta_grid_includes_stop():
    assert len(parse_theta("-60:60:1").values()) == 121
    assert parse_theta("0:1:0.3").values() == [0.0, 0.3, 0.6, 0.9]
    assert parse_theta("5:5:1").values() == [5.0]
    assert seed_of(parse_theta("-60:60:1").values(), 5.0) == 5.0
    assert seed_of([0.0, 2.0, 4.0], 3.0) == 2.0          # a tie goes to the smaller target


@pytest.mark.parametrize("text, words", [
    ("3:5", "expected START:STOP:STEP"), ("a:b:c", "expected START:STOP:STEP"), ("0:10:0", "must be positive"),
    ("10:0:1", "is below START"), ("-95:0:1", "(-90, 90)"), ("0:nan:1", "finite")])
def test_bad_theta_is_one_line(capsys, text, words):
    code, out, err = _run(capsys, ["range", "--theta", text, "--workers", "0"])
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and words in err and "--theta" in err


@pytest.mark.parametrize("text, words", [
    ("jerk=3", "unknown limit 'jerk'; sweepable: accel (m/s^2)"), ("accel", "expected NAME=V1,V2"),
    ("accel=1,x", "must be numbers in m/s^2"), ("accel=-1", "positive"), ("accel=1,1", "appears twice")])
def test_bad_limit_is_one_line(capsys, text, words):
    code, out, err = _run(capsys, ["range", "--theta", "0:1:1", "--limit", text, "--workers", "0"])
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and words in err


def test_workers_and_scheduler_together_is_bad_input(capsys):
    code, _, err = _run(capsys, ["range", "--theta", "0:1:1", "--workers", "2", "--scheduler", "tcp://x:1"])
    assert code == 2 and "give one" in err and err.count("\n") == 1


def test_structure_key_ignores_what_a_variant_changes(paper_problem):
    swept = problem_at(paper_problem, "accel", 123.0)
    assert swept.limits.accel == 123.0
    assert structure_key(swept) == structure_key(optcycle.with_target(paper_problem, 20.0))
    assert structure_key(swept) == structure_key(paper_problem)
    other = paper_problem.with_changes(discretisation={"roll": {"nodes": 2, "steps": 8},
                                                       "hop": {"nodes": 1, "steps": 4}})
    assert structure_key(other) != structure_key(paper_problem)


def test_what_a_view_may_not_change_is_in_the_structure_key(paper_problem):
    """Problem.structure is what a built NLP bakes in; a map's cache key must change with each part of it, and
    with nothing a view may change (limits, bounds, the gain bound, friction, target)."""
    free = paper_problem.with_changes(limits={**paper_problem.limits.model_dump(), "accel": 99.0}, bounds={},
                                      object={**paper_problem.object.model_dump(), "mu": 0.5},
                                      feedback={**paper_problem.feedback.model_dump(), "max_correction": 0.01},
                                      design={**paper_problem.design.model_dump(), "nonnormality": 0.5,
                                              "friction_margin": 0.2, "multistarts": 3})
    assert free.structure() == paper_problem.structure()
    paper_problem.same_structure(free)
    baked = {"object": {**paper_problem.object.model_dump(), "rc": 0.9 * paper_problem.object.rc},
             "model": "rigid", "stage": {**paper_problem.stage.model_dump(), "closed": False},
             "discretisation": {"roll": {"nodes": 2, "steps": 8}, "hop": {"nodes": 1, "steps": 4}},
             "design": {**paper_problem.design.model_dump(), "tol": 1e-6},          # IPOPT's, built into the solver
             "limits": {**paper_problem.limits.model_dump(), "n_min": 0.2}}          # the guard N = n_min
    declared = paper_problem.with_changes(limits={**paper_problem.limits.model_dump(), "jerk": 1e5})
    with pytest.raises(ValueError, match="differs from 'paper' in limits"):    # a limit more is a parameter more
        paper_problem.same_structure(declared)
    for key, value in baked.items():
        other = paper_problem.with_changes(**{key: value})
        assert structure_key(other) != structure_key(paper_problem)
        with pytest.raises(ValueError, match=f"differs from 'paper' in {key}"):
            paper_problem.same_structure(other)


def test_point_dirs_are_stable():
    lim = parse_limit("accel=100,400")
    assert point_dir(lim, 100.0, 5.25) == "points/accel_100/theta_+5.25"
    assert point_dir(None, None, -60.0) == "points/theta_-60.00"


# --- the reachable set -------------------------------------------------------------------------------

def _pt(theta, status, rho=0.1):
    designed = status in ("verified", "verification_failed")
    return RangePoint(theta_deg=theta, limit_value=1.0, kind="grid", chain=0, status=status,
                      reason="" if status == "verified" else f"{status} here",
                      spectral_radius=rho if designed else None,
                      cycle=f"points/theta_{theta:+.2f}/cycle.json" if designed else None)


def test_reach_is_the_verified_stretch_around_the_seed():
    pts = [_pt(-3, "no_cycle"), _pt(-2, "verified"), _pt(-1.75, "verification_failed"), _pt(-1, "verified"),
           _pt(0, "verified"), _pt(1, "verified"), _pt(1.25, "limit_active"), _pt(2, "verified")]
    r = reach_of(pts, 1.0, 0.0)
    assert r.interval == [-1.0, 1.0]
    assert r.lower.failed_deg == -1.75 and r.lower.status == "verification_failed"
    assert r.upper.failed_deg == 1.25 and r.upper.bracket_deg == 0.25 and r.upper.reason == "limit_active here"
    assert r.intervals == [[-2.0, -2.0], [-1.0, 1.0], [2.0, 2.0]]
    assert r.counts == {"verified": 5, "verification_failed": 1, "limit_active": 1, "no_cycle": 1}
    assert reach_of(pts, 1.0, -3.0).interval is None
    whole = reach_of([_pt(0, "verified"), _pt(1, "verified")], 1.0, 0.0)
    assert whole.lower.failed_deg is None and whole.upper.failed_deg is None


# --- the committed paper map -----------------------------------------------------------------------------

def test_paper_map_is_complete_and_every_failure_has_a_reason(paper_map):
    assert paper_map.name == "paper_nominal" and paper_map.limit.name == "accel"
    assert paper_map.limit.values == [100.0, 200.0, 400.0]
    assert (paper_map.theta.start, paper_map.theta.stop, paper_map.theta.step) == (-60.0, 60.0, 1.0)
    assert paper_map.problem == optcycle.load_problem(NOMINAL)   # the shipped problem, unchanged
    for v in paper_map.limit.values:
        grid = [p for p in paper_map.points_at(v) if p.kind == "grid"]
        assert [p.theta_deg for p in grid] == [float(t) for t in range(-60, 61)]
    for p in paper_map.points:
        assert p.status in STATUSES and p.status != "error"
        assert (p.status == "verified") == (p.reason == "")
        if p.cycle is not None:
            assert (PAPER_MAP / p.cycle).is_file(), p.cycle
    listed = {p.cycle for p in paper_map.points if p.cycle}
    on_disk = {str(f.relative_to(PAPER_MAP)) for f in (PAPER_MAP / "points").rglob("cycle.json")}
    assert listed == on_disk                                   # no stale point files
    rows = (PAPER_MAP / "range.csv").read_text().splitlines()
    assert len(rows) == 1 + len(paper_map.points) and rows[0].startswith("limit,limit_value,theta_deg")


def test_paper_map_boundaries_are_bracketed_to_a_quarter_degree(paper_map):
    for r in paper_map.reach:
        assert r.interval is not None, f"no verified interval at accel = {r.limit_value}"
        assert r.interval[0] <= paper_map.seed_deg <= r.interval[1]
        for b in (r.lower, r.upper):
            if b.failed_deg is not None:
                assert b.bracket_deg <= RESOLUTION_DEG + 1e-9, (r.limit_value, b)
                assert b.reason
            else:
                assert b.verified_deg in (paper_map.theta.start, paper_map.theta.stop)


def _picks(paper_map):
    """Three points the test picks: the seed at the smallest limit, the upper boundary's last verified point
    at the largest, and the verified point farthest from the seed at the middle one."""
    lo, mid, hi = paper_map.limit.values
    seed = next(p for p in paper_map.points_at(lo) if p.theta_deg == paper_map.seed_deg)
    edge = paper_map.reach[2].upper.verified_deg
    boundary = next(p for p in paper_map.points_at(hi) if p.theta_deg == edge)
    far = max((p for p in paper_map.points_at(mid) if p.verified), key=lambda p: abs(p.theta_deg - paper_map.seed_deg))
    return [seed, boundary, far]


@pytest.mark.slow
def test_three_points_reverified_from_their_files(paper_map):
    for p in _picks(paper_map):
        path = PAPER_MAP / p.cycle
        stored = optcycle.load_result(path)
        assert math.isclose(stored.spectral_radius, p.spectral_radius, rel_tol=0, abs_tol=1e-12)
        assert stored.problem.limits.accel == p.limit_value
        assert math.isclose(math.degrees(stored.target["theta"]), p.theta_deg, abs_tol=1e-9)
        again = optcycle.verify(path)
        assert again.passed, (p.theta_deg, p.limit_value, again.failures)
        assert stored.verification.initial is None and again.initial is not None   # a map skips it
        assert again.fixed_point_residual < 1e-8 and again.monodromy_agreement < 1e-5


def test_range_file_errors_are_one_line(tmp_path, paper_map):
    good = paper_map.to_dict()

    def bad(mutate, words):
        d = copy.deepcopy(good)
        mutate(d)
        f = tmp_path / "range.json"
        f.write_text(json.dumps(d))
        with pytest.raises(RangeError) as exc:
            load_range(f)
        msg = str(exc.value)
        assert "\n" not in msg and words in msg, msg

    bad(lambda d: d.update(version=0), "version = 0")
    bad(lambda d: d["points"].pop(3), "the map is incomplete")
    bad(lambda d: d["points"][0].update(cycle="../x/cycle.json"), "relative path")
    bad(lambda d: d["points"][0].update(status="maybe"), "points.0.status")
    bad(lambda d: d["points"][0].update(spectral_radius="0.1"), "points.0.spectral_radius")
    ver = next(i for i, p in enumerate(good["points"]) if p["status"] == "verified")
    bad(lambda d: d["points"][ver].update(reason="because"), "no failure reason")
    bad(lambda d: d["limit"].update(values=[400.0, 100.0]), "increasing")
    bad(lambda d: d.update(extra=1), "unknown key 'extra'")
    (tmp_path / "empty.json").write_text("")
    with pytest.raises(RangeError, match="empty file"):
        load_range(tmp_path / "empty.json")


# --- failures and their reasons ----------------------------------------------------------------------------

@pytest.fixture(scope="module")
def nominal_problem():
    return optcycle.load_problem(NOMINAL)


@pytest.fixture(scope="module")
def designer(nominal_problem):
    from optcycle.optimize.solve import Designer
    return Designer.build(nominal_problem)


def test_failure_reasons(designer, nominal_problem):
    """Beyond the landing limit: unreachable, not attempted. A stage too weak to toss the disk: a warm start
    from a verified design fails and the reason names the limit, its key and value."""
    paper_problem = nominal_problem
    d = designer.variant(paper_problem)
    far = attempt(d, 85.0, None)
    assert far.status == "unreachable" and "limits.max_landing_deg = 80 deg" in far.reason and not far.solved
    seed = attempt(d, 5.0, None)
    assert seed.verified and seed.solved and seed.result.problem.limits.accel == 400.0
    weak = designer.variant(problem_at(paper_problem, "accel", 12.0))
    a = attempt(weak, 5.0, seed)
    assert a.status == "limit_active" and not a.solved, a.reason
    assert a.reason.startswith("limit active: limits.accel = 12 m/s^2 violated at IPOPT's last point (hop_accel, the "
                               "hop's peak accel ") and "IPOPT" in a.reason
    assert "\n" not in a.reason
    # a problem built differently cannot borrow this NLP
    finer = paper_problem.with_changes(discretisation={"roll": {"nodes": 2, "steps": 8}, "hop": {"nodes": 1, "steps": 4}})
    with pytest.raises(ValueError, match="in discretisation: these are built into the NLP's expressions"):
        designer.variant(finer)
    # a designed point that the simulator rejects keeps its design and says why
    r = seed.result
    failed = r.model_copy(update={"verification": r.verification.model_copy(
        update={"passed": False, "failures": ["fixed-point residual 1e-06 > 1e-08", "another"]})})
    assert classify(paper_problem, 5.0, result=failed) == (
        "verification_failed", "verification failed: fixed-point residual 1e-06 > 1e-08 (and 1 more)")


def test_shipped_schema_is_what_the_model_generates():
    """docs/range.schema.json is what RangeMap generates (regenerate: `optcycle schema --range --out ...`)."""
    from optcycle.ranges import json_schema
    assert json.loads((ROOT / "docs" / "range.schema.json").read_text()) == json_schema()


# --- boundaries and seeds, live ------------------------------------------------------------------------

@pytest.mark.slow
def test_boundary_is_bisected_and_the_failure_named(tmp_path):
    """A stage of 60 m/s^2 holds 6 deg but not 7: the chain bisects to 6.75 (verified) | 7 (limit active)."""
    rmap = optcycle.range_map(NOMINAL, "6:7:1", "accel=60", workers=0, out=tmp_path, figures=False)
    got = [(p.theta_deg, p.kind, p.status) for p in rmap.points]
    assert got == [(6.0, "grid", "verified"), (6.5, "bisection", "verified"), (6.75, "bisection", "verified"),
                   (7.0, "grid", "limit_active")], [p.reason for p in rmap.points]
    up = rmap.reach[0].upper
    assert (up.verified_deg, up.failed_deg, up.bracket_deg) == (6.75, 7.0, 0.25)
    assert up.reason.startswith("limit active: limits.accel = 60 m/s^2 at its bound at IPOPT's last point")
    for p in rmap.points[:3]:
        assert optcycle.load_result(tmp_path / p.cycle).verification.passed


@pytest.mark.slow
def test_a_seed_that_fails_cold_is_continued_in_the_limit(monkeypatch, nominal_problem):
    """When the cold design at a limit value fails, the seed comes from the problem's own limits by warm steps
    in the limit's value."""
    from optcycle import continuation
    from optcycle.rangepoint import Attempt

    real, calls = continuation.attempt, []

    def flaky(designer, theta_deg, warm, kind="grid"):
        calls.append((designer.problem.limits.accel, warm is None))
        if len(calls) == 1:
            return Attempt(theta_deg, kind, "no_cycle", "no cycle: (the test's)")
        return real(designer, theta_deg, warm, kind)

    monkeypatch.setattr(continuation, "attempt", flaky)
    paper_problem = nominal_problem
    d = continuation._designer(paper_problem, "accel", 200.0)
    seed = continuation._seed(d, paper_problem, "accel", 200.0, 5.0)
    assert calls == [(200.0, True), (400.0, True), (200.0, False)]
    assert seed.verified and seed.result.problem.limits.accel == 200.0
    assert seed.start == "cold at the problem's accel = 400 m/s^2, continued in accel to 200"


def test_weak_stage_map_grows_with_the_acceleration():
    """The committed weak-stage map: the reachable interval ends inside the grid at 60 and 70 m/s^2, where the
    acceleration limit is active, and grows with the limit."""
    rmap = load_range(ROOT / "results" / "paper_nominal" / "range_weak_stage")
    assert rmap.limit.values == [60.0, 70.0, 80.0]
    widths = []
    for r in rmap.reach:
        lo, hi = r.interval
        widths.append(hi - lo)
        for b in (r.lower, r.upper):
            if b.failed_deg is not None:
                assert b.bracket_deg <= RESOLUTION_DEG + 1e-9
                assert b.status == "limit_active" and b.reason.startswith(f"limit active: limits.accel = "
                                                                          f"{r.limit_value:g} m/s^2")
    assert rmap.reach[0].lower.failed_deg is not None and rmap.reach[1].upper.failed_deg is not None
    assert widths[0] < widths[1] < widths[2]


def test_robust_map_points_carry_their_monte_carlo():
    """The committed coarse robust map (the problem's uncertainty set, no --nominal): every designed point is a
    robust design whose file holds its Monte-Carlo, and the map's figures are those of the file."""
    folder = ROOT / "results" / "paper" / "range_robust"
    rmap = load_range(folder)
    assert rmap.robust and rmap.problem == optcycle.load_problem()
    designed = [p for p in rmap.points if p.cycle is not None]
    assert designed and any(p.verified for p in designed)
    for p in designed:
        r = optcycle.load_result(folder / p.cycle)
        assert r.robustness is not None or not p.verified, p.theta_deg      # every verified point has its own
        if r.robustness is None:
            assert p.survival is None
            continue
        st = r.robustness.models.values()
        assert p.survival == min(x.survival for x in st) and p.slip_share == max(x.slip_share for x in st)
        assert p.goals_met == r.robustness.passed
        assert p.theta_err_deg == max(x.theta_err_median_deg for x in st)
    for p in rmap.points:
        if p.cycle is None:
            assert p.survival is None and p.status != "verified"
