"""limits.jerk (issue 17 item 2): the plate's Cartesian jerk |(jx, jy)| within a limit in roll, hop and return,
end points included. Exact peaks against dense sampling, the NLP without the key unchanged, a nominal design that
the limit binds, the simulator's checks, the Monte-Carlo's count, plate.png's panel, and bad input."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import yaml

from optcycle import plates
from optcycle.checks import cycle_checks
from optcycle.cli import main
from optcycle.cycle import Cycle
from optcycle.montecarlo import run_one, summarise
from optcycle.optimize.builders import PARAMETERS, parameter_values
from optcycle.optimize.robust import limited_quantities
from optcycle.plates import Plate
from optcycle.problem import ProblemError, load_problem, parse_problem
from optcycle.result import Result
from optcycle.simulator import Simulator

from helpers import ROOT

SHARE = 0.7
"""The nominal design's jerk limit, as a share of the unconstrained design's own jerk peak."""


def _sampled_jerk(seg: plates.Segment, n: int = 200_001) -> float:
    t = np.linspace(0.0, float(seg.T), n)                     # both ends included: a quintic's peaks are there
    return float(np.max(np.hypot(*plates.motion(seg, t, orders=4)[3])))


@pytest.mark.parametrize("T, dx, dy", [(0.03, 0.005, 0.0495), (0.1, 0.03, 0.0), (0.021, -0.0004, 0.0257),
                                       (0.4, -0.013, -0.021)])
def test_a_straight_quintics_jerk_peaks_at_60_D_over_T_cubed(T, dx, dy):
    seg = plates.straight_quintic(T, dx, dy)
    exact = plates.peaks(seg)["jerk"]
    assert exact == pytest.approx(60.0 * math.hypot(dx, dy) / T**3, rel=1e-12)
    assert exact == pytest.approx(_sampled_jerk(seg), rel=1e-9)
    # at both ends, mid-segment half as large
    (jx0, jy0), (jx1, jy1), (jxm, jym) = (tuple(v[3]) for v in
                                          (plates.motion(seg, t, orders=4) for t in (0.0, T, T / 2)))
    assert math.hypot(jx0, jy0) == pytest.approx(exact) and math.hypot(jx1, jy1) == pytest.approx(exact)
    assert math.hypot(jxm, jym) == pytest.approx(exact / 2)


@pytest.mark.parametrize("xv_share", [0.5, 0.8, 0.1, -0.4])
def test_the_via_rolls_exact_jerk_peak_is_the_dense_samplings(xv_share):
    """A 7th-order roll (not a straight quintic): the roots of the jerk's derivative, ends included."""
    p = Plate("via", {"dt1": 0.12, "dx1": 0.02, "xv": xv_share * 0.02, "dt2": 0.03, "dx2": 0.005, "dy2": 0.0495,
                      "alpha": 0.0})
    seg = p.segment("roll")
    assert plates.peaks(seg)["jerk"] == pytest.approx(_sampled_jerk(seg), rel=1e-9)


def test_the_via_families_sampled_jerk_rows_hold_at_the_samples_peak():
    """The NLP's sampled rows (``PlateFamily.limits``) are <= 0 exactly when the sampled peak is within the limit
    less the sampling margin."""
    p = Plate("via", {"dt1": 0.12, "dx1": 0.02, "xv": 0.016, "dt2": 0.03, "dx2": 0.005, "dy2": 0.0495, "alpha": 0.0})
    peak = plates.peaks(p.segment("roll"))["jerk"]
    fam = p.family
    f = 1 - plates.SAMPLED_MARGIN
    rows = lambda jerk: [e for q, e in fam.limits("roll", p, 4.0, 400.0, 0.3, jerk) if q == "jerk"]
    assert len(rows(1.0)) == plates.SAMPLES and not [q for q, _ in fam.limits("roll", p, 4.0, 400.0, 0.3) if q == "jerk"]
    assert max(rows(1.001 * peak / f)) <= 0 < max(rows(0.999 * peak / f))


