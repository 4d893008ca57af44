"""The committed gallery (results/) still matches what the code produces."""

import math
import re

import pytest

from optcycle import gallery
from optcycle.plots import FIGURES
from optcycle.problem import load_problem
from optcycle.result import load_result

from helpers import ROOT

PROBLEMS = gallery.shipped_problems()


def test_every_shipped_problem_has_a_committed_result():
    assert [p.stem for p in PROBLEMS][:1] == ["paper"]
    for path in PROBLEMS:
        name = load_problem(path).name
        folder = ROOT / "results" / name
        assert (folder / "cycle.json").is_file(), f"results/{name}/cycle.json missing: run `optcycle gallery`"
        for stem in FIGURES:
            assert (folder / f"{stem}.png").is_file()
        assert (folder / "cycle.gif").is_file()
        if load_problem(path).uncertainty is not None:             # the Monte-Carlo's figures beside them
            assert (folder / "robustness.png").is_file() and (folder / "basin.png").is_file()
        assert f"## {name}" in (ROOT / "results" / "README.md").read_text()


def test_differences_tells_solver_noise_from_a_change():
    """A relative change below ``rtol`` (1e-5) is solver noise; one above it is named by its field; results of two
    plate families say only that."""
    r = load_result(ROOT / "results" / "paper" / "cycle.json")
    noisy = load_result(ROOT / "results" / "paper" / "cycle.json")
    noisy.plate["dx1"] *= 1 + 1e-7
    assert gallery.differences(r, noisy) == []
    changed = load_result(ROOT / "results" / "paper" / "cycle.json")
    changed.plate["dx1"] *= 1.001
    assert [d.split(":")[0] for d in gallery.differences(r, changed)] == ["plate"]
    via = load_result(ROOT / "results" / "paper_via" / "cycle.json")
    assert gallery.differences(r, via) == ["plate family: committed quintic vs now via"]


def _sections(text: str, level: str) -> dict[str, str]:
    """The README's sections at a heading level ('## ' or '### '), by heading."""
    parts = re.split(rf"^{level}(.+)$", text, flags=re.M)
    return dict(zip(parts[1::2], parts[2::2]))


README = (ROOT / "results" / "README.md").read_text()


@pytest.mark.parametrize("name", [load_problem(p).name for p in PROBLEMS])
def test_the_readme_states_what_each_result_file_holds(name):
    """results/README.md's paragraph of each result: the model, the mode, the target, the radius and the verdict
    it states are the committed cycle.json's, and every figure it shows is a file."""
    r = load_result(ROOT / "results" / name / "cycle.json")
    text = _sections(README, "## ")[name].split("\n### ")[0]
    assert re.search(r"Model `(\w+)`", text)[1] == r.model
    assert ("open loop (blind)" in text) == (r.feedback is None)
    assert float(re.search(r"target theta = (\S+) deg", text)[1]) == pytest.approx(math.degrees(r.target["theta"]),
                                                                                     abs=5e-3)
    assert float(re.search(r"Spectral radius \*\*([0-9.]+)\*\*", text)[1]) == pytest.approx(r.spectral_radius,
                                                                                              abs=5e-7)
    assert re.search(r"verification \*\*(\w+)\*\*", text)[1] == ("passed" if r.verification.passed else "FAILED")
    shown = re.findall(r"!\[[^]]*\]\(([^)]+)\)", _sections(README, "## ")[name])
    assert {f"{name}/{f}.png" for f in FIGURES} <= set(shown)
    if r.problem.uncertainty is not None:
        assert {f"{name}/robustness.png", f"{name}/basin.png"} <= set(shown)
    assert all((ROOT / "results" / f).is_file() for f in shown), shown


