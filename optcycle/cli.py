"""The ``optcycle`` command: parse, call, print. No physics here.

Exit codes: 0 success; 2 bad input; 3 solved but verification failed; 4 no cycle found or the
solver failed; 1 an internal error (reported in one line; ``--debug`` shows the traceback); 130
interrupted (Ctrl-C: partial files removed, local Dask workers shut down, one line).
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import logging
import math
import os
import sys
import threading
from pathlib import Path
from typing import TYPE_CHECKING, Any, Iterator, Sequence

import numpy as np

from . import api, report
from .api import Problem, ProblemError, default_problem_path

if TYPE_CHECKING:
    from .progress import Progress

EXIT_OK, EXIT_INTERNAL, EXIT_INPUT, EXIT_UNVERIFIED, EXIT_NO_CYCLE, EXIT_INTERRUPTED = 0, 1, 2, 3, 4, 130
ON_INTERRUPT: list = []
"""Callables run when the user interrupts (e.g. closing a Dask cluster), after partial files are removed."""


class CliError(Exception):
    def __init__(self, message: str, code: int) -> None:
        super().__init__(message)
        self.code = code


def _load(args: argparse.Namespace) -> Problem:
    problem = api.load_problem(args.problem)
    try:
        return api.with_target(problem, getattr(args, "theta", None), getattr(args, "x", None),
                               getattr(args, "model", None), getattr(args, "open_loop", False))
    except ProblemError as exc:
        raise ProblemError(f"command-line option: {exc}") from None


def _emit(args: argparse.Namespace, text: str, data: dict[str, Any]) -> None:
    if args.json:
        print(json.dumps(data, indent=2))
    elif not getattr(args, "quiet", False):
        print(text)


# --- verbs ----------------------------------------------------------------------------------------

def _warn(args: argparse.Namespace, pb: Problem) -> list[str]:
    """The problem's warnings (probable unit mistakes, a starting plate outside the limits), on stderr."""
    found = api.problem_warnings(pb)
    if not getattr(args, "quiet", False):
        for w in found:
            print(f"optcycle: warning: {w}", file=sys.stderr)
    return found


def _validate_result(args: argparse.Namespace, data: Any) -> int:
    """``validate cycle.json``: the file checked like a problem file (strict schema, one line on any fault), and
    what it records a user must know before running it: the verdict's failures and warnings (among them whether
    the disk gets from the problem's initial state to the cycle) and the Monte-Carlo goals missed."""
    try:
        r = api.load_result(args.problem, data)
    except api.ResultError as exc:
        raise CliError(f"validate: {exc}", EXIT_INPUT) from None
    v, rob = r.verification, r.robustness
    found = api.result_warnings(r)
    if not getattr(args, "quiet", False):
        for w in found:
            print(f"optcycle: warning: {w}", file=sys.stderr)
    ini = v.initial
    start = ("not run" if ini is None else "reaches the cycle" if ini.reaches else "does not reach the cycle")
    mc = "none" if rob is None else ("goals met" if rob.passed else f"{len(rob.failures)} goal(s) missed")
    text = (f"{args.problem}: valid result" + (f" ({len(found)} warning(s))" if found else "") +
            f"\n  name {r.name}   model {r.model}   target theta {math.degrees(r.target['theta']):.6g} deg, "
            f"X {r.target['X']:g} m   spectral radius {r.spectral_radius:.4g}\n"
            f"  verification {'PASSED' if v.passed else 'FAILED'}   from the initial state: {start}   "
            f"Monte-Carlo: {mc}")
    _emit(args, text, {"valid": True, "kind": "result", "warnings": found, "verified": v.passed,
                       "initial_reaches": None if ini is None else ini.reaches,
                       "goals_met": None if rob is None else rob.passed})
    return EXIT_OK


