"""The ``optcycle`` command on the shipped problem: validate, analyze --json, simulate --json."""

from __future__ import annotations

import contextlib
import io
import json
import math
import re
from pathlib import Path

import numpy as np
import pytest
import yaml

from optcycle.cli import main
from optcycle.problem import default_problem_path

from handcalc import ballistic_landing_time, liftoff_time, roll_friction_ratio_upright


def _run(capsys, argv):
    code = main(argv)
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture(scope="module")
def analyze_json():
    """``optcycle analyze --json`` once for the module (about 2 s)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(["analyze", "--json"])
    return code, out.getvalue(), err.getvalue()


def test_validate_text(capsys):
    code, out, err = _run(capsys, ["validate"])
    assert code == 0 and err == ""
    assert "valid" in out and "model paper" in out and "default m r^2/2" in out


def test_validate_json(capsys):
    """The validated problem comes back as JSON, defaults filled in."""
    code, out, _ = _run(capsys, ["validate", str(default_problem_path()), "--json"])
    assert code == 0
    data = json.loads(out)
    assert data["valid"] is True
    pb = data["problem"]
    assert pb["name"] == "paper" and pb["model"] == "paper"
    assert pb["object"]["m"] == 0.3 and pb["plate"]["dy2"] == 0.0495
    assert pb["object"]["I"] is None


def test_analyze_json_keys_and_numbers(analyze_json, paper_problem):
    """The article's case: theta* 4.89 deg, multipliers -14.4 / 1 / -0.069, drift 0.23 m, det = cos^2."""
    code, out, err = analyze_json
    assert code == 0, err
    d = json.loads(out)
    for key in ("problem", "model", "plate", "fixed_point", "residual", "drift", "events", "multipliers",
                "fd_multipliers", "monodromy", "fd_monodromy", "agreement", "det", "cos2_theta",
                "spectral_radius", "stable", "physics"):
        assert key in d, key
    assert d["model"] == "paper"
    theta = d["fixed_point"]["theta"]
    assert math.degrees(theta) == pytest.approx(4.89, abs=0.01)
    assert d["residual"] < 1e-10
    assert d["drift"] == pytest.approx(0.23, abs=0.01)
    mults = sorted(complex(z["re"], z["im"]).real for z in d["multipliers"])
    assert mults[0] == pytest.approx(-14.4, rel=0.01)
    assert mults[1] == pytest.approx(-0.069, rel=0.01)
    assert mults[2] == pytest.approx(1.0, abs=1e-9)
    assert d["spectral_radius"] == pytest.approx(14.4, rel=0.01) and d["stable"] is False
    assert d["agreement"] < 1e-5
    assert d["cos2_theta"] == pytest.approx(math.cos(theta) ** 2, abs=1e-15)
    assert d["det"] == pytest.approx(d["cos2_theta"], abs=1e-8)
    M = np.array(d["monodromy"])
    assert M.shape == (3, 3) and np.linalg.det(M[:2, :2]) == pytest.approx(d["det"], abs=1e-12)
    g, p = paper_problem.object.g, paper_problem.plate
    t_lo = liftoff_time(g, p.dt2, p.dy2)
    assert d["events"]["t_liftoff"] == pytest.approx(t_lo, abs=1e-9)
    assert d["events"]["t_flight"] == pytest.approx(ballistic_landing_time(g, t_lo, p.dt2, p.dy2), abs=1e-9)
    obj = paper_problem.object
    phys = d["physics"]
    assert phys["roll_friction_ratio"] == pytest.approx(
        roll_friction_ratio_upright(obj.m, obj.r, obj.rc, obj.inertia, g, p.dt1, p.dx1), rel=0.03)
    assert any(v.startswith("max |f|/N") for v in phys["violations"])
    assert 1e-6 < phys["slip_window_s"] < 1e-4 and phys["min_clearance"] >= 0


