"""The public Python API: the few typed functions a researcher scripts with. The command line is a thin
shell over exactly these. Units are those of the files and the CLI: SI, angles in degrees where the
name says ``_deg``; results hold radians under unit-stated keys (``Result.units``). The helpers around files and
figures live in :mod:`.apifiles` and are re-exported here."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Mapping, Sequence

import numpy as np

from .apifiles import (_problem, _result, build_gallery, check_figures, discard_partial_files, json_schema,
                       load_problem, load_range, plot_robustness, plot_simulation, problem_warnings, result_warnings,
                       save_robustness, unreachable_modes)
from .problem import Problem, ProblemError, default_problem_path
from .result import Result, ResultError, Verification, load_result, result_data

if TYPE_CHECKING:
    from .ranges import LimitSweep, RangeMap, ThetaGrid
    from .setpoints import Setpoints
    from .transitionfile import Transition


def with_target(problem: Problem, theta_deg: float | None = None, X: float | None = None,
                model: str | None = None, open_loop: bool = False) -> Problem:
    """The problem with another target (deg, m), model or without feedback; validated again."""
    changes: dict[str, Any] = {}
    if model is not None:
        changes["model"] = model
    target = problem.target.model_dump()
    if theta_deg is not None:
        target["theta_deg"] = float(theta_deg)
    if X is not None:
        target["X"] = float(X)
    if target != problem.target.model_dump():
        changes["target"] = target
    if open_loop:
        changes["feedback"] = None
    return problem.with_changes(**changes) if changes else problem


def design(problem: Problem | str | Path | Mapping[str, Any] | None = None, theta_deg: float | None = None,
           X: float | None = None, *, model: str | None = None, open_loop: bool = False, nominal: bool = False,
           say: Callable[[str], None] | None = None, progress: Callable[[int], None] | None = None,
           mc_progress: Callable[[int, int], None] | None = None,
           on_monte_carlo: Callable[[dict[str, Any]], None] | None = None, workers: int = 0,
           scheduler: str | None = None) -> Result:
    """Design a stable cycle at ``theta_deg`` (deg) and ``X`` (m) and verify it by simulation.

    What it is doing: ``say`` gets the design's stages, ``progress(k)`` the verified cycles, ``mc_progress(i, n)``
    the Monte-Carlo's runs, ``on_monte_carlo`` its data (every run's cycles: what
    :func:`optcycle.plots.robustness.write` draws).

    Defaults come from the problem. A problem with an uncertainty set gets a robust design (a copy of the
    cycle per scenario) and the Monte-Carlo in its verdict (``result.robustness``); ``nominal=True``
    designs for the nominal model only and skips the Monte-Carlo. Raises
    :class:`~optcycle.optimize.homotopy.DesignError` when no stable cycle is found. ``result.passed`` says
    whether the simulator agreed (and the Monte-Carlo met its goals).

    Units: angles in degrees in (as in the problem file and on the command line). The returned
    :class:`~optcycle.result.Result` stores what ``cycle.json`` stores, in rad, rad/s and m
    (``result.fixed_point["theta"]`` rad); its accessors named ``_deg`` give degrees back:
    ``result.theta_deg``, ``result.fixed_point_deg`` (``theta_deg``, ``dtheta_degps``, ``X``) and
    ``result.target_deg`` (``theta_deg``, ``X``)."""
    from .optimize.solve import Designer

    pb = with_target(_problem(problem), theta_deg, X, model, open_loop)
    designer = Designer.build(pb, nominal=nominal)
    designer.say, designer.mc_progress, designer.on_monte_carlo = say, mc_progress, on_monte_carlo
    designer.mapper = monte_carlo_mapper(workers, scheduler, mc_progress)
    return designer.design(progress=progress)


def monte_carlo_mapper(workers: int = 0, scheduler: str | None = None,
                       progress: Callable[[int, int], None] | None = None) -> Callable | None:
    """The Monte-Carlo's runs on the Dask executor (:func:`optcycle.parallel.run`): ``workers`` local
    single-threaded processes or the scheduler at ``scheduler``; ``None`` (the runs here, one after another) with
    ``workers`` 0 and no scheduler. Each run is plain data to its worker (the result as JSON) and seeded by
    ``(seed, run)``, so the figures are the same wherever the runs go. ``progress(i, n)`` as runs finish."""
    if scheduler is None and workers == 0:
        return None
    from . import parallel
    from .montecarlo import plain_tasks, run_one, run_plain

    def mapper(fn: Callable, tasks: list) -> list:
        if fn is not run_one:
            raise ValueError("the Monte-Carlo's mapper runs montecarlo.run_one tasks only")
        done = []

        def finished(i: int, _: Any) -> None:
            done.append(i)
            if progress is not None:
                progress(len(done), len(tasks))
        return parallel.run(run_plain, plain_tasks(tasks), workers=workers, scheduler=scheduler,
                            name="optcycle-monte-carlo", on_done=finished)
    return mapper


def robustness(result: Result | str | Path, runs: int | None = None, cycles: int | None = None,
               seed: int | None = None, *, models: Sequence[str] | None = None, mapper=None, progress=None,
               workers: int = 0, scheduler: str | None = None):
    """The Monte-Carlo of a result against the uncertainty set of its problem (a nominal design too).

    ``models`` (default: the set's) runs the machines of other models, e.g. a ``paper`` design on ``rigid``.
    The runs go here, one after another, or on Dask with ``workers`` local processes or the cluster at
    ``scheduler`` (:func:`monte_carlo_mapper`; ``mapper`` overrides both).
    Returns ``(Robustness, samples)``: the typed figures and goals, and every run's cycles (plain data)."""
    from .montecarlo import monte_carlo
    from .verdict import verdict

    r = _result(result)
    if r.problem.uncertainty is None:
        raise ProblemError("robustness: the result's problem declares no uncertainty set (add `uncertainty:`)")
    mapper = mapper or monte_carlo_mapper(workers, scheduler, progress)
    mc = monte_carlo(r, runs, cycles, seed, models=models, mapper=mapper, progress=progress)
    return verdict(r.problem, mc), mc


def verify(result: Result | str | Path, cycles: int | None = None) -> Verification:
    """Verify a result again, from its file alone, with the independent simulator."""
    from .cycle import Cycle
    from .simulator import Simulator
    from .verification import Design, verify as _verify

    r = _result(result)
    pb = r.problem
    law = r.feedback_law()
    n = 2 if law is None else 3 + law.n_integral
    d = Design(r.plate_params(), r.s_star_rel(), law, np.array(r.monodromy), n)
    return _verify(pb, Simulator(Cycle(pb, r.model)), d, cycles or pb.simulation.cycles)


def export(result: Result | str | Path, rate_hz: float = 1000.0, cycles: int = 1) -> "Setpoints":
    """The plate's setpoints for a motion controller: ``cycles`` cycles of the designed cycle (the fixed point,
    ``p*`` every cycle: roll, hop and the return that brings the stage back to where it started), sampled at
    ``rate_hz`` in world coordinates (m, m/s, m/s^2, m/s^3), as an :class:`~optcycle.setpoints.Setpoints`
    (``.write(path, "csv" | "json")``; docs/stage.md). Raises :class:`~optcycle.problem.ProblemError` with
    one line for a bad rate or number of cycles."""
    from .setpoints import Setpoints, sample  # noqa: F811 - the runtime import of the annotation's type

    r = _result(result)
    try:
        sp = sample(r.plate_params(), r.events["dt3"], float(r.plate["y1"]), r.problem.plate.X0, rate_hz, cycles)
    except ValueError as exc:
        raise ProblemError(f"export: {exc}") from None
    return Setpoints(sp.t, sp.X, sp.Y, {"source": r.name if isinstance(result, Result) else str(result), **sp.info})


def simulate(problem: Problem | str | Path | Mapping[str, Any] | None = None, cycles: int | None = None, *,
             model: str | None = None, trace: bool = False, progress: Callable[[int], None] | None = None):
    """Open-loop cycles of the problem's plate from its initial state (the article's Figs. 7, 8, 10).

    Returns a :class:`~optcycle.simulator.Simulation` (``states`` in world coordinates)."""
    from .cycle import Cycle
    from .simulator import Simulator

    pb = with_target(_problem(problem), model=model)
    cycle = Cycle(pb)
    s0 = np.array(pb.initial.vector()) - np.array([0.0, 0.0, pb.target.X])
    run = Simulator(cycle).run(s0, cycle.plate(pb.plate.values()), cycles or pb.simulation.cycles, trace=trace,
                               progress=progress)
    run.origin = pb.target.X
    return run


def analyze(problem: Problem | str | Path | Mapping[str, Any] | None = None, *, model: str | None = None):
    """Fixed point, AD and finite-difference Jacobians and multipliers of the problem's own plate motion
    (open loop), as an :class:`~optcycle.analysis.Analysis` (states relative to the target position)."""
    from .analysis import analyze as _analyze

    return _analyze(_problem(problem), model)


def plot(result: Result | str | Path, out_dir: str | Path | None = None, figures: Sequence[str] | None = None,
         svg: bool = False) -> list[Path]:
    """Write the figures of a result (all, or the named ones) into ``out_dir`` (default: beside the file)."""
    from .plots import write_all

    if out_dir is None:
        if isinstance(result, Result):
            raise ProblemError("plot: give out_dir for a result that is not a file")
        out_dir = Path(result).parent
    return write_all(_result(result), out_dir, svg=svg, only=figures)


def range_map(problem: Problem | str | Path | Mapping[str, Any] | None = None, theta="-60:60:1", limit=None, *,
              workers: int = 1, scheduler: str | None = None, out: str | Path | None = None, figures: bool = True,
              on_point: Callable[[dict], None] | None = None, on_chain: Callable[[int, int], None] | None = None,
              nominal: bool = False) -> "RangeMap":
    """The controllable range: a cycle designed and verified at every target inclination of ``theta``
    (``"START:STOP:STEP"`` in deg, stop included, or ``(start, stop, step)``) for every value of one hardware
    limit (``limit="accel=100,200,400"``: ``accel`` m/s^2, ``speed`` m/s, ``stroke`` m, ``apex`` m; None: the
    problem's own limits), by continuation with the boundaries bisected to 0.25 deg. A problem with an
    uncertainty set gets robust points (each with its Monte-Carlo) unless ``nominal``.

    Runs on ``workers`` local Dask processes (0: here, without Dask) or on the Dask scheduler at ``scheduler``.
    With ``out``, writes ``range.json``, ``range.csv``, every designed point's ``cycle.json`` under
    ``points/`` and the figures. Returns the :class:`~optcycle.ranges.RangeMap`. Scripts that use local
    workers need the usual ``if __name__ == "__main__":`` guard (workers start by spawning)."""
    from .continuation import range_map as _range_map

    rmap = _range_map(_problem(problem), theta, limit, workers=workers, scheduler=scheduler, out=out,
                      on_point=on_point, on_chain=on_chain, nominal=nominal)
    if out is not None and figures:
        from .plots.range import write_range_figures
        write_range_figures(rmap, out)                   # range.png and range_map.png
    return rmap


def theta_grid(theta: str) -> "ThetaGrid":
    """The targets a ``--theta`` text names: ``"START:STOP:STEP"`` in deg, stop included. Raises
    :class:`~optcycle.problem.ProblemError` with one line on anything else."""
    from .continuation import parse_theta

    return parse_theta(theta)


def limit_sweep(limit: str | None) -> "LimitSweep | None":
    """The hardware limit a ``--limit`` text sweeps (``"accel=100,200,400"``), or None for the problem's own
    limits. Raises :class:`~optcycle.problem.ProblemError` with one line on a bad text."""
    from .continuation import parse_limit

    return parse_limit(limit)


def range_chains(problem: Problem, grid: "ThetaGrid", sweep: "LimitSweep | None") -> int:
    """How many continuation chains :func:`range_map` runs for these targets and limit values (up and down from
    the seed, per limit value): the tasks its workers share."""
    from .continuation import chains

    return len(chains(problem, grid, sweep))


def __getattr__(name: str):
    """The error types of the heavier layers, imported when first named (``import optcycle.api`` stays light);
    with :class:`ProblemError` and :class:`ResultError` they are what a caller (the CLI) tells apart."""
    if name == "DesignError":
        from .optimize.homotopy import DesignError
        return DesignError
    if name == "AnalysisError":
        from .analysis import AnalysisError
        return AnalysisError
    if name == "TaskError":
        from .parallel import TaskError
        return TaskError
    if name == "TransitionError":
        from .transitions import TransitionError
        return TransitionError
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def transition(problem: Problem | str | Path | Mapping[str, Any] | None = None,
               start: tuple[float, float | None] = (0.0, None), end: tuple[float, float | None] = (0.0, None),
               cycles: int = 10, *, nominal: bool = False, monte_carlo: bool = True, runs: int | None = None,
               designs: tuple[Result | None, Result | None] = (None, None), say: Callable[[str], None] | None = None,
               mc_progress: Callable[[int, int], None] | None = None, settle: int | None = None) -> "Transition":
    """Move the disk from the designed cycle at ``start`` = ``(theta_deg, X)`` (deg, m; ``X`` None: the problem's
    target position) to the one at ``end`` within ``cycles`` cycles.

    Both cycles are designed with the problem's own pipeline (:func:`design`; robust with an uncertainty set
    unless ``nominal``; ``designs`` gives either ready-made, e.g. a committed ``cycle.json``), then the
    multi-cycle NLP (:mod:`optcycle.optimize.transition`) plans one plate per cycle between their fixed points;
    the plan runs with the tracking law :data:`optcycle.transitions.TRACKING`. Verified by the simulator
    (``.verification``) and, with an uncertainty set and ``monte_carlo``, judged by ``runs`` Monte-Carlo runs
    (``.monte_carlo.share``; ``settle`` cycles of the end law after the plan, default the set's transient).
    Raises :class:`~optcycle.transitions.TransitionError` (one line) when no plan within ``cycles`` exists,
    :class:`~optcycle.optimize.homotopy.DesignError` when an end cycle cannot be designed."""
    from . import transitions as tr

    if not (isinstance(cycles, int) and cycles >= 1):
        raise ProblemError(f"transition: cycles = {cycles!r}: must be a whole number >= 1")
    pb = _problem(problem)
    ends = []
    for (theta, X), given, what in zip((start, end), designs, ("start", "end")):
        if given is None:
            if say:
                say(f"designing the {what} cycle at theta {theta:g} deg")
            given = design(pb, theta, X, nominal=nominal, say=say)
        if not given.verification.passed:
            raise tr.TransitionError(f"transition: the {what} design at theta {given.theta_deg:.4g} deg is not "
                                     f"verified: {'; '.join(given.verification.failures)[:200]}")
        ends.append(given)
    A, B = ends
    s0 = A.s_star() - np.array([0.0, 0.0, B.origin])
    plan = tr.plan_between(B.problem, s0, B, cycles, A.plate_params(), say)
    if not plan.success:
        raise tr.TransitionError(
            f"no transition from theta {A.theta_deg:.4g} deg, X {A.origin:g} m to theta {B.theta_deg:.4g} deg, X "
            f"{B.origin:g} m within {cycles} cycle{'' if cycles == 1 else 's'} (IPOPT: {plan.status}); try --cycles {2 * cycles}")
    return tr.finish(pb, s0, A, B, plan, monte_carlo, runs, say, mc_progress, settle)


START_UP_CYCLES = (5, 10, 20, 30)
"""The plan lengths a start-up tries, fewest first."""


def startup(problem: Problem | str | Path | Mapping[str, Any] | None = None, end: tuple[float, float | None] = (0.0, None),
            cycles: Sequence[int] = START_UP_CYCLES, *, nominal: bool = False, monte_carlo: bool = True,
            runs: int | None = None, design_: Result | None = None, say: Callable[[str], None] | None = None,
            mc_progress: Callable[[int, int], None] | None = None, settle: int | None = None) -> "Transition":
    """The start-up from the problem's ``initial:`` state (by default the disk at rest, upright, at X 0) into the
    designed cycle at ``end`` = ``(theta_deg, X)``: the multi-cycle NLP of :func:`transition` with ``s_0`` the
    initial state, tried with each plan length of ``cycles`` in turn; the fewest that solves is planned, verified
    and (with an uncertainty set) judged by the Monte-Carlo. Raises :class:`~optcycle.transitions.TransitionError`
    naming the longest tried when none solves."""
    from . import transitions as tr

    if not cycles or not all(isinstance(n, int) and n >= 1 for n in cycles):
        raise ProblemError(f"start-up: cycles = {list(cycles)!r}: whole numbers >= 1")
    pb = _problem(problem)
    B = design_ if design_ is not None else design(pb, end[0], end[1], nominal=nominal, say=say)
    if not B.verification.passed:
        raise tr.TransitionError(f"start-up: the design at theta {B.theta_deg:.4g} deg is not verified: "
                                 f"{'; '.join(B.verification.failures)[:200]}")
    s0 = np.array(pb.initial.vector()) - np.array([0.0, 0.0, B.origin])
    status = "not tried"
    for n in sorted(cycles):
        plan = tr.plan_between(B.problem, s0, B, int(n), None, say)
        status = plan.status
        if plan.success:
            break
    else:
        raise tr.TransitionError(
            f"start-up: no start-up from the initial state (initial:) into theta {B.theta_deg:.4g} deg, X {B.origin:g} m "
            f"within {max(cycles)} cycles (IPOPT: {status}); try more cycles")
    if say:
        say(f"start-up: {len(plan.plates)} cycles")
    return tr.finish(pb, s0, None, B, plan, monte_carlo, runs, say, mc_progress, settle)


def parse_target(text: str, option: str) -> tuple[float, float | None]:
    """``THETA[,X]`` of the command line (deg, m) as ``(theta_deg, X or None)``; :class:`ProblemError` if not."""
    from .transitions import parse_target as parse

    return parse(text, option)


def write_transition(tr: "Transition", out: str | Path, plots: bool = True, svg: bool = False) -> list[Path]:
    """A transition's (or start-up's) ``transition.json``, ``setpoints.csv`` (its planned cycles at 1 kHz) and
    ``transition.png`` into ``out``; the files written."""
    out = Path(out)
    files = [tr.save(out / "transition.json"), tr.setpoints().write(out / "setpoints.csv")]
    if plots:
        from .plots.transition import write as draw

        files += draw(tr, out, svg)
    return files


def transition_summary(tr: "Transition") -> str:
    """A few lines for the terminal: the plan, the simulator's verdict, the Monte-Carlo."""
    from .transitions import summary

    return summary(tr)

__all__ = ["Problem", "ProblemError", "Result", "ResultError", "analyze", "build_gallery", "check_figures", "default_problem_path", "design", "discard_partial_files",
           "export", "json_schema", "limit_sweep", "load_problem", "load_range", "load_result", "monte_carlo_mapper", "plot", "plot_robustness", "result_data",
           "plot_simulation", "problem_warnings", "range_chains", "result_warnings", "range_map", "robustness", "save_robustness", "simulate",
           "parse_target", "startup", "theta_grid", "transition", "transition_summary", "unreachable_modes", "verify",
           "with_target", "write_transition"]