def cmd_validate(args: argparse.Namespace) -> int:
    data = api.result_data(args.problem)
    if data is not None:
        return _validate_result(args, data)
    pb = _load(args)
    found = _warn(args, pb)
    fb = "none (open loop)" if pb.feedback is None else ", ".join(pb.feedback.parameters)
    text = (f"{args.problem or default_problem_path()}: valid" + (f" ({len(found)} warning(s))" if found else "") +
            f"\n  name {pb.name}   model {pb.model}   plate family {pb.plate.family}   I = {pb.object.inertia:.4g} "
            f"kg m^2{' (default m r^2/2)' if pb.object.I is None else ''}   mu {pb.object.mu:g}\n"
            f"  target theta {pb.target.theta_deg:g} deg, X {pb.target.X:g} m   feedback: {fb}")
    _emit(args, text, {"valid": True, "warnings": found, "problem": pb.model_dump(mode="json")})
    return EXIT_OK


def cmd_simulate(args: argparse.Namespace) -> int:
    pb = _load(args)
    n = args.cycles or pb.simulation.cycles
    if n < 1:
        raise ProblemError(f"command-line option: --cycles = {n}: must be at least 1")
    plots = not args.no_plots
    run = api.simulate(pb, n, trace=plots, progress=_progress(args, n))
    X0 = pb.target.X
    rows = []
    for k, rec in enumerate(run.records, 1):
        rows.append([str(k), f"{math.degrees(rec.s1[0]):+.5f}", f"{math.degrees(rec.s1[1]):+.4f}",
                     f"{rec.s1[2] + X0:+.6f}", f"{rec.t_liftoff:.6f}", f"{rec.t_flight:.6f}",
                     "; ".join(rec.violations) or "ok"])
    s0 = np.array(pb.initial.vector())
    text = "\n".join([
        f"optcycle simulate: {pb.name} (model {pb.model}), open loop from the initial state, {n} cycles",
        "  plate  " + report.plate_line(pb.plate_motion()),
        "  start  " + report.state_line(s0),
        report.table(rows, ["k", "theta deg", "dtheta deg/s", "X m", "t_liftoff s", "t_flight s", "checks"]),
    ] + ([f"  stopped: {run.stopped}"] if run.stopped else []))
    figures: list[Path] = []
    if plots:
        out = Path(args.out) if args.out else Path("results") / pb.name / "simulate"
        figures = api.plot_simulation(pb, run, out, svg=args.svg)
        text += f"\n  wrote {len(figures)} figures in {out}"
    states = run.states + np.array([0.0, 0.0, X0]) if len(run.records) else np.zeros((0, 3))
    data = {"problem": pb.name, "model": pb.model, "states": states.tolist(), "stopped": run.stopped,
            "cycles": [r.summary() for r in run.records],
            "files": [str(f) for f in figures]}
    _emit(args, text, data)
    return EXIT_OK