def test_without_the_key_nothing_changes(paper_problem):
    """No jerk key: no jerk parameter, no jerk row, no jerk check, no jerk row in the robust NLP's chance rows,
    and the problem dumps (into cycle.json) without the key."""
    assert paper_problem.limits.jerk is None
    assert "jerk" not in paper_problem.model_dump(mode="json")["limits"]
    assert len(parameter_values(paper_problem, 0.0, (0.0, 0.0))) == len(PARAMETERS)
    assert not [r for r in limited_quantities(paper_problem) if r[1] == "limits.jerk"]
    assert not [q for q, _ in plates.quintic_limits(0.1, 0.01, 0.0, 4.0, 400.0, 0.3) if q == "jerk"]
    committed = json.loads((ROOT / "results" / "paper_nominal" / "cycle.json").read_text())
    assert not [c for c in committed["verification"]["checks"] if "jerk" in c["name"]]
    with_jerk = paper_problem.with_changes(limits={**paper_problem.limits.model_dump(), "jerk": 6500.0})
    rows = limited_quantities(with_jerk)
    assert [r[0] for r in rows if r[1] == "limits.jerk"] == ["roll_jerk", "hop_jerk", "return_jerk"]
    assert parameter_values(with_jerk, 0.0, (0.0, 0.0))[-1] == 6500.0


# --- a nominal design that the jerk limit binds ---------------------------------------------------------

def _unconstrained_peak() -> float:
    """The committed nominal design's own jerk peak over roll, hop and return (the design of
    problems/paper_nominal.yaml, re-solved byte for byte by tests/test_readme.py)."""
    r = Result.from_dict(json.loads((ROOT / "results" / "paper_nominal" / "cycle.json").read_text()))
    p = r.plate_params()
    ret = plates.return_segment(r.events["dt3"], -float(p.travel()), p.hop_rise)
    return max(plates.peaks(s)["jerk"] for s in (p.segment("roll"), p.segment("hop"), ret))


@pytest.fixture(scope="module")
def jerk_design(tmp_path_factory):
    limit = SHARE * _unconstrained_peak()
    data = yaml.safe_load((ROOT / "problems" / "paper_nominal.yaml").read_text())
    data["limits"]["jerk"] = limit
    data["name"] = "paper_nominal_jerk"
    d = tmp_path_factory.mktemp("jerk")
    src = d / "problem.yaml"
    src.write_text(yaml.safe_dump(data))
    code = main(["solve", str(src), "--out", str(d / "out"), "--no-plots", "--quiet"])
    return code, limit, Result.from_dict(json.loads((d / "out" / "cycle.json").read_text())), d


def test_a_nominal_design_with_the_jerk_limit_is_verified_and_binds_it(jerk_design):
    code, limit, r, _ = jerk_design
    assert code == 0 and r.passed
    p = r.plate_params()
    ret = plates.return_segment(r.events["dt3"], -float(p.travel()), p.hop_rise)
    peak = max(plates.peaks(s)["jerk"] for s in (p.segment("roll"), p.segment("hop"), ret))
    assert peak == pytest.approx(limit, rel=1e-6) and peak <= limit * (1 + 1e-9)
    assert "limits.jerk" in [b.key for b in r.active]
    jerk = {c.name: c for c in r.verification.checks if c.key == "limits.jerk"}
    assert set(jerk) == {"roll_jerk", "hop_jerk", "return_jerk"}
    assert all(c.ok for c in jerk.values()) and jerk["hop_jerk"].binding
    assert jerk["hop_jerk"].value == pytest.approx(peak, rel=1e-9) and jerk["hop_jerk"].limit == limit


