"""The verbs that read a file and tell or draw what it holds, without designing: ``validate``, ``simulate``,
``analyze``, ``plot``, ``export``, ``schema``."""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np

from . import api, report
from .api import ProblemError, default_problem_path
from .clicommon import (EXIT_INPUT, EXIT_NO_CYCLE, EXIT_OK, CliError, emit, load, named_figures, progress_line, warn)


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
    emit(args, text, {"valid": True, "kind": "result", "warnings": found, "verified": v.passed,
                       "initial_reaches": None if ini is None else ini.reaches,
                       "goals_met": None if rob is None else rob.passed})
    return EXIT_OK


def cmd_validate(args: argparse.Namespace) -> int:
    data = api.result_data(args.problem)
    if data is not None:
        return _validate_result(args, data)
    pb = load(args)
    found = warn(args, pb)
    fb = "none (open loop)" if pb.feedback is None else ", ".join(pb.feedback.parameters)
    text = (f"{args.problem or default_problem_path()}: valid" + (f" ({len(found)} warning(s))" if found else "") +
            f"\n  name {pb.name}   model {pb.model}   plate family {pb.plate.family}   I = {pb.object.inertia:.4g} "
            f"kg m^2{' (default m r^2/2)' if pb.object.I is None else ''}   mu {pb.object.mu:g}\n"
            f"  target theta {pb.target.theta_deg:g} deg, X {pb.target.X:g} m   feedback: {fb}")
    emit(args, text, {"valid": True, "warnings": found, "problem": pb.model_dump(mode="json")})
    return EXIT_OK


def cmd_simulate(args: argparse.Namespace) -> int:
    pb = load(args)
    n = args.cycles or pb.simulation.cycles
    if n < 1:
        raise ProblemError(f"command-line option: --cycles = {n}: must be at least 1")
    plots = not args.no_plots
    run = api.simulate(pb, n, trace=plots, progress=progress_line(args, n))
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
    emit(args, text, data)
    return EXIT_OK


def cmd_analyze(args: argparse.Namespace) -> int:
    pb = load(args)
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
    emit(args, text, data)
    return EXIT_OK


def cmd_plot(args: argparse.Namespace) -> int:
    only = named_figures(args)
    path = Path(args.result)
    try:
        result = api.load_result(path)
    except ProblemError as exc:                 # a bad file: one line, exit 2, no figure
        raise CliError(f"plot: {exc}", EXIT_INPUT) from None
    out = Path(args.out) if args.out else path.parent
    figures = api.plot(result, out, figures=only, svg=args.svg)
    emit(args, "\n".join(f"  wrote {f}" for f in figures), {"result": str(path), "files": [str(f) for f in figures]})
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
    emit(args, f"  wrote {out}: {sp.t.size} samples at {i['rate_hz']:g} Hz, {i['cycles']} cycle(s) of "
                f"{i['period_s']:.6g} s ({args.format}, world coordinates; columns "
                + ", ".join(f"{n} {u}" for n, u, _ in sp.COLUMNS) + ")",
          {"result": str(path), "file": str(out), "samples": int(sp.t.size), **i})
    return EXIT_OK


def cmd_schema(args: argparse.Namespace) -> int:
    schema = api.json_schema("range" if getattr(args, "range", False) else "result", out=args.out or None)
    if not args.out:
        print(json.dumps(schema, indent=2))
    return EXIT_OK