def cmd_analyze(args: argparse.Namespace) -> int:
    pb = _load(args)
    try:
        a = api.analyze(pb)
    except api.AnalysisError as exc:
        raise CliError(f"analyze: {exc}", EXIT_NO_CYCLE) from None
    fp, rec = a.fixed_point, a.fixed_point.record
    theta = fp.s[0]
    s_world = fp.s + np.array([0.0, 0.0, pb.target.X])
    rho = a.designed_radius
    text = "\n".join([
        f"optcycle analyze: {pb.name} (model {a.model}, I = {pb.object.inertia:.4g} kg m^2"
        f"{', default m r^2/2' if pb.object.I is None else ''}), open loop",
        "  plate        " + report.plate_line(a.plate),
        "  fixed point  " + report.state_line(s_world) + f"   residual {fp.residual:.1e}",
        f"  drift        X moves {fp.drift:+.6f} m per cycle (open loop the position is neutral: "
        "translation invariance)",
        "  events       " + report.events_line(rec),
        "  multipliers",
        report.multiplier_rows([("    AD", a.multipliers), ("    FD", a.fd_multipliers)]),
        "  monodromy M = dP/ds over (theta rad, dtheta rad/s, X m)",
        report.side_by_side(a.M_ad, a.M_fd),
        f"  |M_AD - M_FD| / |M_FD| = {a.agreement:.2e} (scaled coordinates)",
        f"  det A(theta, dtheta) = {np.linalg.det(a.M_ad[:2, :2]):.10f}   cos^2(theta*) = {math.cos(theta) ** 2:.10f}"
        f"   lower bound on rho: sqrt|det A| = {a.det_bound:.6f}",
        f"  stability    spectral radius of the (theta, dtheta) modes {rho:.6g}: "
        + ("STABLE" if rho < 1 else "UNSTABLE"),
        "  checks at the fixed point",
        report.check_rows(rec.checks, "    "),
        f"    the roll needs mu >= {rec.roll_friction_ratio:.4g}"
        + (f": it slips at mu = {pb.object.mu:g}" if rec.roll_friction_ratio > pb.object.mu else ""),
        f"    slip window {rec.slip_window_s * 1e6:.3g} us before lift-off (N -> 0 while f stays finite: reported)",
    ])
    data = {
        "problem": pb.name, "model": a.model, "plate": a.plate.floats(),
        "fixed_point": dict(zip(("theta", "dtheta", "X"), s_world.tolist())), "residual": fp.residual,
        "drift": fp.drift,
        "events": {"t_liftoff": rec.t_liftoff, "t_flight": rec.t_flight, "dt3": rec.dt3},
        "multipliers": [{"re": z.real, "im": z.imag} for z in a.multipliers],
        "fd_multipliers": [{"re": z.real, "im": z.imag} for z in a.fd_multipliers],
        "monodromy": a.M_ad.tolist(), "fd_monodromy": a.M_fd.tolist(), "agreement": a.agreement,
        "det": float(np.linalg.det(a.M_ad[:2, :2])), "cos2_theta": math.cos(theta) ** 2,
        "spectral_radius": rho, "stable": rho < 1,
        "physics": rec.summary(),
    }
    _emit(args, text, data)
    return EXIT_OK


def cmd_solve(args: argparse.Namespace) -> int:
    import time

    from .progress import listening

    only = _figures(args)                       # a bad name is bad input before any design
    pb = _load(args)
    _warn(args, pb)
    out = Path(args.out) if args.out else Path("results") / pb.name
    robust = pb.uncertainty is not None and not args.nominal
    cycles = pb.simulation.cycles
    mc: list[dict[str, Any]] = []               # the Monte-Carlo the design ran: its figures are drawn from it
    t0 = time.perf_counter()
    with _display(args) as show, listening(show.iteration):
        show.stage(f"designing {pb.name} at theta {pb.target.theta_deg:g} deg ("
                   f"{'robust: the uncertainty set, then its Monte-Carlo' if robust else 'nominal'})")
        try:
            result = api.design(pb, say=show.say, nominal=args.nominal,
                                progress=lambda k: show.counted(k, cycles, "perturbed start, cycle"),
                                mc_progress=lambda i, n: show.counted(i, n, "run"), on_monte_carlo=mc.append)
        except api.DesignError as exc:
            raise CliError(f"solve: no stable cycle: {exc}", EXIT_NO_CYCLE) from None
        wall = time.perf_counter() - t0
        path = result.save(out / "cycle.json")
        figures = []
        if not args.no_plots:
            show.stage(f"writing figures to {out}")
            figures = api.plot(result, out, figures=only, svg=args.svg)
            if mc and only is None:             # robustness.png and basin.png cannot be named in --figures
                figures += api.plot_robustness(result, mc[-1], out, svg=args.svg)
        show.close("done")
    data = result.to_dict()
    data["files"] = [str(path)] + [str(f) for f in figures]
    startup = _startup(args, pb, result, out) if getattr(args, "startup", False) else ""
    if startup:
        data["startup"] = startup
    _emit(args, report.design_summary(result, wall) + f"\n  wrote {path}" +
          (f" and {len(figures)} figures in {out}" if figures else "") + (f"\n  {startup}" if startup else ""), data)
    if result.spectral_radius >= 1:
        raise CliError(f"solve: no stable cycle found: the best cycle has spectral radius {result.spectral_radius:.6g}"
                       f"{_bound_text(result)} (written to {path} for inspection)", EXIT_NO_CYCLE)
    return EXIT_OK if result.passed else EXIT_UNVERIFIED