def test_analyze_json_matches_library(analyze_json, paper_analysis):
    """The CLI reports what ``analyze`` computes."""
    d = json.loads(analyze_json[1])
    np.testing.assert_allclose(np.array(d["monodromy"]), paper_analysis.M_ad, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose([d["fixed_point"][k] for k in ("theta", "dtheta", "X")],
                               paper_analysis.fixed_point.s, rtol=1e-10, atol=1e-14)


def test_simulate_json(capsys, paper_sim, paper_problem, paper_plate):
    """Two cycles asked from the article's start: exit 0, event times from the closed forms, as the library.

    The article's start (theta = 0) is 4.9 deg from an unstable fixed point (multiplier -14.4): the
    first cycle lands near 81 deg and the second cannot land upright, so the run reports why it stopped.
    """
    code, out, err = _run(capsys, ["simulate", "--cycles", "2", "--json", "--no-plots"])
    assert code == 0, err
    d = json.loads(out)
    assert d["problem"] == "paper" and d["model"] == "paper"
    states = np.array(d["states"])
    np.testing.assert_array_equal(states[0], paper_problem.initial.vector())
    assert len(d["cycles"]) == len(states) - 1 >= 1
    assert (d["stopped"] is None) == (len(d["cycles"]) == 2)
    if d["stopped"] is not None:
        assert d["stopped"].startswith("cycle 2: collision")
    theta_star = 0.0853                                           # 4.89 deg, test_analysis
    assert abs(states[1][0] - theta_star) > 10 * abs(states[0][0] - theta_star)   # |multiplier| = 14.4
    g, p = paper_problem.object.g, paper_plate
    t_lo = liftoff_time(g, p.dt2, p.dy2)
    for c in d["cycles"]:
        assert c["t_liftoff"] == pytest.approx(t_lo, abs=1e-9)
        assert c["t_flight"] == pytest.approx(ballistic_landing_time(g, t_lo, p.dt2, p.dy2), abs=1e-9)
        assert set(c) >= {"dt3", "min_normal_force", "max_friction_ratio", "slip_window_s", "min_clearance",
                          "violations"}
    ref = paper_sim.run(states[0], paper_plate, cycles=2)
    assert ref.stopped == d["stopped"]
    np.testing.assert_allclose(states, ref.states, rtol=0, atol=1e-12)


def test_simulate_text(capsys):
    code, out, _ = _run(capsys, ["simulate", "--cycles", "1", "--no-plots"])
    assert code == 0
    assert "optcycle simulate" in out and "t_liftoff" in out


def test_analyze_without_a_cycle_exits_4(capsys, tmp_path, paper_dict):
    """A plate motion with no lift-off has no fixed point: exit 4, one line."""
    paper_dict["plate"]["dy2"] = 1e-4
    bad = tmp_path / "gentle.yaml"
    bad.write_text(yaml.safe_dump(paper_dict))
    code, out, err = _run(capsys, ["analyze", str(bad)])
    assert code == 4
    assert out == "" and err.startswith("optcycle: error: analyze:") and err.count("\n") == 1


# --- solve on a robust problem: its Monte-Carlo figures and its progress --------------------------------

ROBUST_RESULT = Path(__file__).resolve().parents[1] / "results" / "paper" / "cycle.json"
STAGE = re.compile(r"^optcycle: \[ *(\d+\.\d) s\] (.+)$")


@pytest.fixture()
def fake_design(monkeypatch):
    """``api.design`` stood in for by the committed robust result and a small Monte-Carlo of it, calling the
    hooks as the Designer does (stages, verified cycles, the Monte-Carlo's runs and its data); the ordinary
    figures stubbed out. Counts the Monte-Carlos run."""
    from optcycle import api, montecarlo
    from optcycle.result import load_result

    shipped = load_result(ROBUST_RESULT)
    count = {"monte_carlo": 0}
    real = montecarlo.monte_carlo

    def counted(*a, **k):
        count["monte_carlo"] += 1
        return real(*a, **k)

    def design(pb, *, say=None, progress=None, mc_progress=None, on_monte_carlo=None, **kw):
        say = say or (lambda m: None)
        for msg in ("start 1: a start", "homotopy: theta 2 deg", "homotopy: theta 3 deg", "verifying by simulation"):
            say(msg)
        for k in range(1, 11):
            progress and progress(k)
        say("Monte-Carlo against the uncertainty set ...")
        mc = montecarlo.monte_carlo(shipped, runs=2, cycles=12, transient=5, progress=mc_progress)
        if on_monte_carlo is not None:
            on_monte_carlo(mc)
        return shipped.model_copy(update={"robustness": montecarlo.verdict(shipped.problem, mc)})

    monkeypatch.setattr(montecarlo, "monte_carlo", counted)
    monkeypatch.setattr(api, "design", design)
    monkeypatch.setattr(api, "plot", lambda *a, **k: [])
    return count


def test_solve_of_a_robust_problem_writes_its_monte_carlo_figures(fake_design, tmp_path, capsys):
    """robustness.png and basin.png beside cycle.json, drawn from the Monte-Carlo the solve ran (no second one)."""
    from PIL import Image

    code = main(["solve", "--out", str(tmp_path), "--json"])
    assert code in (0, 3)
    files = [Path(f).name for f in json.loads(capsys.readouterr().out)["files"]]
    assert files == ["cycle.json", "robustness.png", "basin.png"]
    for name in ("robustness.png", "basin.png"):
        with Image.open(tmp_path / name) as im:
            assert im.size[0] >= 600 and len(im.convert("RGB").getcolors(1 << 20)) > 50
    assert fake_design["monte_carlo"] == 1


@pytest.mark.parametrize("flags", [["--no-plots"], ["--figures", "multipliers"]])
def test_solve_writes_no_monte_carlo_figure_unasked(fake_design, tmp_path, capsys, flags):
    assert main(["solve", "--out", str(tmp_path), "--json"] + flags) in (0, 3)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cycle.json"]
    assert fake_design["monte_carlo"] == 1


def test_solve_off_a_terminal_says_each_stage_with_its_time(fake_design, tmp_path, capsys):
    assert main(["solve", "--out", str(tmp_path), "--no-plots"]) in (0, 3)
    err = capsys.readouterr().err.splitlines()
    stages = [STAGE.match(ln) for ln in err]
    assert all(stages), err
    said = [m.group(2) for m in stages]
    assert said[0].startswith("designing paper at theta 5 deg (robust")
    assert said[1:] == ["start 1: a start", "homotopy: theta 2 deg", "verifying by simulation",
                        "Monte-Carlo against the uncertainty set", "done"]     # the homotopy's steps: one line
    times = [float(m.group(1)) for m in stages]
    assert times == sorted(times)


def test_solve_quiet_prints_nothing(fake_design, tmp_path, capsys):
    assert main(["solve", "--out", str(tmp_path), "--no-plots", "--quiet"]) in (0, 3)
    assert capsys.readouterr() == ("", "")


def test_a_real_solve_counts_ipopt_iterations_into_its_stage_lines(tmp_path):
    """The nominal design with stderr into a pipe: a line per stage with the elapsed time, the IPOPT iterations
    counted (at least the final solve's own)."""
    import subprocess
    import sys

    proc = subprocess.run([sys.executable, "-m", "optcycle", "solve", "--nominal", "--no-plots", "--json", "--out",
                           str(tmp_path)], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stderr.splitlines()
    stages = [STAGE.match(ln) for ln in lines]
    assert all(stages) and len(stages) >= 4, lines
    said = [m.group(2) for m in stages]
    assert said[0] == "designing paper at theta 5 deg (nominal)"
    assert any(s.startswith("verifying by simulation") for s in said)
    final = re.fullmatch(r"done \((\d+) IPOPT iterations in all\)", said[-1])
    assert final, said[-1]
    iterations = json.loads(proc.stdout)["solver"]["iterations"]
    assert int(final.group(1)) > iterations > 0
    times = [float(m.group(1)) for m in stages]
    assert times == sorted(times) and times[-1] > 0
