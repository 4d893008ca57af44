"""The controllable range (issue 8): ``optcycle range`` / ``optcycle.range_map``, ``range.json``, the Dask
executor, the committed paper map.

Sized for CI on 2 cores: the committed map is checked from its files (three of its points re-verified by
the simulator), and the parallel runs use a small map (two limit values, two targets each: two chains).
"""

from __future__ import annotations

import copy
import json
import math
import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

import optcycle
from optcycle import parallel
from optcycle.cli import main
from optcycle.continuation import parse_limit, parse_theta, point_dir, seed_of
from optcycle.rangepoint import attempt, classify, problem_at, structure_key
from optcycle.ranges import (RESOLUTION_DEG, STATUSES, RangeError, RangeMap, RangePoint, load_range, reach_of)

ROOT = Path(__file__).resolve().parents[1]
NOMINAL = ROOT / "problems" / "paper_nominal.yaml"
"""The paper's disk with the nominal model and proportional feedback: the big committed maps are of it."""
PAPER_MAP = ROOT / "results" / "paper_nominal" / "range"
SMALL = {"theta": "5:6:1", "limit": "accel=200,400"}
"""The small map of the parallel tests: per limit value one chain (the seed 5 deg, then 6 deg)."""


def _run(capsys, argv):
    code = main(argv)
    out, err = capsys.readouterr()
    return code, out, err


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


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_dead_scheduler_is_one_line_and_exit_2(capsys):
    address = f"tcp://127.0.0.1:{_free_port()}"
    t0 = time.perf_counter()
    code, out, err = _run(capsys, ["range", "--theta", "0:1:1", "--scheduler", address])
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and address in err and "no Dask scheduler answers" in err
    assert time.perf_counter() - t0 < parallel.SCHEDULER_TIMEOUT_S + 5


def test_structure_key_ignores_what_a_variant_changes(paper_problem):
    swept = problem_at(paper_problem, "accel", 123.0)
    assert swept.limits.accel == 123.0
    assert structure_key(swept) == structure_key(optcycle.with_target(paper_problem, 20.0))
    assert structure_key(swept) == structure_key(paper_problem)
    other = paper_problem.with_changes(discretisation={"roll": {"nodes": 2, "steps": 8},
                                                       "hop": {"nodes": 1, "steps": 4}})
    assert structure_key(other) != structure_key(paper_problem)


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

@pytest.fixture(scope="module")
def paper_map() -> RangeMap:
    assert (PAPER_MAP / "range.json").is_file(), "results/paper_nominal/range/range.json missing: run `optcycle gallery`"
    return load_range(PAPER_MAP / "range.json")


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
    # a designed point that the simulator rejects keeps its design and says why
    r = seed.result
    failed = r.model_copy(update={"verification": r.verification.model_copy(
        update={"passed": False, "failures": ["fixed-point residual 1e-06 > 1e-08", "another"]})})
    assert classify(paper_problem, 5.0, result=failed) == (
        "verification_failed", "verification failed: fixed-point residual 1e-06 > 1e-08 (and 1 more)")


# --- parallel = serial -----------------------------------------------------------------------------------

def _signature(rmap: RangeMap):
    return [(p.limit_value, p.theta_deg, p.kind, p.status, p.spectral_radius) for p in rmap.points]


def _same(a: RangeMap, b: RangeMap):
    sa, sb = _signature(a), _signature(b)
    assert [s[:4] for s in sa] == [s[:4] for s in sb]
    for x, y in zip(sa, sb):
        assert (x[4] is None) == (y[4] is None)
        if x[4] is not None:
            assert abs(x[4] - y[4]) <= 1e-8, (x, y)


@pytest.fixture(scope="module")
def one_worker(tmp_path_factory):
    """The small map through the command line on one local worker process."""
    out = tmp_path_factory.mktemp("range1")
    code = main(["range", str(NOMINAL), "--theta", SMALL["theta"], "--limit", SMALL["limit"], "--workers", "1",
                 "--out", str(out), "--quiet"])
    assert code == 0
    return out, load_range(out / "range.json")


