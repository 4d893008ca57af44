"""The committed gallery (results/) still matches what the code produces."""

from pathlib import Path

import pytest

from optcycle import gallery
from optcycle.plots import FIGURES
from optcycle.problem import load_problem
from optcycle.result import load_result

ROOT = Path(__file__).resolve().parents[1]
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


def test_differences_sees_a_change():
    r = load_result(ROOT / "results" / "paper" / "cycle.json")
    other = load_result(ROOT / "results" / "paper" / "cycle.json")
    assert gallery.differences(r, other) == []
    other.plate["dx1"] *= 1.001
    assert any("plate" in d for d in gallery.differences(r, other))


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
    from optcycle.montecarlo import verdict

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
