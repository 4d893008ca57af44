"""Telling the user what binds and why: active limits in every result, infeasibility explained, a validate
that catches what solve would, --json errors, and Ctrl-C that stops a solve at once."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

import optcycle
from optcycle.cli import main

from helpers import ROOT

USER_DISK = {
    "name": "userdisk", "model": "paper",
    "object": {"m": 0.2, "r": 0.04, "rc": 0.015, "mu": 0.7},
    "plate": {"dt1": 0.1, "dx1": 0.03, "dt2": 0.03, "dx2": 0.005, "dy2": 0.0495, "alpha": 0.0002},
    "bounds": {"dt1": [0.05, 0.30], "dx1": [-0.06, 0.06], "dt2": [0.02, 0.06], "dx2": [-0.02, 0.02],
               "dy2": [0.02, 0.08]},
    "limits": {"accel": 250.0, "speed": 3.0},
    "target": {"theta_deg": 20.0, "X": 0.05},
    "feedback": {"parameters": ["dx1", "dx2"]},
}
"""A new user's disk (issue: tell the user what binds): 0.2 kg, 4 cm, a stage limited to 250 m/s^2, 3 m/s."""


def _with(**changes) -> dict:
    return _changed(json.loads(json.dumps(USER_DISK)), changes)


def _changed(d: dict, changes: dict) -> dict:
    """``d`` with ``a__b=value`` set at ``d[a][b]`` (in place; returned)."""
    for path, value in changes.items():
        *parents, key = path.split("__")
        node = d
        for k in parents:
            node = node.setdefault(k, {})
        node[key] = value
    return d


def _file(tmp_path: Path, data: dict) -> Path:
    path = tmp_path / "problem.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


@pytest.fixture(scope="module")
def user_design():
    return optcycle.design(optcycle.load_problem(USER_DISK))


def test_both_stage_limits_are_named_active_with_the_plate_peaks(user_design, capsys):
    r = user_design
    assert r.verification.passed, r.verification.failures
    keys = {b.key for b in r.active}
    assert {"limits.accel", "limits.speed"} <= keys
    checks = {c.name: c for c in r.verification.checks}
    assert checks["hop_accel"].binding and checks["hop_accel"].value == pytest.approx(250.0, rel=1e-5)
    assert checks["hop_speed"].binding and checks["hop_speed"].value == pytest.approx(3.0, rel=1e-5)
    assert not checks["roll_accel"].binding
    from optcycle.report import design_summary
    text = design_summary(r)
    assert "ACTIVE" in text and "limits.accel" in text and "limits.speed" in text
    line = next(ln for ln in text.splitlines() if "plate hop peak acceleration" in ln)
    assert "250 m/s^2" in line and "ACTIVE" in line


def test_the_result_file_carries_the_limits_and_what_binds(user_design):
    d = user_design.to_dict()
    assert any(a["key"] == "limits.accel" for a in d["active"])
    assert {"value", "limit", "key", "binding"} <= set(d["verification"]["checks"][0])
    assert d["units"]["accel"] == "m/s^2"


@pytest.mark.slow
def test_an_infeasible_limit_names_its_key(tmp_path, capsys):
    """accel: 50 leaves no cycle: the one line names limits.accel and what the hop needs."""
    path = _file(tmp_path, _with(limits__accel=50.0, design__multistarts=2))
    code = main(["solve", str(path), "--no-plots", "--out", str(tmp_path / "out")])
    _, err = capsys.readouterr()
    assert code == 4
    errors = [ln for ln in err.splitlines() if ln.startswith("optcycle: error: ")]
    assert len(errors) == 1 and all(ln.startswith(("optcycle: warning: ", "optcycle: [")) for ln in err.splitlines()
                                    if ln not in errors)                 # beside warnings only the stage lines
    assert "limits.accel" in errors[0] and "nearest target reached" in errors[0], errors[0]
    assert not (tmp_path / "out" / "cycle.json").exists()