@pytest.mark.parametrize("name, sub", [(n, sub) for n, maps in gallery.RANGES.items() for sub, *_ in maps])
def test_the_readme_states_what_each_range_map_holds(name, sub):
    """A range map is called robust in the README exactly when its problem declares an uncertainty set (and the
    map says its points are robust); the reachable intervals and counts it states are the range.json's points."""
    import json

    data = json.loads((ROOT / "results" / name / sub / "range.json").read_text())
    robust = load_problem(ROOT / "problems" / f"{name}.yaml").uncertainty is not None
    assert data["robust"] == robust
    heads = [h for h in _sections(README, "### ") if h.startswith(f"{name}: the controllable range")]
    text = next(body for h, body in _sections(README, "### ").items() if h in heads and f"/{sub}/" in body)
    text = text.split("\n## ")[0]                                   # up to the next result's section
    assert ("robust designs, each with its Monte-Carlo" in text) == robust
    assert ("nominal designs" in text) == (not robust)
    bullets = [ln for ln in text.splitlines() if ln.startswith("- ")]
    assert len(bullets) == len(data["reach"])
    for line, reach in zip(bullets, data["reach"]):
        points = [p for p in data["points"] if p["limit_value"] == reach["limit_value"]]
        verified = sorted(p["theta_deg"] for p in points if p["status"] == "verified")
        assert f"{sum(p['status'] == 'verified' for p in points)} verified" in line
        lo, hi = (float(x) for x in re.search(r"\*\*([-+0-9.]+) to ([-+0-9.]+) deg\*\*", line).groups())
        assert lo in verified and hi in verified                    # both ends are verified points
        seed = data["seed_deg"]
        assert all(p["status"] == "verified" for p in points if lo <= p["theta_deg"] <= hi and p["kind"] == "grid"), \
            (name, sub, line)
        assert lo <= seed <= hi


ROBUST = [p for p in PROBLEMS if p.stem != "paper" and load_problem(p).uncertainty is not None]
REPRODUCED = [p for p in PROBLEMS if p.stem != "paper" and p not in ROBUST]
"""The paper problem's committed result is reproduced byte for byte by the README's quick start in a fresh
clone (tests/test_readme.py: the clone stays clean): that is the robust pipeline end to end. The other robust
problems (two minutes each) are checked from their files here; the rest are re-designed."""


@pytest.mark.slow
@pytest.mark.parametrize("path", REPRODUCED, ids=[p.stem for p in REPRODUCED])
def test_committed_result_is_reproduced(path):
    pb = load_problem(path)
    committed = load_result(ROOT / "results" / pb.name / "cycle.json")
    fresh = gallery.design(pb)
    assert gallery.differences(committed, fresh) == []


@pytest.mark.parametrize("path", ROBUST, ids=[p.stem for p in ROBUST])
def test_committed_robust_result_is_of_the_shipped_problem_and_verifies(path):
    """The problem inside the committed file is the shipped one as it stands, the simulator verifies the file
    again, and its Monte-Carlo block is that of the declared set (its verdict consistent with its figures)."""
    import optcycle
    from optcycle.verdict import verdict

    pb = load_problem(path)
    committed = load_result(ROOT / "results" / pb.name / "cycle.json")
    # the design may have refined the Runge-Kutta steps until the simulator agreed (the result says so)
    as_shipped = committed.problem.with_changes(discretisation=pb.discretisation.model_dump())
    assert as_shipped == pb, "stale: run `optcycle gallery " + pb.name + "`"
    again = optcycle.verify(committed)
    assert again.passed, again.failures
    rob = committed.robustness
    mc = pb.uncertainty.monte_carlo
    assert rob is not None and (rob.runs, rob.cycles) == (mc.runs, mc.cycles)
    assert set(rob.models) == set(pb.uncertainty.models or [committed.model])    # empty: the problem's model
    figures = {"runs": rob.runs, "cycles": rob.cycles, "transient": rob.transient, "seed": rob.seed,
               "models": {k: v.model_dump() for k, v in rob.models.items()}}
    again_verdict = verdict(pb, figures)
    assert (again_verdict.passed, again_verdict.failures) == (rob.passed, rob.failures)