def test_the_simulators_cycle_agrees_and_a_lower_limit_breaks(jerk_design):
    """An independent simulated cycle from the fixed point: its jerk peaks are the design's; the same cycle under
    a limit 0.1 % lower fails the check, and the Monte-Carlo counts that under limits.jerk."""
    _, limit, r, _ = jerk_design
    pb = r.problem
    rec = Simulator(Cycle(pb, r.model)).cycle_map(r.s_star_rel(), r.plate_params())
    assert rec.hop_jerk == pytest.approx(limit, rel=1e-6)
    assert all(c.ok for c in cycle_checks(rec, pb) if c.key == "limits.jerk")
    lower = pb.with_changes(limits={**pb.limits.model_dump(), "jerk": 0.999 * limit})
    broken = [c.name for c in cycle_checks(rec, lower) if not c.ok]
    assert broken == ["hop_jerk"]
    runs = [run_one(r.model_copy(update={"problem": lower}), 0, 3, seed=1, model=r.model)]
    shares = summarise(runs, 3, 0)["limit_shares"]
    assert shares["limits.jerk"] == 1.0 and shares["limits.accel"] == 0.0


def test_plate_png_shows_the_jerk_beside_its_limit(jerk_design):
    from optcycle.plots.compute import compute

    _, _, r, _ = jerk_design
    lines = compute(r, only=["plate"]).limits
    jerk = [ln for ln in lines if ln.startswith("hop jerk ")]
    assert len(jerk) == 1 and jerk[0].endswith("m/s^3 ACTIVE"), lines
    assert len([ln for ln in lines if "jerk" in ln]) == 3


# --- bad input -------------------------------------------------------------------------------------------

@pytest.mark.parametrize("value, pattern", [(-1, r"limits\.jerk = -1: must be greater than 0"),
                                            ("fast", r"limits\.jerk = 'fast': .*valid number$"),
                                            (2000, r"limits\.jerk = 2000 m/s\^3 is below the least hop jerk within "
                                                   r"bounds\.dy2 / bounds\.dt2, 60 dy2/dt2\^3 = 5556 m/s\^3")])
def test_a_bad_jerk_limit_is_one_line_and_exit_2(value, pattern, paper_dict, tmp_path, capsys):
    paper_dict["limits"]["jerk"] = value
    text = yaml.safe_dump(paper_dict)
    with pytest.raises(ProblemError, match=pattern) as exc:
        parse_problem(text, "bad.yaml")
    assert "\n" not in str(exc.value) and "more error" not in str(exc.value)
    bad = tmp_path / "bad.yaml"
    bad.write_text(text)
    assert main(["validate", str(bad)]) == 2
    out, err = capsys.readouterr()
    assert out == "" and err.count("\n") == 1 and err.startswith(f"optcycle: error: {bad}") and "limits.jerk" in err


def test_an_implausible_jerk_needs_confirming(paper_dict):
    paper_dict["limits"]["jerk"] = 6.5e9
    with pytest.raises(ProblemError, match=r"limits\.jerk = 6\.5e\+09 m/s\^3 is outside the plausible range"):
        parse_problem(yaml.safe_dump(paper_dict), "bad.yaml")
    paper_dict["confirm_unusual"] = ["limits.jerk"]
    assert parse_problem(yaml.safe_dump(paper_dict), "ok.yaml").limits.jerk == 6.5e9


def test_a_jerk_limit_no_hop_can_lift_off_under(paper_dict):
    """Within the bounds a hop's vertical deceleration is at most (5.77/60) dt2 limits.jerk: below g no lift-off."""
    paper_dict["bounds"]["dy2"] = [0.001, 0.08]
    paper_dict["limits"]["jerk"] = 800.0               # 0.0962 * 0.06 s * 800 = 4.6 m/s^2 < g
    with pytest.raises(ProblemError, match=r"limits\.jerk = 800 m/s\^3 cannot lift the disk off"):
        parse_problem(yaml.safe_dump(paper_dict), "bad.yaml")


def test_the_shipped_problems_load_unchanged():
    for name in ("paper", "paper_nominal", "paper_open_loop", "paper_via", "rigid"):
        assert load_problem(ROOT / "problems" / f"{name}.yaml").limits.jerk is None