VALIDATE = [
    ("target-85", {"target__theta_deg": 85.0}, 2, r"target\.theta_deg = 85 deg is beyond limits\.max_landing_deg = 80"),
    ("accel-5", {"limits__accel": 5.0}, 2, r"limits\.accel = 5 m/s\^2 cannot lift the disk off"),
    ("shipped-plate-accel-250", {}, 0, r"warning: the starting plate motion \(plate:\) breaks limits\.accel: its hop "
                                       r"peaks at 319\.2 m/s\^2 > 250"),
    ("radius-in-cm", {"object__r": 4.0}, 2, r"error: .*\(line \d+\): object\.r = 4 m is outside the plausible range .* "
                                            r"if you meant 4 cm, write 0\.04; if the value is meant, add "
                                            r"`confirm_unusual: \[object\.r\]` to the file\n$"),
    ("radius-confirmed", {"object__r": 4.0, "confirm_unusual": ["object.r"]}, 0,
     r"\A(optcycle: warning: the starting plate motion[^\n]*\n)*\Z"),
]


@pytest.mark.parametrize("changes, code, pattern", [v[1:] for v in VALIDATE], ids=[v[0] for v in VALIDATE])
def test_validate_catches_what_solve_would(changes, code, pattern, tmp_path, capsys):
    import re

    path = _file(tmp_path, _with(**changes))
    t0 = time.perf_counter()
    assert main(["validate", str(path)]) == code
    _, err = capsys.readouterr()
    assert re.search(pattern, err), err
    assert time.perf_counter() - t0 < 5.0                      # no NLP was built


def test_json_errors_are_a_json_object_on_stdout(tmp_path, capsys):
    path = _file(tmp_path, _with(limits__accel=5.0))
    assert main(["validate", str(path), "--json"]) == 2
    out, err = capsys.readouterr()
    data = json.loads(out)
    assert data["exit_code"] == 2 and "limits.accel" in data["error"]
    assert err.startswith("optcycle: error: ") and err.count("\n") == 1


def test_python_api_takes_degrees(user_design):
    assert user_design.target["theta"] == pytest.approx(0.3490658503988659)      # 20 deg, in rad in the file
    assert user_design.fixed_point["X"] == 0.05