@pytest.mark.slow
def test_small_map_on_one_worker_writes_everything(one_worker):
    out, rmap = one_worker
    assert rmap.run.workers == 1 and rmap.run.chains == 2
    assert [(p.limit_value, p.theta_deg) for p in rmap.points] == [(200.0, 5.0), (200.0, 6.0), (400.0, 5.0),
                                                                   (400.0, 6.0)]
    assert all(p.verified for p in rmap.points), [p.reason for p in rmap.points]
    for f in ("range.json", "range.csv", "range.png", "range_map.png"):
        assert (out / f).is_file()
    for p in rmap.points:
        r = optcycle.load_result(out / p.cycle)
        assert r.problem.limits.accel == p.limit_value and r.verification.passed
        peaks = [c.value for c in r.verification.checks if c.key == "limits.accel"]
        assert p.peak_accel == max(peaks) <= p.limit_value * (1 + 1e-6)
    assert rmap.points[0].start == "cold" and rmap.points[1].start == "warm from theta = 5 deg"


@pytest.mark.slow
def test_small_map_reproduces_the_committed_one(one_worker, paper_map):
    """The small map's chains are the first steps of the committed map's upward chains: the same designs."""
    for p in one_worker[1].points:
        q = next(q for q in paper_map.points_at(p.limit_value) if q.theta_deg == p.theta_deg)
        assert q.status == p.status and abs(q.spectral_radius - p.spectral_radius) <= 1e-8, (p, q)


@pytest.mark.slow
def test_two_local_workers_equal_one(one_worker, tmp_path):
    rmap = optcycle.range_map(NOMINAL, SMALL["theta"], SMALL["limit"], workers=2, out=tmp_path, figures=False)
    _same(one_worker[1], rmap)


