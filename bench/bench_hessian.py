#!/usr/bin/env python
"""Benchmark of the joint NLP's Hessian of the Lagrangian: CasADi's exact one (what optcycle uses: the baseline)
against two that leave the lifted sensitivities' third derivatives out (issue 16: is a cheaper Hessian a lever?).

    python bench/bench_hessian.py                          # the shipped default (paper.yaml at 5 deg), a few minutes
    python bench/bench_hessian.py --problem FILE --theta 10 --variants exact,partial

The lifted sensitivities' equations (the constraint families ``*sensitivities``) are a Runge-Kutta step's Jacobian
times its predecessor's sensitivity. Their second derivatives in the states, times and parameters are the steps'
third derivatives, most of the exact Hessian's instructions. The variants, each IPOPT's ``hess_lag``:

- ``exact``: CasADi's own (the baseline, and what the product uses);
- ``partial``: none of those families' second derivatives (as a Gauss-Newton step leaves a residual's curvature out);
- ``cross``: their second derivatives with a sensitivity in them kept (the step's second derivatives), only those
  in the other variables alone left out.

For each: the Hessian's instructions, the solver's build, then from the same start (the sequential design: the
robust plate NLP, then the gain NLP) the joint NLP's first round (its design cost) and the steady floor's three
weights of theta's error after it (each started from the last), their IPOPT status, iterations, seconds and cost.
IPOPT stops on the exact KKT conditions whichever matrix it steps with, so every variant that succeeds ends at the
same optimum. Numbers live here, not in the tests.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

import casadi as ca  # noqa: E402
import numpy as np  # noqa: E402

from _measure import git_state, load  # noqa: E402

from optcycle.optimize.joint import FLOOR_COST, FLOORS, JointNLP  # noqa: E402
from optcycle.optimize.solve import Designer  # noqa: E402
from optcycle.problem import load_problem  # noqa: E402

VARIANTS = ("exact", "partial", "cross")


def hessian(nlp: dict, families, sens: list[int], cross: bool) -> ca.Function:
    """``hess_lag`` without the sensitivity families' second derivatives (``cross``: but those with a sensitivity)."""
    x, p, f, g = nlp["x"], nlp["p"], nlp["f"], nlp["g"]
    lifted = [i for fam in families if fam.name.endswith("sensitivities") for i in range(fam.start, fam.stop)]
    kept = sorted(set(range(g.numel())) - set(lifted))
    lam_f, lam_g = ca.SX.sym("lam_f"), ca.SX.sym("lam_g", g.numel())
    H = ca.hessian(lam_f * f + ca.dot(lam_g[kept], g[kept]), x)[0]
    if cross:
        rest = sorted(set(range(x.numel())) - set(sens))
        grad = ca.gradient(ca.dot(lam_g[lifted], g[lifted]), x[sens])
        extra = ca.SX(x.numel(), x.numel())
        extra[sens, rest] = ca.jacobian(grad, x[rest])
        extra[rest, sens] = extra[sens, rest].T
        extra[sens, sens] = ca.jacobian(grad, x[sens])
        H = H + extra
    return ca.Function("nlp_hess_l", [x, p, lam_f, lam_g], [ca.triu(H)], ["x", "p", "lam_f", "lam_g"], ["hess"])


def sensitivity_entries(J: JointNLP) -> list[int]:
    """The entries of ``x`` that are lifted sensitivities (the transcriptions' blocks ``sens<k>``, any copy)."""
    V = J.vars
    return [i for name in V if name.rpartition(".")[2].removeprefix("sens").isdigit()
            for i in range(V.slice(name).start, V.slice(name).stop)]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--problem", default=str(REPO / "problems" / "paper.yaml"))
    ap.add_argument("--theta", type=float, default=None, help="target, deg (default: the problem's)")
    ap.add_argument("--variants", default=",".join(VARIANTS))
    args = ap.parse_args(argv)
    pb = load_problem(args.problem)
    if args.theta is not None:
        pb = pb.with_changes(target={**pb.target.model_dump(), "theta_deg": args.theta})
    theta = math.radians(pb.target.theta_deg)
    print(f"optcycle Hessian benchmark: {args.problem} at {pb.target.theta_deg:g} deg")
    print(f"tree {REPO} at {git_state()}; {load()}")
    t = time.perf_counter()
    d = Designer.build(pb)
    sol, how = d.solve(theta)
    sol, how, d = d._refine(sol, how, theta)
    sol, (K, Ki), how, _ = d._gains(sol, how, theta)
    nlp = d.nlp
    states = [np.asarray(sol.values["s" if j == 0 else f"sc{j}.s"], float) for j in range(len(nlp.scenarios))]
    qs = [np.array([nlp.copy_plate(sol, j)[k] for k in nlp.fb_params]) for j in range(len(nlp.scenarios))]
    J = JointNLP(d.problem, nlp.model)
    x0, rows, _, _ = J.start(sol.plate, states, qs, K, Ki)
    print(f"the start (sequential design, {time.perf_counter() - t:.1f} s): {J.lbx.size} variables, "
          f"{J.lbg.size} constraints\n")
    print(f"{'variant':8} {'hessian instr':>13} {'build s':>8}   {'round':16} {'status':28} {'its':>5} {'s':>6}  cost")
    for v in args.variants.split(","):
        t = time.perf_counter()
        opts = dict(J._opts)
        if v != "exact":
            opts["hess_lag"] = hessian(J._nlp, J.families, sensitivity_entries(J), v == "cross")
        J._solver = ca.nlpsol("optcycle_joint", "ipopt", J._nlp, opts)
        build = time.perf_counter() - t
        n_h = J._solver.get_function("nlp_hess_l").n_instructions()
        x, head = x0, f"{v:8} {n_h:13d} {build:8.1f}"
        for name, mix in [("design", None)] + [(f"floor theta w {w:g}", (w, *FLOORS["theta_err_deg"], 0.0))
                                               for w in FLOOR_COST]:
            t = time.perf_counter()
            js = J.solve(x, theta, rows) if mix is None else J.solve(x, theta, rows, mix=mix)
            cost = float(J.outputs.call({"x": js.x, "par": J._par_last})["J"])
            print(f"{head}   {name:16} {js.status:28} {js.iterations:5d} {time.perf_counter() - t:6.1f}  {cost:.10g}",
                  flush=True)
            head, x = " " * len(head), js.x
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