def cmd_transition(args: argparse.Namespace) -> int:
    pb = api.load_problem(args.problem)
    rest = args.start.strip().lower() == "rest"
    start, end = None if rest else api.parse_target(args.start, "--from"), api.parse_target(args.end, "--to")
    designs = tuple(None if f is None else api.load_result(f) for f in (args.from_result, args.to_result))
    out = Path(args.out) if args.out else Path("results") / pb.name / ("startup" if rest else "transition")
    common = {"nominal": args.nominal, "monte_carlo": not args.nominal, "runs": args.runs}
    with _display(args) as show:
        common.update(say=show.say, mc_progress=lambda i, n: show.counted(i, n, "run"))
        try:
            if rest:
                tr = api.startup(pb, end, api.START_UP_CYCLES if args.cycles is None else (args.cycles,),
                                 design_=designs[1], **common)
            else:
                tr = api.transition(pb, start, end, 10 if args.cycles is None else args.cycles, designs=designs,
                                    **common)
        except api.DesignError as exc:
            raise CliError(f"transition: no end cycle: {exc}", EXIT_NO_CYCLE) from None
        except api.TransitionError as exc:
            raise CliError(str(exc), EXIT_NO_CYCLE) from None
        files = api.write_transition(tr, out, plots=not args.no_plots)
        show.close("done")
    _emit(args, api.transition_summary(tr) + f"\n  wrote {', '.join(str(f) for f in files)}",
          {**tr.model_dump(mode="json", exclude={"start", "end", "problem"}), "files": [str(f) for f in files]})
    return EXIT_OK if tr.passed else EXIT_UNVERIFIED


def _startup(args: argparse.Namespace, pb: Problem, result, out: Path) -> str:
    """``solve --startup``: the start-up from the problem's initial state into the design (``api.startup``), its
    files in ``out/startup/``; one line for the summary."""
    if not result.verification.passed:
        return "start-up: not planned (the design is not verified)"
    try:
        su = api.startup(pb, (result.theta_deg, result.origin), design_=result, monte_carlo=not args.nominal)
    except api.TransitionError as exc:
        return str(exc)
    api.write_transition(su, out / "startup", plots=not args.no_plots)
    mc = "" if su.monte_carlo is None else f", Monte-Carlo {100 * su.monte_carlo.share:.3g} % reach it"
    return (f"start-up: {su.cycles} cycles from the initial state ({su.solver['status']}; simulator "
            f"{'PASSED' if su.verification.passed else 'FAILED'}{mc}); wrote {out / 'startup'}")


def cmd_robustness(args: argparse.Namespace) -> int:
    path = Path(args.result)
    try:
        result = api.load_result(path)
    except ProblemError as exc:
        raise CliError(f"robustness: {exc}", EXIT_INPUT) from None
    for name in ("runs", "cycles"):
        v = getattr(args, name)
        if v is not None and v < (1 if name == "runs" else 2):
            raise ProblemError(f"command-line option: --{name} = {v}: must be at least {1 if name == 'runs' else 2}")
    unc = result.problem.uncertainty
    out = Path(args.out) if args.out else path.parent
    with _display(args) as show:
        if unc is not None:
            show.stage(f"Monte-Carlo of {path}: {args.runs or unc.monte_carlo.runs} runs x "
                       f"{args.cycles or unc.monte_carlo.cycles} cycles")
        rob, mc = api.robustness(result, args.runs, args.cycles, args.seed, models=args.model,
                                 progress=lambda i, n: show.counted(i, n, "run"))
        files = [api.save_robustness(rob, out / "robustness.json", path)]
        if not args.no_plots:
            show.stage(f"writing figures to {out}")
            files += api.plot_robustness(result, mc, out, svg=args.svg)
        show.close("done")
    _emit(args, report.robustness_summary(result, rob) + "\n" + "\n".join(f"  wrote {f}" for f in files),
          {"robustness": rob.model_dump(mode="json"), "files": [str(f) for f in files]})
    return EXIT_OK if rob.passed else EXIT_UNVERIFIED


