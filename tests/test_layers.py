"""The import graph's rules (issue 15 item 3), by the analysis of tools/imports.py (read with ast, nothing
imported): no import circles, the problem layer imports nothing above it, the CLI is a shell over the API."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

TOOL = Path(__file__).resolve().parents[1] / "tools" / "imports.py"


@pytest.fixture(scope="module")
def imports():
    spec = importlib.util.spec_from_file_location("optcycle_tools_imports", TOOL)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod                 # dataclasses look their module up there
    spec.loader.exec_module(mod)
    yield mod
    sys.modules.pop(spec.name, None)


@pytest.fixture(scope="module")
def analysis(imports):
    return imports.analyse()


def _lines(edges) -> str:
    return "\n".join(f"{e.src} -> {e.dst} ({e.kind}, line {e.line})" for e in edges)


def test_no_import_cycles(analysis):
    assert analysis.cycles == [], "import circles:\n" + _lines(analysis.cycle_edges)


def test_problem_layer_imports_nothing_above_it(analysis, imports):
    rank = imports.RANK
    up = [e for e in analysis.edges if e.src.startswith("optcycle.problem")
          and rank[imports.layer_of(e.dst)] > rank["problem"]]
    assert up == [], "optcycle/problem/ imports upward:\n" + _lines(up)


def test_no_upward_imports(analysis):
    assert analysis.upward == [], "upward imports:\n" + _lines(analysis.upward)


def test_cli_imports_only_the_api_and_its_presentation(analysis):
    assert analysis.cli_imports == [], "the command line (cli*.py) imports past optcycle.api:\n" + _lines(analysis.cli_imports)


def test_every_module_has_a_layer(analysis, imports):
    for m in analysis.modules:
        imports.layer_of(m)                      # raises naming the module


def test_the_analysis_sees_a_circle(tmp_path, imports):
    """The checks can fail: a circle through a function-level import, a typing one and an upward one are found."""
    pkg = tmp_path / "optcycle"
    (pkg / "problem").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "plates.py").write_text("def f():\n    from .problem import schema\n")
    (pkg / "problem" / "__init__.py").write_text("")
    (pkg / "problem" / "schema.py").write_text(
        "from typing import TYPE_CHECKING\nfrom ..plates import f\nif TYPE_CHECKING:\n    from .. import cli\n")
    (pkg / "cli.py").write_text("from . import api\nfrom .problem import schema\n")
    (pkg / "api.py").write_text("")
    a = imports.analyse(tmp_path)
    assert a.cycles == [["optcycle.cli", "optcycle.plates", "optcycle.problem.schema"]]
    assert {(e.src, e.dst, e.kind) for e in a.cycle_edges} == {
        ("optcycle.plates", "optcycle.problem.schema", "function"), ("optcycle.problem.schema", "optcycle.plates", "module"),
        ("optcycle.problem.schema", "optcycle.cli", "typing"), ("optcycle.cli", "optcycle.problem.schema", "module")}
    assert {(e.src, e.dst, e.kind) for e in a.upward} == {     # plates are below the problem, the CLI above it
        ("optcycle.plates", "optcycle.problem", "function"), ("optcycle.plates", "optcycle.problem.schema", "function"),
        ("optcycle.problem.schema", "optcycle.cli", "typing")}
    assert {e.dst for e in a.cli_imports} == {"optcycle.problem", "optcycle.problem.schema"}   # the package runs too


def test_every_name_a_module_exports_exists():
    """Each module's ``__all__`` names only what it defines or imports (a missing one breaks ``import *``)."""
    import importlib
    import pkgutil

    import optcycle

    missing = []
    for info in pkgutil.walk_packages(optcycle.__path__, "optcycle."):
        if info.name.endswith("__main__"):
            continue
        mod = importlib.import_module(info.name)
        missing += [f"{info.name}.{n}" for n in getattr(mod, "__all__", ()) if not hasattr(mod, n)]
    assert missing == []
