"""The public API's helpers around files and figures (re-exported by :mod:`optcycle.api`, where a caller finds
them): reading a problem or result as the API takes them, their warnings, figure names and figures, the
schemas, the gallery, range files, and the partial files of an interrupted run."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Iterable, Literal, Mapping, Sequence

from .problem import Problem
from .problem import load_problem as _load_problem
from .result import Result, Robustness, load_result

if TYPE_CHECKING:
    from .simulator import Simulation


def load_problem(source: str | Path | Mapping[str, Any] | None = None) -> Problem:
    """A validated problem from a YAML file, a plain mapping (as in the file), or ``None`` for the shipped
    paper problem. Raises :class:`~optcycle.problem.ProblemError` with one readable line."""
    return _load_problem(source)


def _problem(problem: Problem | str | Path | Mapping[str, Any] | None) -> Problem:
    return problem if isinstance(problem, Problem) else load_problem(problem)


def _result(result: Result | str | Path) -> Result:
    return result if isinstance(result, Result) else load_result(result)


def result_warnings(result: Result | str | Path) -> list[str]:
    """What a result records that a user must know before running it, one line each: the verification's
    failures and warnings (among them a start-up that does not get from the problem's initial state to the
    cycle) and the Monte-Carlo's missed goals; empty when none."""
    r = _result(result)
    v, rob = r.verification, r.robustness
    return ([f"verification: {f}" for f in v.failures] + list(v.warnings)
            + ([] if rob is None else [f"Monte-Carlo: {f}" for f in rob.failures]))


def unreachable_modes(result: Result | str | Path) -> list[str]:
    """The modes of a design that no gain on its feedback parameters can move, as the gain NLP of its robust plate
    found them (``solver.unreachable``: one line each, naming the copies, the multiplier and the plate parameters
    that would reach it); empty when none. What makes a target's best cycle unstable where the feedback cannot help
    (at 0 deg with ``dx1, dy2``, say)."""
    return [str(u) for u in _result(result).solver.get("unreachable", [])]


def problem_warnings(problem: Problem | str | Path | Mapping[str, Any] | None) -> list[str]:
    """What the problem allows but probably does not mean (a starting plate motion that breaks the stage's
    limits), one line each naming the problem-file key; empty when none. (What would make every solve fail is
    an error at load.)"""
    from .problem.advice import warnings

    return warnings(_problem(problem))


def check_figures(names: Iterable[str]) -> tuple[str, ...]:
    """The figure names, checked (what :func:`plot` accepts in ``figures``); raises ``ValueError`` naming the
    allowed ones."""
    from .plots import check_names

    return check_names(names)


def plot_simulation(problem: Problem, simulation: "Simulation", out_dir: str | Path, svg: bool = False) -> list[Path]:
    """Write the convergence and plate figures of a traced :func:`simulate` run (``trace=True``) into ``out_dir``;
    returns the files."""
    from .plots import write_simulation

    return write_simulation(problem, simulation, out_dir, svg=svg)


def plot_robustness(result: Result | str | Path, samples: dict[str, Any], out_dir: str | Path,
                    svg: bool = False) -> list[Path]:
    """Write ``robustness.png`` (from a Monte-Carlo's ``samples``: what :func:`robustness` returns second, or what
    :func:`design`'s ``on_monte_carlo`` receives) and ``basin.png`` (the basin grid, simulated here) into
    ``out_dir``; returns the files."""
    from .plots.robustness import write

    return write(_result(result), samples, out_dir, svg=svg)


def save_robustness(robustness: Robustness, path: str | Path, result: str | Path) -> Path:
    """Write ``robustness.json`` atomically: the result file it judges (``result``), then the figures and goals."""
    from .files import write_json

    return write_json(path, {"result": str(result), **robustness.model_dump(mode="json")})


def json_schema(kind: Literal["result", "range"] = "result", out: str | Path | None = None) -> dict[str, Any]:
    """The JSON Schema of ``cycle.json`` (``kind="result"``) or of ``range.json`` (``"range"``), generated from
    the typed files; with ``out``, also written there (atomically)."""
    if kind == "range":
        from .ranges import json_schema as schema
    else:
        from .result import json_schema as schema
    data = schema()
    if out is not None:
        from .files import write_json
        write_json(out, data)
    return data


def build_gallery(out: str | Path = "results", names: Sequence[str] | None = None, *, ranges: bool = True,
                  workers: int = 2, say: Callable[[str], None] = print) -> list[Result]:
    """Design every shipped problem (or those in ``names``) into ``out/<name>/`` with its figures, and map the
    controllable ranges of the gallery's problems (unless ``ranges`` is false), then the gallery's README.
    Raises :class:`~optcycle.optimize.homotopy.DesignError` when a problem has no stable cycle."""
    from .gallery import build

    return build(out, say, list(names) if names else None, ranges=ranges, workers=workers)


def discard_partial_files() -> None:
    """Remove every output file still being written (each is written to a temporary name and renamed when
    complete): what to call when a run is interrupted."""
    from .files import discard_partial

    discard_partial()


def load_range(path: str | Path):
    """Read and validate a ``range.json`` (or the folder holding it); one line on any problem."""
    from .ranges import load_range as _load_range

    return _load_range(path)
