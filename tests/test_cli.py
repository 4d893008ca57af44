"""The ``optcycle`` command on the shipped problem: validate, analyze --json, simulate --json."""

from __future__ import annotations

import contextlib
import io
import json
import math

import numpy as np
import pytest
import yaml

from optcycle.cli import main
from optcycle.problem import default_problem_path

from handcalc import ballistic_landing_time, liftoff_time, paper_cycle, roll_friction_ratio_upright
from helpers import run as _run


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
    assert d["det"] == pytest.approx(math.cos(theta) ** 2, abs=1e-8)      # docs/model.md section 5: det A = cos^2
    assert d["cos2_theta"] == pytest.approx(d["det"], abs=1e-8)
    M = np.array(d["monodromy"])
    np.testing.assert_array_equal(M[:, 2], [0.0, 0.0, 1.0])               # X enters nothing: translation invariance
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


def test_analyze_json_fixed_point_and_monodromy_by_hand(analyze_json, paper_problem):
    """The reported (theta, dtheta) fixed point is one of the cycle integrated by hand (tests/handcalc.py, the
    article's equations with scipy), its drift that cycle's, and the reported monodromy its central differences."""
    d = json.loads(analyze_json[1])
    s = np.array([d["fixed_point"][k] for k in ("theta", "dtheta", "X")])
    obj, p = paper_problem.object, paper_problem.plate
    s1 = paper_cycle(s, obj, p)
    assert np.max(np.abs(s1[:2] - s[:2])) < 1e-8
    assert s1[2] - s[2] == pytest.approx(d["drift"], abs=1e-8)
    h = np.array([1e-5, 1e-4, 1e-5])
    fd = np.column_stack([(paper_cycle(s + e, obj, p) - paper_cycle(s - e, obj, p)) / (2 * e[i])
                          for i, e in enumerate(np.diag(h))])
    scaled = np.outer(1 / h, h)                                   # the monodromy in the steps' units
    M = np.array(d["monodromy"])
    assert np.linalg.norm((fd - M) * scaled) < 1e-5 * np.linalg.norm(M * scaled)


def test_simulate_json(capsys, paper_problem, paper_plate):
    """Two cycles asked from the article's start: exit 0, event times from the closed forms, the first cycle as
    integrated by hand.

    The article's start (theta = 0) is 4.9 deg from an unstable fixed point (multiplier -14.4): the
    first cycle lands near 81 deg and the second cannot land upright, so the run reports why it stopped.
    """
    code, out, err = _run(capsys, ["simulate", "--cycles", "2", "--json", "--no-plots"])
    assert code == 0, err
    d = json.loads(out)
    assert d["problem"] == "paper" and d["model"] == "paper"
    states = np.array(d["states"])
    np.testing.assert_array_equal(states[0], paper_problem.initial.vector())
    np.testing.assert_allclose(states[1], paper_cycle(states[0], paper_problem.object, paper_plate), rtol=0, atol=1e-8)
    assert math.degrees(states[1][0]) == pytest.approx(81, abs=1)
    assert len(states) == 2 and len(d["cycles"]) == 1
    assert d["stopped"].startswith("cycle 2: collision") and "needs |theta| < 90 deg" in d["stopped"]
    g, p = paper_problem.object.g, paper_plate
    t_lo = liftoff_time(g, p.dt2, p.dy2)
    c = d["cycles"][0]
    assert c["t_liftoff"] == pytest.approx(t_lo, abs=1e-9)
    assert c["t_flight"] == pytest.approx(ballistic_landing_time(g, t_lo, p.dt2, p.dy2), abs=1e-9)
    assert set(c) >= {"dt3", "min_normal_force", "max_friction_ratio", "slip_window_s", "min_clearance", "violations"}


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


