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
        assert f"## {name}" in (ROOT / "results" / "README.md").read_text()


def test_differences_sees_a_change():
    r = load_result(ROOT / "results" / "paper" / "cycle.json")
    other = load_result(ROOT / "results" / "paper" / "cycle.json")
    assert gallery.differences(r, other) == []
    other.plate["dx1"] *= 1.001
    assert any("plate" in d for d in gallery.differences(r, other))


@pytest.mark.slow
@pytest.mark.parametrize("path", PROBLEMS, ids=[p.stem for p in PROBLEMS])
def test_committed_result_is_reproduced(path):
    pb = load_problem(path)
    committed = load_result(ROOT / "results" / pb.name / "cycle.json")
    fresh = gallery.design(pb)
    assert gallery.differences(committed, fresh) == []