def _as_in_a_terminal() -> None:
    """Ctrl-C as a terminal delivers it: a test runner started in the background (``cmd &`` in a script, as CI
    may be) ignores SIGINT, every child inherits that, and Python then leaves it ignored."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _wait_for_cpu(pid: int, seconds: float, timeout: float = 120.0) -> None:
    """Wait until the process has used ``seconds`` of CPU (Linux /proc; elsewhere: that many seconds)."""
    stat = Path(f"/proc/{pid}/stat")
    if not stat.exists():
        time.sleep(seconds)
        return
    tick, t0 = os.sysconf("SC_CLK_TCK"), time.perf_counter()
    while time.perf_counter() - t0 < timeout:
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            return
        if (int(fields[11]) + int(fields[12])) / tick >= seconds:
            return
        time.sleep(0.05)


@pytest.mark.slow
def test_an_interrupt_stops_a_multistart_solve_at_once(tmp_path):
    """Ctrl-C a few seconds into a multistart solve (the rigid model at 8 deg): exit 130 within 2 s, one line,
    no cycle.json."""
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "optcycle", "solve", str(ROOT / "problems" / "rigid.yaml"),
                             "--theta", "8", "--no-plots", "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env={**os.environ, "PYTHONUNBUFFERED": "1"}, preexec_fn=_as_in_a_terminal)
    _wait_for_cpu(proc.pid, 3.0)        # past the imports and into the design, however loaded the machine is
    assert proc.poll() is None, "the solve ended before the interrupt"
    t0 = time.perf_counter()
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=30)
    assert time.perf_counter() - t0 < 2.0
    assert proc.returncode == 130
    assert err.strip().splitlines()[-1] == "optcycle: interrupted"
    assert not (out / "cycle.json").exists()
    assert not list(out.glob(".cycle-*")) if out.exists() else True


# --- issue 18: impossible requests end with exit 4 and a key, never an internal error ------------------------------

def issue18_disk(**changes) -> dict:
    """The user study's disk (issue 18): the shipped problem (integral action, uncertainty set) with m 0.5 kg,
    r 0.06, rc 0.02, mu 0.6 on a stage of 150 m/s^2, 2 m/s, 0.1 m stroke."""
    d = yaml.safe_load((ROOT / "problems" / "paper.yaml").read_text())
    d["name"] = "mydisk"
    d["object"].update(m=0.5, r=0.06, rc=0.02, mu=0.6)
    d["limits"].update(accel=150.0, speed=2.0, stroke=0.1)
    return _changed(d, changes)


def _one_error_line(err: str) -> str:
    """The one failure line among warnings and progress lines; never a traceback."""
    lines = [ln for ln in err.splitlines() if ln.startswith(("optcycle: error", "optcycle: internal error"))]
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


def test_a_failed_first_rung_is_explained_with_its_own_nlp(tmp_path, capsys):
    """Every start fails (2 IPOPT iterations): the best failure is the ladder's first rung, a point of the simpler
    open-loop NLP. It used to be explained with the problem's own NLP (other constraint rows): `zero-size array to
    reduction operation maximum`, exit 1. Now exit 4, what the point violates by key, no cycle.json."""
    path = _file(tmp_path, issue18_disk(design__max_iter=2, design__multistarts=1))
    code = main(["solve", str(path), "--nominal", "--no-plots", "--out", str(tmp_path / "out")])
    line = _one_error_line(capsys.readouterr().err)
    assert code == 4, line
    assert line.startswith("optcycle: error: solve: no stable cycle: ") and "limits.accel" in line, line
    assert not (tmp_path / "out" / "cycle.json").exists()


def test_explaining_a_point_of_another_nlp_is_refused_clearly(paper_problem):
    """explain.active / violations check the point belongs to the NLP instead of broadcasting rows of another one;
    summary (part of an error message) leaves such a point out."""
    import numpy as np

    from optcycle.optimize import explain
    from optcycle.optimize.nlp import CycleNLP, Solution

    nlp = CycleNLP(paper_problem, robust=False)
    other = Solution("x", False, 0, 0.0, {}, np.eye(3), np.zeros((3, 2)), np.eye(2), np.zeros(3), np.zeros(33),
                     np.zeros(33), np.zeros(3))
    with pytest.raises(ValueError, match="another NLP"):
        explain.active(nlp, other)
    with pytest.raises(ValueError, match="another NLP"):
        explain.violations(nlp, other)
    assert explain.summary(nlp, other, other, 5.0) == ""


def test_a_design_error_crosses_processes_without_its_nlp():
    import pickle

    from optcycle.optimize.homotopy import DesignError

    err = DesignError("target not reached", 0.5, None, 0.2, None, nlp=object(), why="active: x [limits.accel]", tried=3)
    back = pickle.loads(pickle.dumps(err))
    assert back.nlp is None and str(back) == str(err) == ("target not reached (3 starting point(s) tried). "
                                                          "active: x [limits.accel]")


def test_the_structural_families_are_the_cycles_own_equations_and_never_binding(paper_problem):
    """Each constraint family says itself whether it is structural (an equation of the orbit, its derivatives or
    the objective's, that holds at every solution): those are equalities, the closed stage (an equality the
    problem asks for, which a design may pay for) is not one, and explain.active reports none of them even where
    their multipliers are large."""
    import numpy as np

    from optcycle.optimize import explain
    from optcycle.optimize.nlp import CycleNLP, Solution

    nlp = CycleNLP(paper_problem, robust=False)
    fams = {f.name: f for f in nlp.families}
    assert {"shooting", "sensitivities", "periodicity", "target"} <= {n for n, f in fams.items() if f.structural}
    assert "stage_closed" in fams and not fams["stage_closed"].structural
    for f in fams.values():
        if f.structural:
            assert np.all(nlp.lbg[f.start:f.stop] == nlp.ubg[f.start:f.stop]), f.name
    n = len(nlp.lbg)
    g = np.where(np.isfinite(nlp.lbg), nlp.lbg, nlp.ubg)          # every row on a bound, every multiplier large
    sol = Solution("x", True, 0, 0.0, {}, np.eye(3), np.zeros((3, 2)), np.eye(2), np.zeros(nlp.lbx.size), g,
                   np.ones(n), np.zeros(nlp.lbx.size))
    named = {b.name for b in explain.active(nlp, sol)}
    assert "stage_closed" in named
    assert not named & {n for n, f in fams.items() if f.structural}