def cmd_range(args: argparse.Namespace) -> int:
    pb = api.load_problem(args.problem)
    grid = api.theta_grid(args.theta)
    sweep = api.limit_sweep(args.limit)
    if args.workers is not None and args.scheduler is not None:
        raise ProblemError("--workers and --scheduler: give one (--scheduler uses the cluster's own workers)")
    args.workers = 1 if args.workers is None else args.workers
    if args.workers < 0:
        raise ProblemError(f"--workers = {args.workers}: must be >= 1 (or 0: in this process, no Dask)")
    out = Path(args.out) if args.out else Path("results") / pb.name / "range"
    loud = _interactive(args)
    where = (f"the Dask scheduler at {args.scheduler}" if args.scheduler else
             "this process" if args.workers == 0 else f"{args.workers} local worker process(es), one thread each")
    limits = (f"{sweep.key} = {', '.join(f'{v:g}' for v in sweep.values)} {sweep.unit}" if sweep else
              "the problem's own limits")
    n_grid = len(grid.values()) * (len(sweep.values) if sweep else 1)
    if loud:
        sys.stderr.write(f"  {n_grid} targets, continuation chains on {where} ...\n")
    count, chains = [0], [f"0/{api.range_chains(pb, grid, sweep)}"]

    def on_point(ev: dict) -> None:
        count[0] += 1
        lim = f" at {sweep.name} = {ev['value']:g}" if sweep else ""
        sys.stderr.write(f"\r  chains done {chains[0]}; designed {count[0]} points ({n_grid} grid targets + "
                         f"boundary bisection), last theta {ev['theta_deg']:+.2f} deg{lim}: {ev['status']}\033[K")
        sys.stderr.flush()

    def on_chain(done: int, total: int) -> None:
        chains[0] = f"{done}/{total}"

    try:
        rmap = api.range_map(pb, grid, sweep, workers=args.workers, scheduler=args.scheduler, out=out,
                         figures=not args.no_plots, on_point=on_point if loud else None,
                         on_chain=on_chain if loud else None, nominal=args.nominal)
    except api.TaskError as exc:
        raise CliError(f"range: {exc}", EXIT_INTERNAL) from None
    if loud:
        sys.stderr.write("\n")
    files = ["range.json", "range.csv"] + ([] if args.no_plots else ["range.png", "range_map.png"])
    n_cycles = sum(p.cycle is not None for p in rmap.points)
    head = (f"optcycle range: {pb.name} (model {pb.model}, "
            f"{'open loop' if pb.feedback is None else 'event feedback on ' + ', '.join(pb.feedback.parameters)}),"
            f" targets {grid.text()}, {limits}; chains from {rmap.seed_deg:g} deg on {where}")
    text = "\n".join([head, report.range_table(rmap), report.range_summary(rmap),
                      f"  wrote {', '.join(str(out / f) for f in files)} and {n_cycles} points' cycle.json under "
                      f"{out / 'points'} ({rmap.run.wall_s:.1f} s)"])
    data = rmap.to_dict()
    data["files"] = [str(out / f) for f in files]
    _emit(args, text, data)
    errors = [p for p in rmap.points if p.status == "error"]
    if errors:
        raise CliError(f"range: {len(errors)} point(s) met an internal error (first at theta = "
                       f"{errors[0].theta_deg:g} deg: {errors[0].reason}); the map is written", EXIT_INTERNAL)
    return EXIT_OK


def _bound_text(result) -> str:
    if result.feedback is not None:
        return ""
    name, value = (("|cos theta*|", result.bound["abs_cos_theta"]) if "abs_cos_theta" in result.bound
                   else ("sqrt|det A|", result.bound["sqrt_abs_det"]))
    return f", at the open-loop lower bound {name} = {value:.6g}" if abs(result.spectral_radius - value) < 1e-3 \
        else f"; open-loop lower bound {name} = {value:.6g}"


