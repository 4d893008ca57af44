"""The ``optcycle`` command line's parser: every verb, its options and their help (``cli.py`` runs them)."""

from __future__ import annotations

import argparse
from typing import Sequence


def build_parser(c) -> argparse.ArgumentParser:
    """The parser of every verb; ``c`` holds the ``cmd_*`` functions (``optcycle.cli.VERBS``)."""
    ap = argparse.ArgumentParser(
        prog="optcycle",
        description="Design stable periodic motions of an active plate that rolls, tosses and catches a passive "
                    "disk (CasADi + IPOPT), verified by event-located simulation. Without a problem file every verb "
                    "uses the shipped paper problem.",
        epilog="exit codes: 0 success; 2 bad input; 3 solved but verification failed; 4 no stable cycle found or "
               "the solver failed; 1 internal error")
    ap.add_argument("--debug", action="store_true", help="show tracebacks of internal errors")
    sub = ap.add_subparsers(dest="verb", required=True, metavar="VERB")
    from .plots import NAMES                    # names only: the plots package imports matplotlib when drawing
    figures_help = "write only these figures (comma-separated): " + ", ".join(NAMES)

    def verb(name: str, fn, helptext: str) -> argparse.ArgumentParser:
        p = sub.add_parser(name, help=helptext, description=helptext)
        p.add_argument("problem", nargs="?", default=None, help="problem file (default: the shipped paper problem)")
        p.add_argument("--json", action="store_true", help="machine-readable output on stdout")
        p.add_argument("--quiet", action="store_true", help="print nothing but errors")
        p.set_defaults(fn=fn)
        return p

    _inspect_verbs(verb, c)
    _design_verbs(sub, verb, c, figures_help)
    _result_verbs(sub, c, figures_help)
    return ap


def _inspect_verbs(verb, c) -> None:
    """validate, simulate, analyze: a problem looked at without designing it."""
    verb("validate", c.cmd_validate, "check a problem file and show what it asks for (or a result file, cycle.json: "
                                     "its schema, and the failures and warnings it records)")
    s = verb("simulate", c.cmd_simulate, "simulate cycles from the problem's initial state (open loop)")
    s.add_argument("--cycles", type=int, default=None, help="number of cycles (default: the problem's)")
    s.add_argument("--model", choices=["paper", "rigid"], default=None)
    s.add_argument("--out", default=None, metavar="DIR", help="figure folder (default results/<problem name>/simulate)")
    s.add_argument("--no-plots", action="store_true", help="write no figures")
    s.add_argument("--svg", action="store_true", help="also write SVG figures")
    a = verb("analyze", c.cmd_analyze, "fixed point, both Jacobians and multipliers of the problem's plate parameters")
    a.add_argument("--model", choices=["paper", "rigid"], default=None)


