"""Child process of bench_design.py: where the time of one cold `optcycle solve` goes.

Run as a fresh interpreter so that the imports and first calls are as cold as in the CLI. Does
what ``optcycle solve --no-plots --quiet`` does, step by step, timing each step (wall and CPU),
and prints one JSON line (prefixed ``BREAKDOWN``) with a wall-clock stamp taken just before the
interpreter exits, so the parent can time the exit (finalisation) too.

    python bench/_cold_breakdown.py OUT_DIR [PROBLEM] [CYCLES]
"""

import time

_W0, _C0 = time.perf_counter(), time.process_time()

import gc  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402

steps = []


def mark(name: str, w0: float, c0: float) -> tuple[float, float]:
    w, c = time.perf_counter(), time.process_time()
    steps.append({"step": name, "wall_s": w - w0, "cpu_s": c - c0})
    return w, c


def main() -> None:
    out = sys.argv[1]
    problem = sys.argv[2] if len(sys.argv) > 2 and sys.argv[2] else None
    cycles = int(sys.argv[3]) if len(sys.argv) > 3 else 30
    w, c = _W0, _C0
    import optcycle.cli  # noqa: F401  (what the `optcycle` entry point imports)
    w, c = mark("import optcycle.cli", w, c)
    from optcycle.optimize.solve import Designer      # imported by cmd_solve
    w, c = mark("import optcycle.optimize.solve", w, c)
    from pathlib import Path

    from optcycle import report
    from optcycle.problem import load_problem
    pb = load_problem(problem)
    w, c = mark("load problem (YAML + validation)", w, c)
    designer = Designer.build(pb)
    w, c = mark("Designer.build(problem): NLP + simulator", w, c)
    theta, X = pb.target.theta, pb.target.X
    start, _ = designer.guess(theta)
    w, c = mark("designer.guess(theta): open-loop fixed point + LQR start", w, c)
    t_solve = time.perf_counter()
    sol = designer.nlp.solve(start, (theta, X))
    wall = time.perf_counter() - t_solve
    w, c = mark("designer.nlp.solve(start, target): cold IPOPT", w, c)
    stats = designer.nlp.solver.stats()
    evals = {k[len("t_wall_nlp_"):]: [float(v), int(stats.get("n_call_nlp_" + k[len("t_wall_nlp_"):], 0))]
             for k, v in stats.items() if k.startswith("t_wall_nlp_") and v}
    result = designer.result(sol, start.how, wall, (theta, X), cycles=cycles)
    w, c = mark(f"designer.result(...): verification ({cycles} cycles) + result", w, c)
    result.save(Path(out) / "cycle.json")
    w, c = mark("result.save(cycle.json)", w, c)
    report.design_summary(result)
    result.to_dict()
    w, c = mark("summary text + to_dict (the CLI does both even with --quiet)", w, c)
    # cross-check, outside the steps: the solve path design() really runs (the CLI's), which may do more
    # than guess + one cold IPOPT (a homotopy, a polish with the warm-start instance, built on first use)
    t0 = time.perf_counter()
    sol2, how2 = designer.solve(theta, X)
    cross = {"wall_s": time.perf_counter() - t0, "how": how2, "iterations": sol2.iterations}
    info = {"cross_check": cross, "iterations": sol.iterations, "status": sol.status, "ipopt_wall_s": sol.wall_s,
            "evals": evals, "spectral_radius": result.spectral_radius, "verified": result.verification.passed,
            "n_vars": int(designer.nlp.lbx.size), "n_constraints": int(designer.nlp.lbg.size)}
    w, c = time.perf_counter(), time.process_time()      # the cross-check is not one of the steps
    del designer, sol, sol2, result, start
    gc.collect()
    w, c = mark("free the Designer (CasADi graphs; the CLI does it when cmd_solve returns)", w, c)
    info["steps"] = steps
    info["t_end_epoch"] = time.time()
    print("BREAKDOWN " + json.dumps(info), flush=True)


if __name__ == "__main__":
    main()
