#!/usr/bin/env python
"""Benchmark of optcycle's cycle design (issues 7 and 9), not a test. In one run, on the same machine:

1. the nominal design of the shipped default as a whole process, ``optcycle solve --nominal --no-plots``
   (start-up, imports, the NLP's build, the solve, the verification), N times: median wall time;
2. the shipped default as a user runs it, ``optcycle solve --no-plots``: the robust design and its
   Monte-Carlo, once or more; its ratio to (1) is the robust design's cost (issue 7: at most 10x);
3. warm-started nominal designs inside one process, as in a sweep over targets (5.5 ... 10 deg, each from
   the previous solution and its multipliers): IPOPT alone, and with the verification.

Goals are printed beside the figures, met or not. The numbers live here, not in the tests.

    python bench/bench_design.py               # 3 nominal processes, 1 robust, the sweep (about 3 minutes)
    python bench/bench_design.py --runs 5 --robust-runs 2 --json /tmp/bench_design.json
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from _measure import Others, git_state, header, install_state, load  # noqa: E402

GOAL_NOMINAL_S = 0.6        # issue 9: whole `solve --nominal --no-plots` process
GOAL_ROBUST_S = 3.0         # issue 9: the shipped default as a user runs it, no figures
GOAL_WARM_S = 0.020         # issue 9: one warm-started solve in a sweep
GOAL_ROBUST_RATIO = 10.0    # issue 7: robust design at most 10x the nominal one
SWEEP_DEG = tuple(5.5 + 0.5 * i for i in range(10))


def processes(n: int, extra: list[str], problem: str | None) -> list[dict]:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(REPO)] + [p for p in [os.environ.get("PYTHONPATH")] if p])}
    out = []
    for _ in range(n):
        with tempfile.TemporaryDirectory() as tmp, Others() as others:
            cmd = [sys.executable, "-m", "optcycle", "solve"] + ([problem] if problem else []) + extra + \
                  ["--no-plots", "--quiet", "--out", tmp]
            t0 = time.perf_counter()
            proc = subprocess.run(cmd, env=env, capture_output=True, text=True)
            wall = time.perf_counter() - t0
            data = json.loads((Path(tmp) / "cycle.json").read_text()) if (Path(tmp) / "cycle.json").is_file() else {}
        rob = data.get("robustness") or {}
        out.append({"wall_s": wall, "exit": proc.returncode, "verified": data.get("verification", {}).get("passed"),
                    "spectral_radius": data.get("spectral_radius"), "goals_met": rob.get("passed"),
                    "others": others.line()})
        print(f"  {' '.join(['optcycle solve'] + extra)}: {wall:7.2f} s, exit {proc.returncode}, verified "
              f"{out[-1]['verified']}, radius {out[-1]['spectral_radius']}"
              + (f", Monte-Carlo goals met {rob.get('passed')}" if rob else "") + f"  ({others.line()})", flush=True)
    return out


def sweep(problem: str | None) -> dict:
    import optcycle
    from optcycle.optimize.solve import Designer

    pb = optcycle.load_problem(problem)
    d = Designer.build(pb, nominal=True)
    _, sol = d.design_with_solution(pb.target.theta_deg)
    d.nlp.solve(sol.x, math.radians(pb.target.theta_deg), lam=(sol.lam_x, sol.lam_g))   # the warm solver's build
    solves, designs, prev = [], [], sol
    for deg in SWEEP_DEG:
        t0 = time.perf_counter()
        s = d.nlp.solve(prev.x, math.radians(deg), lam=(prev.lam_x, prev.lam_g))
        solves.append({"theta_deg": deg, "s": time.perf_counter() - t0, "success": s.success,
                       "iterations": s.iterations})
        prev = s if s.success else prev
    prev = sol
    for deg in SWEEP_DEG:
        t0 = time.perf_counter()
        r, prev = d.design_with_solution(deg, prev)
        designs.append({"theta_deg": deg, "s": time.perf_counter() - t0, "verified": r.verification.passed})
    for a, b in zip(solves, designs):
        print(f"  {a['theta_deg']:5.1f} deg: IPOPT {1e3 * a['s']:7.1f} ms ({a['iterations']} iterations, "
              f"{'solved' if a['success'] else 'FAILED'}); with the verification {1e3 * b['s']:7.1f} ms "
              f"({'verified' if b['verified'] else 'NOT verified'})", flush=True)
    return {"solves": solves, "designs": designs,
            "median_solve_s": statistics.median(x["s"] for x in solves),
            "median_design_s": statistics.median(x["s"] for x in designs),
            "all_ok": all(x["success"] for x in solves) and all(x["verified"] for x in designs)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--problem", default=None, help="problem file (default: the shipped paper problem)")
    ap.add_argument("--runs", type=int, default=3, help="nominal processes (default 3)")
    ap.add_argument("--robust-runs", type=int, default=1, help="robust processes (default 1)")
    ap.add_argument("--json", default=None, metavar="PATH", help="write every figure as JSON")
    args = ap.parse_args()
    print(f"optcycle design benchmark, {time.strftime('%Y-%m-%d %H:%M')}, git {git_state()}, {load()}")
    print(f"optcycle from {install_state()}")
    header(f"1. nominal design, whole process, {args.runs} runs")
    nominal = processes(args.runs, ["--nominal"], args.problem)
    header(f"2. the shipped default as a user runs it (robust design + Monte-Carlo), {args.robust_runs} run(s)")
    robust = processes(args.robust_runs, [], args.problem)
    header("3. warm-started nominal designs in one process (a sweep over targets)")
    warm = sweep(args.problem)
    n_med = statistics.median(r["wall_s"] for r in nominal)
    r_med = statistics.median(r["wall_s"] for r in robust)
    rows = [("nominal `solve --nominal --no-plots` process", f"<= {GOAL_NOMINAL_S:g} s", f"{n_med:.2f} s",
             n_med <= GOAL_NOMINAL_S and all(r["exit"] == 0 for r in nominal)),
            ("robust `solve --no-plots` process (with its Monte-Carlo)", f"<= {GOAL_ROBUST_S:g} s", f"{r_med:.1f} s",
             r_med <= GOAL_ROBUST_S),
            ("robust / nominal design time", f"<= {GOAL_ROBUST_RATIO:g}x", f"{r_med / n_med:.1f}x",
             r_med / n_med <= GOAL_ROBUST_RATIO),
            ("warm-started IPOPT solve in a sweep", f"<= {1e3 * GOAL_WARM_S:g} ms",
             f"{1e3 * warm['median_solve_s']:.1f} ms", warm["median_solve_s"] <= GOAL_WARM_S and warm["all_ok"]),
            ("  the same with the verification", "-", f"{1e3 * warm['median_design_s']:.0f} ms", None)]
    header("4. goals")
    for what, goal, got, ok in rows:
        print(f"  {what:58s} {goal:>9s}  {got:>9s}  {'' if ok is None else 'met' if ok else 'NOT met'}")
    if args.json:
        Path(args.json).write_text(json.dumps({"nominal": nominal, "robust": robust, "warm": warm}, indent=1))


if __name__ == "__main__":
    main()