def _executor_options(p: argparse.ArgumentParser, what: str, default: int) -> None:
    """``--workers`` and ``--scheduler``: where ``what`` runs (``optcycle.parallel``)."""
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help=f"run {what} on N local Dask worker processes, one thread each (default {default}; 0: in "
                        "this process, no Dask)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help=f"run {what} on the existing Dask scheduler at ADDRESS (e.g. tcp://host:8786) instead")


def _design_verbs(sub, verb, c, figures_help: str) -> None:
    """solve, range, transition, gallery: designs (the range of targets, a move between two of them, every shipped problem)."""
    d = verb("solve", c.cmd_solve, "design a stable cycle, verify it by simulation, write cycle.json and figures")
    d.add_argument("--theta", type=float, default=None, metavar="DEG", help="target inclination, deg")
    d.add_argument("--x", type=float, default=None, metavar="M", help="target position, m")
    d.add_argument("--model", choices=["paper", "rigid"], default=None)
    d.add_argument("--open-loop", action="store_true", help="no event feedback: design the (theta, dtheta) modes")
    d.add_argument("--nominal", action="store_true", help="design for the nominal model only and skip the "
                   "Monte-Carlo (a problem with an uncertainty set is otherwise designed robustly)")
    d.add_argument("--out", default=None, metavar="DIR", help="output folder (default results/<problem name>)")
    d.add_argument("--no-plots", action="store_true", help="write cycle.json only")
    d.add_argument("--svg", action="store_true", help="also write SVG figures")
    d.add_argument("--figures", default=None, metavar="NAME,...", help=figures_help)
    _executor_options(d, "the Monte-Carlo's runs", 0)
    d.add_argument("--startup", action="store_true", help="also plan the start-up from the problem's initial: state "
                   "into the design (5, 10, 20, 30 cycles tried; `optcycle transition --from rest`), into OUT/startup/")
    r = verb("range", c.cmd_range, "map the controllable range: design and verify a cycle at every target inclination "
             "(and every value of one hardware limit) by continuation, boundaries by bisection, every failure with "
             "its reason; on Dask")
    r.add_argument("--theta", required=True, metavar="START:STOP:STEP",
                   help="target inclinations, deg, stop included (e.g. -60:60:1)")
    r.add_argument("--limit", default=None, metavar="NAME=V1,V2,...",
                   help="sweep one limit of the problem's `limits`: accel (m/s^2), speed (m/s), stroke (m) or "
                        "apex (m), e.g. accel=100,200,400")
    _executor_options(r, "the map's chains", 1)
    r.add_argument("--out", default=None, metavar="DIR", help="output folder (default results/<problem name>/range)")
    r.add_argument("--no-plots", action="store_true", help="write no figures")
    r.add_argument("--nominal", action="store_true", help="nominal designs (no scenario copies, no Monte-Carlo) "
                   "for a problem with an uncertainty set, whose points are otherwise robust designs")
    tr = verb("transition", c.cmd_transition, "plan the move from the designed cycle at one target to the one at "
              "another within N cycles (a multi-cycle NLP), verify it by simulation and run its Monte-Carlo; "
              "transition.json, setpoints.csv and transition.png")
    tr.add_argument("--from", dest="start", required=True, metavar="THETA[,X]|rest",
                    help="start target: deg[, m]; 'rest': a start-up from the problem's initial: state")
    tr.add_argument("--to", dest="end", required=True, metavar="THETA[,X]", help="end target: deg[, m]")
    tr.add_argument("--cycles", type=int, default=None, metavar="N",
                    help="planned cycles (default 10; a start-up tries 5, 10, 20, 30 and keeps the fewest that solve)")
    tr.add_argument("--from-result", default=None, metavar="FILE", help="use this cycle.json as the start design")
    tr.add_argument("--to-result", default=None, metavar="FILE", help="use this cycle.json as the end design")
    tr.add_argument("--nominal", action="store_true", help="nominal end designs and no Monte-Carlo")
    tr.add_argument("--runs", type=int, default=None, help="Monte-Carlo runs (default: the problem's)")
    tr.add_argument("--out", default=None, metavar="DIR", help="output folder (default results/<name>/transition)")
    tr.add_argument("--no-plots", action="store_true", help="write no figure")
    g = sub.add_parser("gallery", help="design, verify and plot every shipped problem into results/ "
                       "(and write results/README.md)")
    g.add_argument("names", nargs="*", metavar="NAME", help="only these shipped problems (the others' committed "
                   "results stay and are listed)")
    g.add_argument("--out", default="results", metavar="DIR", help="gallery folder (default results)")
    g.add_argument("--no-range", action="store_true", help="keep the committed controllable-range maps "
                   "(results/paper/range/, about 10 minutes on 2 cores)")
    g.add_argument("--workers", type=int, default=2, metavar="N",
                   help="local Dask worker processes for the range maps (default 2)")
    g.add_argument("--json", action="store_true")
    g.add_argument("--quiet", action="store_true")
    g.set_defaults(fn=c.cmd_gallery)


def _result_verbs(sub, c, figures_help: str) -> None:
    """plot, robustness, export, schema: what a result file gives."""
    pl = sub.add_parser("plot", help="regenerate every figure of a result file (cycle.json)",
                        description="regenerate every figure of a result file (cycle.json)")
    pl.add_argument("result", help="a result file written by solve (cycle.json)")
    pl.add_argument("--out", default=None, metavar="DIR", help="figure folder (default: the result file's folder)")
    pl.add_argument("--svg", action="store_true", help="also write SVG figures")
    pl.add_argument("--figures", default=None, metavar="NAME,...", help=figures_help)
    pl.add_argument("--json", action="store_true", help="machine-readable output on stdout")
    pl.add_argument("--quiet", action="store_true", help="print nothing but errors")
    pl.set_defaults(fn=c.cmd_plot)
    rb = sub.add_parser("robustness", help="Monte-Carlo of a result against its problem's uncertainty set",
                        description="Monte-Carlo of a result (cycle.json) against the uncertainty set of its problem: "
                                    "drawn parameters, sensing noise, timing jitter; survival, slipping cycles, errors, "
                                    "the stage's excursion; robustness.json, robustness.png and basin.png")
    rb.add_argument("result", help="a result file (cycle.json)")
    rb.add_argument("--runs", type=int, default=None, help="runs (default: the problem's uncertainty.monte_carlo)")
    rb.add_argument("--cycles", type=int, default=None, help="cycles per run (default: the problem's)")
    rb.add_argument("--seed", type=int, default=None, help="random seed (default: the problem's)")
    rb.add_argument("--model", action="append", choices=["paper", "rigid"], default=None,
                    help="the machine's model (repeatable; default: the set's models), e.g. a paper design on rigid")
    rb.add_argument("--out", default=None, metavar="DIR", help="output folder (default: the result file's folder)")
    _executor_options(rb, "the Monte-Carlo's runs", 0)
    rb.add_argument("--no-plots", action="store_true", help="write robustness.json only")
    rb.add_argument("--svg", action="store_true", help="also write SVG figures")
    rb.add_argument("--json", action="store_true", help="machine-readable output on stdout")
    rb.add_argument("--quiet", action="store_true", help="print nothing but errors")
    rb.set_defaults(fn=c.cmd_robustness)
    ex = sub.add_parser("export", help="write a result's plate setpoints for a motion controller (CSV or JSON)",
                        description="write the plate's setpoints of a result's designed cycle (the fixed point, p* "
                                    "every cycle, the return included: the stage ends where it started) at the "
                                    "controller's rate, in world coordinates: t s, Xs Ys m, velocity m/s, "
                                    "acceleration m/s^2, jerk m/s^3 (docs/stage.md)")
    ex.add_argument("result", help="a result file (cycle.json)")
    ex.add_argument("--rate", type=float, default=1000.0, metavar="HZ", help="samples per second (default 1000)")
    ex.add_argument("--cycles", type=int, default=1, metavar="N", help="cycles of the designed cycle (default 1)")
    ex.add_argument("--format", choices=["csv", "json"], default="csv", help="file format (default csv)")
    ex.add_argument("--out", default=None, metavar="FILE",
                    help="output file (default setpoints.csv or .json beside the result file)")
    ex.add_argument("--json", action="store_true", help="machine-readable output on stdout")
    ex.add_argument("--quiet", action="store_true", help="print nothing but errors")
    ex.set_defaults(fn=c.cmd_export)
    sc = sub.add_parser("schema", help="print the JSON Schema of cycle.json (docs/cycle.schema.json)",
                        description="print the JSON Schema of cycle.json, generated from the result model")
    sc.add_argument("--out", default=None, metavar="FILE", help="write it to FILE instead")
    sc.add_argument("--range", action="store_true", help="the schema of range.json (docs/range.schema.json) instead")
    sc.set_defaults(fn=c.cmd_schema, json=True)


VALUED = ("--theta", "--x", "--from", "--to")
"""Options whose value may start with a minus sign."""


def negative_values(argv: Sequence[str]) -> list[str]:
    """``--theta -60:60:1`` as ``--theta=-60:60:1``: argparse would take a value starting with '-' (that is not
    a plain number) for an option."""
    out, i = [], 0
    while i < len(argv):
        if argv[i] in VALUED and i + 1 < len(argv) and argv[i + 1][:1] == "-" and \
                argv[i + 1][1:2].isdigit() or (argv[i] in VALUED and i + 1 < len(argv)
                                               and argv[i + 1][:2] == "-."):
            out.append(f"{argv[i]}={argv[i + 1]}")
            i += 2
        else:
            out.append(argv[i])
            i += 1
    return out