def cmd_plot(args: argparse.Namespace) -> int:
    only = _figures(args)
    path = Path(args.result)
    try:
        result = api.load_result(path)
    except ProblemError as exc:                 # a bad file: one line, exit 2, no figure
        raise CliError(f"plot: {exc}", EXIT_INPUT) from None
    out = Path(args.out) if args.out else path.parent
    figures = api.plot(result, out, figures=only, svg=args.svg)
    _emit(args, "\n".join(f"  wrote {f}" for f in figures), {"result": str(path), "files": [str(f) for f in figures]})
    return EXIT_OK


def cmd_export(args: argparse.Namespace) -> int:
    path = Path(args.result)
    try:
        result = api.load_result(path)
    except ProblemError as exc:                 # a bad file: one line, exit 2, nothing written
        raise CliError(f"export: {exc}", EXIT_INPUT) from None
    if not (math.isfinite(args.rate) and args.rate > 0):
        raise CliError(f"export: --rate = {args.rate:g}: must be a positive number of samples per second (Hz)",
                       EXIT_INPUT)
    if args.cycles < 1:
        raise CliError(f"export: --cycles = {args.cycles}: must be at least 1", EXIT_INPUT)
    out = Path(args.out) if args.out else path.with_name(f"setpoints.{args.format}")
    if out.is_dir():
        raise CliError(f"export: --out {out}: is a folder; give a file name", EXIT_INPUT)
    sp = api.export(result, args.rate, args.cycles)
    sp = dataclasses.replace(sp, info={**sp.info, "source": str(path)})
    try:
        sp.write(out, args.format)
    except OSError as exc:
        raise CliError(f"export: cannot write {out} ({exc.strerror or exc})", EXIT_INPUT) from None
    i = sp.info
    _emit(args, f"  wrote {out}: {sp.t.size} samples at {i['rate_hz']:g} Hz, {i['cycles']} cycle(s) of "
                f"{i['period_s']:.6g} s ({args.format}, world coordinates; columns "
                + ", ".join(f"{n} {u}" for n, u, _ in sp.COLUMNS) + ")",
          {"result": str(path), "file": str(out), "samples": int(sp.t.size), **i})
    return EXIT_OK


def cmd_gallery(args: argparse.Namespace) -> int:
    say = (lambda msg: None) if args.quiet or args.json else print
    try:
        results = api.build_gallery(args.out, args.names or None, ranges=not args.no_range, workers=args.workers,
                                    say=say)
    except api.DesignError as exc:
        raise CliError(f"gallery: {exc}", EXIT_NO_CYCLE) from None
    if args.json:
        print(json.dumps({"results": [r.name for r in results], "out": args.out}))
    return EXIT_OK if all(r.verification.passed for r in results) else EXIT_UNVERIFIED


def cmd_schema(args: argparse.Namespace) -> int:
    schema = api.json_schema("range" if getattr(args, "range", False) else "result", out=args.out or None)
    if not args.out:
        print(json.dumps(schema, indent=2))
    return EXIT_OK


def _figures(args: argparse.Namespace) -> list[str] | None:
    """The figures named by ``--figures NAME,...`` (None: all); an unknown name is bad input."""
    if args.figures is None:
        return None
    try:
        return list(api.check_figures(n.strip() for n in args.figures.split(",") if n.strip()))
    except ValueError as exc:
        raise CliError(f"{args.verb}: --figures: {exc}", EXIT_INPUT) from None


def _interactive(args: argparse.Namespace) -> bool:
    """Progress goes to a terminal only, never into --json or --quiet output."""
    return not (args.json or getattr(args, "quiet", False)) and sys.stderr.isatty()


@contextlib.contextmanager
def _display(args: argparse.Namespace) -> Iterator["Progress"]:
    """The progress of a long verb on stderr: a live line on a terminal, one line per stage otherwise, nothing
    with ``--quiet``; ended before any error or interrupt line is printed."""
    from .progress import Progress

    mode = "off" if getattr(args, "quiet", False) else "live" if sys.stderr.isatty() else "lines"
    show = Progress(sys.stderr, mode)
    ON_INTERRUPT.insert(0, show.close)
    try:
        yield show
    finally:
        show.close()
        ON_INTERRUPT.remove(show.close)