@pytest.fixture()
def external_cluster():
    """``dask scheduler`` and two ``dask worker --nthreads 1`` on localhost, torn down afterwards."""
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT)] + [p for p in
                                                                      [os.environ.get("PYTHONPATH")] if p])}
    dask = [sys.executable, "-m", "distributed.cli.dask_scheduler"]
    procs = [subprocess.Popen(dask + ["--host", "127.0.0.1", "--port", str(port), "--no-dashboard"], env=env,
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        from distributed import Client

        client = None
        for _ in range(60):
            try:
                client = Client(address, timeout=1)
                break
            except OSError:
                time.sleep(0.5)
        assert client is not None, "the test's dask scheduler did not start"
        for _ in range(2):
            procs.append(subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker", address,
                                           "--nthreads", "1", "--no-dashboard"], env=env,
                                          stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        client.wait_for_workers(2, timeout=60)
        client.close()
        yield address
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in reversed(procs):
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()


@pytest.mark.slow
def test_external_cluster_equals_one_worker(one_worker, external_cluster, tmp_path):
    rmap = optcycle.range_map(NOMINAL, SMALL["theta"], SMALL["limit"], scheduler=external_cluster, out=tmp_path,
                              figures=False)
    assert rmap.run.scheduler == external_cluster
    _same(one_worker[1], rmap)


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


# --- the figures and the table show what the map holds ---------------------------------------------------

FIGURE_MAPS = [ROOT / "results" / "paper" / "range_robust", ROOT / "results" / "paper_nominal" / "range_weak_stage"]


def _cells(fig):
    from matplotlib.collections import PatchCollection

    ax = fig.axes[0]
    coll = [c for c in ax.collections if isinstance(c, PatchCollection)]
    assert len(coll) == 1
    return ax, [p.get_extents() for p in coll[0].get_paths()]


@pytest.mark.parametrize("folder", FIGURE_MAPS, ids=lambda f: f.name)
def test_range_map_colours_nothing_beyond_the_boundary_it_draws(folder):
    """Every reachable cell lies inside its column's drawn interval: the mid-bracket boundary, or the grid's
    end where the interval reaches it."""
    from optcycle.plots.range import map_figure

    rmap = load_range(folder)
    fig = map_figure(rmap)
    _, boxes = _cells(fig)
    assert len(boxes) == sum(p.verified for p in rmap.points)
    for k, (v, r) in enumerate(zip(rmap.limit_values(), rmap.reach)):
        drawn = [0.5 * (b.verified_deg + b.failed_deg) if b.failed_deg is not None else b.verified_deg
                 for b in (r.lower, r.upper)]
        column = [b for b in boxes if k - 0.5 < 0.5 * (b.x0 + b.x1) < k + 0.5]
        assert column
        inside = [b for b in column if r.interval[0] <= 0.5 * (b.y0 + b.y1) <= r.interval[1]]
        assert max(b.y1 for b in inside) <= drawn[1] + 1e-9 and min(b.y0 for b in inside) >= drawn[0] - 1e-9
        assert max(b.y1 for b in column) <= rmap.theta.stop + 1e-9 and min(b.y0 for b in column) >= \
            rmap.theta.start - 1e-9


@pytest.mark.parametrize("folder", FIGURE_MAPS, ids=lambda f: f.name)
def test_range_map_axes_read_in_plain_words_and_numbers(folder):
    from optcycle.plots.range import map_figure

    rmap = load_range(folder)
    fig = map_figure(rmap)
    fig.canvas.draw()
    ax, cbar = fig.axes[0], fig.axes[1]
    labels = [t.get_text() for t in cbar.yaxis.get_ticklabels() + cbar.yaxis.get_ticklabels(minor=True)]
    shown = [t for t in labels if t]
    assert len(shown) >= 2
    for t in shown:
        float(t)                                              # a plain number: no 10^k, no mathtext
    xlabel = ax.get_xlabel()
    if rmap.limit is None:
        ticks = " ".join(t.get_text() for t in ax.get_xticklabels())
        assert "problem's" not in ticks and f"accel {rmap.problem.limits.accel:g} m/s^2" in ticks
        assert "none swept" in xlabel
    else:
        assert "acceleration limit" in xlabel and f"({rmap.limit.unit})" in xlabel


def test_range_figures_and_table_show_each_robust_verdict():
    """The robust map's figures and terminal table carry every robust point's Monte-Carlo: the share that
    survives, the median error, its goals met or missed (not range.csv alone)."""
    from optcycle.plots.range import map_figure, radius_figure
    from optcycle.report import range_table

    rmap = load_range(ROOT / "results" / "paper" / "range_robust")
    robust = [p for p in rmap.points if p.survival is not None]
    assert robust and any(p.goals_met for p in robust) and any(not p.goals_met for p in robust)
    assert all(p.theta_err_deg is not None for p in robust)
    table = range_table(rmap)
    for fig in (map_figure(rmap), radius_figure(rmap)):
        texts = " | ".join(t.get_text() for ax in fig.axes for t in ax.texts)
        legend = " ".join(t.get_text() for ax in fig.axes if ax.get_legend() for t in ax.get_legend().get_texts())
        assert "goals met" in legend and "goals MISSED" in legend
        for p in robust:
            words = f"{100 * p.survival:.3g} %, {p.theta_err_deg:.2g}\u00b0, goals {'met' if p.goals_met else 'MISSED'}"
            assert words in texts, words
    rows = {line.split()[0]: line for line in table.splitlines() if line.strip().startswith(("+", "-"))
            and line.split()[0][1:2].isdigit()}
    for p in robust:
        row = rows[f"{p.theta_deg:+.2f}"]
        assert f"[{100 * p.survival:.3g} %, {p.theta_err_deg:.2g} deg, {'met' if p.goals_met else 'MISSED'}]" in row
