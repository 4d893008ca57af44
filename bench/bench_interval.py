#!/usr/bin/env python
"""Benchmark of one shooting interval as its own function: its size, CasADi's VM against gcc-compiled code, and
the compile time (issue 16, item 1: compile small functions, not the inlined NLP).

    python bench/bench_interval.py                     # the paper problem's hop, 4 and 8 RK8 steps
    python bench/bench_interval.py --opt O1 --steps 4  # the second-order function at -O1 too (minutes of gcc)

For one interval of the transcription's fixed-step RK8 (``transcription._rk`` on the model's hop vector field,
the physics baked in as the NLP bakes it today) it builds, as functions of ``x = (q, t0, h, p)``:

- ``F``: the interval's end state;
- ``J``: the end state and its Jacobian (what the NLP's constraints and the monodromy use);
- ``H``: the Hessian of ``lam . F`` (the end state's second derivatives);
- ``H2``: the Hessian of ``lam . F + sum(mu * dF/dx)``: with the Jacobian's own derivatives, what the exact
  Hessian of an NLP that carries the monodromy needs (third derivatives of the vector field).

It prints their instruction counts, and for ``J`` (gcc -O1) and ``H2`` (gcc ``--opt``, default -O0) the time per
call in CasADi's VM and compiled, and the compile time. Numbers live here, not in the tests.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

import casadi as ca  # noqa: E402
import numpy as np  # noqa: E402

from _measure import git_state, load  # noqa: E402

from optcycle.cycle import Cycle  # noqa: E402
from optcycle.plates import LIFTOFF_SEGMENT  # noqa: E402
from optcycle.problem import load_problem  # noqa: E402
from optcycle.transcription import _rk  # noqa: E402


def per_call(fn, args, n: int = 2000) -> float:
    fn(*args)
    t = time.perf_counter()
    for _ in range(n):
        fn(*args)
    return 1e6 * (time.perf_counter() - t) / n


def compiled(fn: ca.Function, opt: str, where: str) -> tuple[ca.Function, float, int]:
    src = os.path.join(where, f"{fn.name()}.c")
    cg = ca.CodeGenerator(f"{fn.name()}.c")
    cg.add(fn)
    cg.generate(where + os.sep)
    lib = src[:-2] + f"_{opt}.so"
    t = time.perf_counter()
    subprocess.run(["gcc", f"-{opt}", "-fPIC", "-shared", src, "-o", lib], check=True)
    return ca.external(fn.name(), lib), time.perf_counter() - t, os.path.getsize(src)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--problem", default=str(REPO / "problems" / "paper.yaml"))
    ap.add_argument("--steps", default="4,8", help="RK8 steps per interval (comma-separated)")
    ap.add_argument("--opt", default="O0", help="gcc optimisation of the second-order function (O0, O1, ...)")
    args = ap.parse_args(argv)
    cyc = Cycle(load_problem(args.problem))
    segment = LIFTOFF_SEGMENT
    ode = cyc.ode[segment]
    print(f"optcycle interval benchmark: {args.problem}, model {cyc.model}, the {segment}'s vector field")
    print(f"tree {REPO} at {git_state()}; {load()}")
    q0, t0, h, p = ca.SX.sym("q", ode.nnz_in(0)), ca.SX.sym("t0"), ca.SX.sym("h"), ca.SX.sym("p", ode.nnz_in(2))
    x = ca.vertcat(q0, t0, h, p)
    rng = np.random.default_rng(0)
    for steps in (int(s) for s in args.steps.split(",")):
        qe, _ = _rk(ode, q0, t0, h, steps, p)
        jac = ca.jacobian(qe, x)
        lam, mu = ca.SX.sym("lam", qe.numel()), ca.SX.sym("mu", *jac.shape)
        fns = {"F": ca.Function("F", [x], [qe]), "J": ca.Function("J", [x], [qe, jac]),
               "H": ca.Function("H", [x, lam], [ca.hessian(ca.dot(lam, qe), x)[0]]),
               "H2": ca.Function("H2", [x, lam, mu], [ca.hessian(ca.dot(lam, qe) + ca.sum1(ca.sum2(mu * jac)), x)[0]])}
        print(f"\n{steps} steps per interval: " + ", ".join(f"{k} {f.n_instructions()}" for k, f in fns.items())
              + " instructions")
        with tempfile.TemporaryDirectory() as where:
            for name, opt in (("J", "O1"), ("H2", args.opt)):
                fn = fns[name]
                inputs = [rng.random(fn.size_in(i)) for i in range(fn.n_in())]
                lib, tc, size = compiled(fn, opt, where)
                vm, cc = per_call(fn, inputs), per_call(lib, inputs)
                same = max(float(np.max(np.abs(np.asarray(a) - np.asarray(b)))) for a, b in
                           zip(fn.call(inputs), lib.call(inputs)))
                print(f"  {name:2s}: VM {vm:8.1f} us a call, compiled (gcc -{opt}) {cc:8.1f} us ({vm / cc:.1f}x), "
                      f"gcc {tc:6.1f} s for {size / 1e3:.0f} kB of C; largest difference {same:.1e}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
