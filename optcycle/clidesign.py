"""The verbs that design: ``solve``, ``transition``, ``robustness``, ``range``, ``gallery``."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from . import api, report
from .api import Problem, ProblemError
from .clicommon import (EXIT_INPUT, EXIT_INTERNAL, EXIT_NO_CYCLE, EXIT_OK, EXIT_UNVERIFIED, CliError, display, emit,
                        executor, interactive, load, named_figures, warn)


def cmd_solve(args: argparse.Namespace) -> int:
    import time

    from .progress import listening

    only = named_figures(args)                       # a bad name is bad input before any design
    workers, scheduler = executor(args, 0)
    pb = load(args)
    warn(args, pb)
    out = Path(args.out) if args.out else Path("results") / pb.name
    robust = pb.uncertainty is not None and not args.nominal
    cycles = pb.simulation.cycles
    mc: list[dict[str, Any]] = []               # the Monte-Carlo the design ran: its figures are drawn from it
    t0 = time.perf_counter()
    with display(args) as show, listening(show.iteration):
        show.stage(f"designing {pb.name} at theta {pb.target.theta_deg:g} deg ("
                   f"{'robust: the uncertainty set, then its Monte-Carlo' if robust else 'nominal'})")
        try:
            result = api.design(pb, say=show.say, nominal=args.nominal,
                                progress=lambda k: show.counted(k, cycles, "perturbed start, cycle"),
                                mc_progress=lambda i, n: show.counted(i, n, "run"), on_monte_carlo=mc.append,
                                workers=workers, scheduler=scheduler)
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
    emit(args, report.design_summary(result, wall) + f"\n  wrote {path}" +
          (f" and {len(figures)} figures in {out}" if figures else "") + (f"\n  {startup}" if startup else ""), data)
    if result.spectral_radius >= 1:
        modes = api.unreachable_modes(result)
        why = "" if not modes else f"; {modes[0]}" + (f" (and {len(modes) - 1} more)" if len(modes) > 1 else "")
        raise CliError(f"solve: no stable cycle found: the best cycle has spectral radius {result.spectral_radius:.6g}"
                       f"{_bound_text(result)}{why} (written to {path} for inspection)", EXIT_NO_CYCLE)
    return EXIT_OK if result.passed else EXIT_UNVERIFIED


def cmd_transition(args: argparse.Namespace) -> int:
    pb = api.load_problem(args.problem)
    rest = args.start.strip().lower() == "rest"
    start, end = None if rest else api.parse_target(args.start, "--from"), api.parse_target(args.end, "--to")
    designs = tuple(None if f is None else api.load_result(f) for f in (args.from_result, args.to_result))
    out = Path(args.out) if args.out else Path("results") / pb.name / ("startup" if rest else "transition")
    common = {"nominal": args.nominal, "monte_carlo": not args.nominal, "runs": args.runs}
    with display(args) as show:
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
    emit(args, api.transition_summary(tr) + f"\n  wrote {', '.join(str(f) for f in files)}",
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
    workers, scheduler = executor(args, 0)
    unc = result.problem.uncertainty
    out = Path(args.out) if args.out else path.parent
    with display(args) as show:
        if unc is not None:
            show.stage(f"Monte-Carlo of {path}: {args.runs or unc.monte_carlo.runs} runs x "
                       f"{args.cycles or unc.monte_carlo.cycles} cycles")
        rob, mc = api.robustness(result, args.runs, args.cycles, args.seed, models=args.model,
                                 progress=lambda i, n: show.counted(i, n, "run"), workers=workers,
                                 scheduler=scheduler)
        files = [api.save_robustness(rob, out / "robustness.json", path)]
        if not args.no_plots:
            show.stage(f"writing figures to {out}")
            files += api.plot_robustness(result, mc, out, svg=args.svg)
        show.close("done")
    emit(args, report.robustness_summary(result, rob) + "\n" + "\n".join(f"  wrote {f}" for f in files),
          {"robustness": rob.model_dump(mode="json"), "files": [str(f) for f in files]})
    return EXIT_OK if rob.passed else EXIT_UNVERIFIED


def cmd_range(args: argparse.Namespace) -> int:
    pb = api.load_problem(args.problem)
    grid = api.theta_grid(args.theta)
    sweep = api.limit_sweep(args.limit)
    args.workers, args.scheduler = executor(args, 1)
    out = Path(args.out) if args.out else Path("results") / pb.name / "range"
    loud = interactive(args)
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
    emit(args, text, data)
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