def _progress(args: argparse.Namespace, total: int, what: str = "simulating cycle"):
    if total < 10 or not _interactive(args):
        return None

    def show(k: int) -> None:
        sys.stderr.write(f"\r  {what} {k}/{total}")
        if k == total:
            sys.stderr.write("\n")
        sys.stderr.flush()
    return show


# --- parser ----------------------------------------------------------------------------------------

def build_parser() -> argparse.ArgumentParser:
    from . import cliparser
    return cliparser.build_parser(sys.modules[__name__])


def _negative_values(argv: Sequence[str]) -> list[str]:
    from .cliparser import negative_values
    return negative_values(argv)


def _fail(args: argparse.Namespace, message: str, code: int) -> int:
    """One line on stderr; with ``--json`` also a JSON object on stdout."""
    print(f"optcycle: {message}", file=sys.stderr)
    if getattr(args, "json", False):
        print(json.dumps({"error": message, "exit_code": code}))
    return code


def _dispatch(args: argparse.Namespace) -> int:
    try:
        return args.fn(args)
    except ProblemError as exc:
        return _fail(args, f"error: {exc}", EXIT_INPUT)
    except CliError as exc:
        return _fail(args, f"error: {exc}", exc.code)
    except KeyboardInterrupt:
        return _interrupted(args)
    except Exception as exc:  # one readable line, never a traceback unless asked
        if _INTERRUPTED.is_set():        # the interrupt's own shutdown (e.g. a cancelled Dask future) ended the
            return EXIT_INTERRUPTED      # verb: the main thread prints the one line
        if args.debug:
            raise
        return _fail(args, f"internal error: {type(exc).__name__}: {exc} (run with --debug for the traceback)",
                     EXIT_INTERNAL)


def _shutdown_executors() -> None:
    """Close the Dask clusters a verb opened (their worker processes and semaphores), if any was."""
    parallel = sys.modules.get(f"{__package__}.parallel")
    if parallel is not None:
        parallel.shutdown()


_INTERRUPTED = threading.Event()
"""Set once the user interrupted: what the verb's thread raises from then on is the interrupt's doing."""


def _interrupted(args: argparse.Namespace) -> int:
    _INTERRUPTED.set()
    logging.getLogger("distributed").setLevel(logging.CRITICAL)    # leaving: a Dask nanny cancelled in its close

    if _interactive(args):               # a progress line may be open (it ends in \r, not \n): leave it whole
        sys.stderr.write("\n")
    api.discard_partial_files()
    for hook in [_shutdown_executors] + list(ON_INTERRUPT):
        try:
            hook()
        except Exception:  # noqa: BLE001 - best effort while leaving
            pass
    return _fail(args, "interrupted", EXIT_INTERRUPTED)


def main(argv: Sequence[str] | None = None) -> int:
    """Run one verb. The verb runs in a worker thread while this thread waits, so that Ctrl-C is seen at
    once even inside a long CasADi or IPOPT call (which do not look at signals): the partial files are
    removed, one line is printed and the exit code is 130 (the console script then leaves at once)."""
    ap = build_parser()
    args = ap.parse_args(_negative_values(list(sys.argv[1:] if argv is None else argv)))
    box: dict[str, Any] = {}
    _INTERRUPTED.clear()

    def work() -> None:
        try:
            box["code"] = _dispatch(args)
        except BaseException as exc:  # noqa: BLE001 - handed to the main thread
            box["exc"] = exc

    worker = threading.Thread(target=work, name=f"optcycle {args.verb}", daemon=True)
    try:
        worker.start()
        while worker.is_alive():
            worker.join(0.05)
    except KeyboardInterrupt:
        return _interrupted(args)
    if "exc" in box:
        raise box["exc"]
    return box["code"]


def entry() -> None:  # pragma: no cover - the console script
    """``optcycle``: run, flush, and leave without tearing down CasADi's expression graphs one by
    one (that takes a few tenths of a second and serves nobody once the output is written)."""
    code = main()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


if __name__ == "__main__":  # pragma: no cover
    entry()
