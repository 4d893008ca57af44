"""The public Python API: typed functions in the files' units, the README's example, and coordinates
relative to the target (any X gives the same design, shifted)."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

import optcycle

from helpers import ROOT


@pytest.fixture(scope="module")
def problem(paper_classic):
    return paper_classic


@pytest.fixture(scope="module")
def at_zero(problem):
    return optcycle.design(problem, theta_deg=5.0, X=0.0)


@pytest.mark.parametrize("X", [1e6, -5.0])
def test_any_target_position_gives_the_same_design_shifted(problem, at_zero, X):
    """Translation invariance, kept exact in the numbers: the internals work relative to the target."""
    r = optcycle.design(problem, theta_deg=5.0, X=X)
    assert r.verification.passed, r.verification.failures
    assert r.fixed_point["X"] == X and r.target["X"] == X
    np.testing.assert_allclose(r.plate_params().vector(), at_zero.plate_params().vector(), rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(r.s_star_rel(), at_zero.s_star_rel(), rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(r.feedback.K, at_zero.feedback.K, rtol=1e-10, atol=1e-12)
    assert r.spectral_radius == pytest.approx(at_zero.spectral_radius, rel=1e-10)
    assert r.verification.monodromy_agreement < 1e-5


def test_units_are_those_of_the_files(at_zero):
    """theta_deg is degrees (20 means 20 deg, not 20 rad); the result states its own units."""
    assert at_zero.target["theta"] == pytest.approx(math.radians(5.0), abs=1e-15)
    assert at_zero.problem.target.theta_deg == 5.0
    assert at_zero.units["theta"] == "rad" and at_zero.units["dtheta"] == "rad/s"


def test_degrees_in_degrees_out_by_name_and_the_file_unchanged():
    """design() takes degrees; the Result keeps cycle.json's radians and names its degree accessors (issue 18:
    `design()` takes degrees and returns radians)."""
    r = optcycle.load_result(ROOT / "results" / "paper" / "cycle.json")
    assert r.target_deg == {"theta_deg": pytest.approx(r.problem.target.theta_deg, abs=1e-12), "X": r.target["X"]}
    assert r.theta_deg == pytest.approx(5.0, abs=1e-6)
    fp = r.fixed_point_deg
    assert set(fp) == {"theta_deg", "dtheta_degps", "X"}
    assert fp["dtheta_degps"] == pytest.approx(math.degrees(r.fixed_point["dtheta"]), rel=1e-15)
    assert fp["X"] == r.fixed_point["X"]
    assert r.fixed_point["theta"] == pytest.approx(math.radians(5.0), abs=1e-8)     # the stored field stays in rad
    d = r.to_dict()
    assert "theta_deg" not in d and "fixed_point_deg" not in d and "target_deg" not in d
    assert "theta_deg" in optcycle.design.__doc__ and "fixed_point_deg" in optcycle.design.__doc__


def test_load_problem_from_a_mapping():
    import yaml

    data = yaml.safe_load((ROOT / "problems" / "paper.yaml").read_text())
    assert optcycle.load_problem(data) == optcycle.load_problem()
    data["object"]["m"] = "heavy"
    with pytest.raises(optcycle.ProblemError, match=r"object\.m = 'heavy'"):
        optcycle.load_problem(data)


def test_verify_a_result_from_its_file():
    v = optcycle.verify(ROOT / "results" / "paper" / "cycle.json")   # the problem's 100 cycles
    assert v.passed, v.failures
    assert v.fixed_point_residual < 1e-8


def _python_blocks(text: str) -> list[str]:
    return re.findall(r"```python\n(.*?)```", text, re.S)


@pytest.mark.slow
def test_the_readme_python_example_runs(tmp_path, monkeypatch):
    """Every ```python block of the README runs as written (in a scratch folder)."""
    blocks = _python_blocks((ROOT / "README.md").read_text())
    assert blocks, "README.md has no Python example"
    monkeypatch.chdir(tmp_path)
    for code in blocks:
        exec(compile(code, "README.md", "exec"), {"__name__": "__readme__"})


def test_every_api_name_is_the_function_after_any_import():
    """No submodule shadows an API function (importing optcycle.X sets the package's attribute X)."""
    import importlib
    import pkgutil

    from optcycle import api
    for mod in pkgutil.iter_modules(optcycle.__path__):
        if mod.name not in ("__main__", "cli"):
            importlib.import_module(f"optcycle.{mod.name}")
    for name in api.__all__:
        assert getattr(optcycle, name) is getattr(api, name), name