@pytest.mark.slow
@pytest.mark.skipif(not hasattr(__import__("os"), "openpty"), reason="needs a pseudo-terminal")
def test_an_interrupted_range_ends_its_progress_line_and_shuts_its_cluster_down(tmp_path):
    """Ctrl-C (to the whole process group, as a terminal sends it) while `optcycle range` shows its progress line
    on a terminal: 'optcycle: interrupted' on a line of its own (it was glued to the progress line), exit 130,
    and the local Dask cluster closed (it left 'resource_tracker: ... leaked semaphore objects')."""
    import os
    import select
    import signal
    import subprocess
    import sys
    import time
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    master, slave = os.openpty()
    proc = subprocess.Popen([sys.executable, "-m", "optcycle", "range", str(root / "problems" / "paper_nominal.yaml"),
                             "--theta", "0:20:1", "--nominal", "--workers", "1", "--no-plots", "--out",
                             str(tmp_path / "out")], stdin=slave, stdout=subprocess.DEVNULL, stderr=slave,
                            env={**os.environ, "PYTHONUNBUFFERED": "1"}, start_new_session=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    os.close(slave)
    out, sent, t0 = b"", False, time.perf_counter()
    try:
        while time.perf_counter() - t0 < 240:
            if select.select([master], [], [], 0.2)[0]:
                try:
                    chunk = os.read(master, 4096)
                except OSError:                  # every holder of the terminal (the tracker too) has gone
                    break
                if not chunk:
                    break
                out += chunk
            if not sent and b"designed" in out:
                os.killpg(proc.pid, signal.SIGINT)
                sent = True
        code = proc.wait(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
        os.close(master)
    text = out.decode(errors="replace")
    assert sent, text
    assert code == 130, text
    assert "\r\noptcycle: interrupted\r\n" in text and "\x1b[Koptcycle" not in text, text
    assert "leaked semaphore" not in text and "Traceback" not in text, text
    assert not (tmp_path / "out" / "range.json").exists()


def test_validate_a_result_names_a_start_up_that_does_not_reach_the_cycle(capsys, tmp_path):
    """The shipped robust design with the problem's initial state at X = -0.5 m: re-verified, the verdict records
    that the run from there fails in its first cycle (the linear law asks for a negative hop), and
    `validate cycle.json` warns of it; the shipped result validates quietly; a damaged one is one error line,
    exit 2."""
    from pathlib import Path

    import optcycle
    from optcycle.result import Result

    root = Path(__file__).resolve().parents[1]
    shipped = root / "results" / "paper" / "cycle.json"
    data = json.loads(shipped.read_text())
    data["problem"]["initial"]["X"] = -0.5
    r = Result.from_dict(data, "test")
    r = r.model_copy(update={"verification": optcycle.verify(r)})
    (tmp_path / "cycle.json").write_text(json.dumps(r.to_dict()))
    code, out, err = _run(capsys, ["validate", str(tmp_path / "cycle.json")])
    assert code == 0 and "valid result (1 warning(s))" in out and "from the initial state: does not reach" in out
    assert err.startswith("optcycle: warning: start-up: the disk does not get from the problem's initial state "
                          "(initial:) to the designed cycle: the run stops in cycle 1: plate parameters outside "
                          "their domain: dy2 = -0.0"), err
    from optcycle import result as result_module
    reads = []
    real_read = result_module.read_json
    result_module.read_json = lambda *a, **k: reads.append(a[0]) or real_read(*a, **k)
    try:
        code, out, err = _run(capsys, ["validate", str(shipped), "--json"])
    finally:
        result_module.read_json = real_read
    assert reads == [str(shipped)]                      # the file is read once: sniffed and validated from one read
    got = json.loads(out)
    assert code == 0 and err == "" and got["kind"] == "result" and got["initial_reaches"] is True
    assert got["verified"] is True and got["goals_met"] is True
    del data["verification"]["passed"]
    (tmp_path / "bad.json").write_text(json.dumps(data))
    code, out, err = _run(capsys, ["validate", str(tmp_path / "bad.json")])
    assert code == 2 and err.count("\n") == 1 and "verification.passed" in err, err
