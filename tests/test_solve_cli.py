"""``optcycle solve`` on a robust problem: the Monte-Carlo figures it writes from its own Monte-Carlo, and what it
shows while it works (a line per stage off a terminal, nothing with --quiet, IPOPT's iterations counted)."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

import optcycle
from optcycle.cli import main

ROBUST_RESULT = Path(__file__).resolve().parents[1] / "results" / "paper" / "cycle.json"
STAGE = re.compile(r"^optcycle: \[ *(\d+\.\d) s\] (.+)$")


@pytest.fixture()
def fake_design(monkeypatch):
    """``api.design`` stood in for by the committed robust result and a small Monte-Carlo of it, calling the
    hooks as the Designer does (stages, verified cycles, the Monte-Carlo's runs and its data); the ordinary
    figures stubbed out. Counts the Monte-Carlos run."""
    from optcycle import api, montecarlo, verdict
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
        return shipped.model_copy(update={"robustness": verdict.verdict(shipped.problem, mc)})

    monkeypatch.setattr(montecarlo, "monte_carlo", counted)
    monkeypatch.setattr(api, "design", design)
    monkeypatch.setattr(api, "plot", lambda *a, **k: [])
    return count


def _exit_of(out: Path) -> int:
    """The exit the written result calls for: 0 where its Monte-Carlo meets every goal, 3 where it misses one."""
    return 0 if optcycle.load_result(out / "cycle.json").robustness.passed else 3


def test_solve_of_a_robust_problem_writes_its_monte_carlo_figures(fake_design, tmp_path, capsys, monkeypatch):
    """robustness.png and basin.png beside cycle.json, drawn from the Monte-Carlo the solve ran (no second one).
    The basin on a 3 x 3 grid (the figure's 9 x 9 is about 10,000 simulated cycles: the quick-start test draws it)."""
    from PIL import Image

    from optcycle.plots import robustness as figure
    monkeypatch.setattr(figure, "BASIN_DEG", figure.BASIN_DEG[::4])
    monkeypatch.setattr(figure, "BASIN_DEGPS", figure.BASIN_DEGPS[::4])

    code = main(["solve", "--out", str(tmp_path), "--json"])
    assert code == _exit_of(tmp_path)
    files = [Path(f).name for f in json.loads(capsys.readouterr().out)["files"]]
    assert files == ["cycle.json", "robustness.png", "basin.png"]
    for name in ("robustness.png", "basin.png"):
        with Image.open(tmp_path / name) as im:
            assert im.size[0] >= 600 and len(im.convert("RGB").getcolors(1 << 20)) > 50
    assert fake_design["monte_carlo"] == 1


@pytest.mark.parametrize("flags", [["--no-plots"], ["--figures", "multipliers"]])
def test_solve_writes_no_monte_carlo_figure_unasked(fake_design, tmp_path, capsys, flags):
    assert main(["solve", "--out", str(tmp_path), "--json"] + flags) == _exit_of(tmp_path)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cycle.json"]
    assert fake_design["monte_carlo"] == 1


def test_solve_off_a_terminal_says_each_stage_with_its_time(fake_design, tmp_path, capsys):
    assert main(["solve", "--out", str(tmp_path), "--no-plots"]) == _exit_of(tmp_path)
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
    assert main(["solve", "--out", str(tmp_path), "--no-plots", "--quiet"]) == _exit_of(tmp_path)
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


def test_open_loop_on_a_robust_problem_says_at_once_why_not():
    """A blind plate cannot hold X: one line naming the goal, exit 4, within seconds (it ran minutes before
    ending with a page of violated scenario constraints)."""
    import subprocess
    import sys

    p = subprocess.run([sys.executable, "-m", "optcycle", "solve", "--open-loop", "--no-plots", "--quiet"],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 4
    lines = [ln for ln in p.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "uncertainty.goals.X_err" in lines[0] and "--open-loop --nominal" in lines[0]
