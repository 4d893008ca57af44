"""Benchmark of the controllable-range map (issue 8), not a test. In one run, on the same machine:

1. the 121-point single-limit map (``--theta -60:60:1``, the problem's own limits) on 1 and on 2 local Dask
   worker processes (whole ``optcycle.range_map`` calls: cluster start, worker imports, the Designer's build,
   the chains, the results shipped back; no figures);
2. the same targets solved the old way, one ``optcycle solve --no-plots`` process each: a sample of the
   targets (spread evenly over the grid) is timed as whole processes and the mean is extrapolated to all
   121 targets (said so in the output);
3. where a map point's time goes (one warm point: IPOPT vs the verification's simulations).

Goals (issue 8): the map on 2 workers at least 10x faster than the processes; 2 workers at least 1.7x faster
than 1. The numbers are reported as measured, goals met or not. Both sides design nominal cycles
(``range --nominal``, ``solve --nominal``): the shipped problem declares an uncertainty set, and a robust point
with its Monte-Carlo measures the robust pipeline, not the map.

    python bench/bench_range.py                 # full run, about 15 minutes on 2 idle cores
    python bench/bench_range.py --quick         # -10:10:1 and 3 processes: a smoke run of a few minutes
    python bench/bench_range.py --sample 12 --json /tmp/bench_range.json
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from _measure import Others, git_state, header, install_state, load  # noqa: E402


def time_map(problem: str | None, theta: str, workers: int) -> dict:
    import optcycle

    with tempfile.TemporaryDirectory() as tmp, Others() as others:
        t0 = time.perf_counter()
        rmap = optcycle.range_map(problem, theta, None, workers=workers, out=tmp, figures=False, nominal=True)
        wall = time.perf_counter() - t0
    grid = [p for p in rmap.points if p.kind == "grid"]
    return {"workers": workers, "wall_s": wall, "points": len(rmap.points), "grid_points": len(grid),
            "verified": sum(p.verified for p in rmap.points), "chains": rmap.run.chains,
            "chain_wall_s": rmap.run.chain_wall_s, "chain_cpu_s": rmap.run.chain_cpu_s,
            "others_cores": others.cores, "others": others.line(),
            "statuses": {s: sum(p.status == s for p in rmap.points) for s in {p.status for p in rmap.points}}}


def time_processes(problem: str | None, targets: list[float]) -> list[dict]:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(REPO)] + [p for p in [os.environ.get("PYTHONPATH")] if p])}
    out = []
    for th in targets:
        with tempfile.TemporaryDirectory() as tmp, Others() as others:
            cmd = [sys.executable, "-m", "optcycle", "solve"] + ([problem] if problem else []) + \
                  ["--theta", f"{th:g}", "--nominal", "--no-plots", "--quiet", "--out", tmp]
            t0 = time.perf_counter()
            proc = subprocess.run(cmd, env=env, capture_output=True, text=True)
            wall = time.perf_counter() - t0
            passed = None
            if (Path(tmp) / "cycle.json").is_file():
                passed = json.loads((Path(tmp) / "cycle.json").read_text())["verification"]["passed"]
        out.append({"theta_deg": th, "wall_s": wall, "exit": proc.returncode, "verified": passed,
                    "others_cores": others.cores})
        print(f"  optcycle solve --theta {th:+g}: {wall:6.2f} s, exit {proc.returncode}, verified {passed}",
              flush=True)
    return out


def point_breakdown(problem: str | None) -> dict:
    """One warm-started map point, timed in parts: IPOPT, then the verification (result())."""
    import optcycle
    from optcycle.optimize.solve import Designer

    pb = optcycle.load_problem(problem)
    t0 = time.perf_counter()
    d = Designer.build(pb, nominal=True)
    build = time.perf_counter() - t0
    _, sol = d.design_with_solution(pb.target.theta_deg)
    theta = pb.target.theta_deg + 1.0
    t0 = time.perf_counter()
    d.nlp.solve(sol.x, math.radians(theta - 0.5), lam=(sol.lam_x, sol.lam_g))   # builds the warm solver
    warm_build = time.perf_counter() - t0
    t0 = time.perf_counter()
    warm = d.nlp.solve(sol.x, math.radians(theta), lam=(sol.lam_x, sol.lam_g))
    ipopt = time.perf_counter() - t0
    calls = {"n": 0}
    orig = d.sim.cycle_map

    def counted(*a, **k):
        calls["n"] += 1
        return orig(*a, **k)

    d.sim.cycle_map = counted
    out = {"build_s": build, "warm_solver_build_s": warm_build, "ipopt_s": ipopt, "ipopt_iterations": warm.iterations}
    from optcycle.rangepoint import INITIAL_RUN
    for key, initial in (("map", INITIAL_RUN), ("solve", True)):
        calls["n"] = 0
        t0 = time.perf_counter()
        r = d.result(warm, "warm", theta, pb.simulation.cycles, initial_run=initial)
        t = time.perf_counter() - t0
        out[key] = {"verify_s": t, "simulated_cycles": calls["n"], "per_cycle_ms": 1e3 * t / max(calls["n"], 1),
                    "verified": r.verification.passed}
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--problem", default=str(REPO / "problems" / "paper_nominal.yaml"),
                    help="problem file (default: problems/paper_nominal.yaml, the committed map's problem)")
    ap.add_argument("--theta", default="-60:60:1", help="the map's targets, deg (default -60:60:1: 121 points)")
    ap.add_argument("--sample", type=int, default=8, help="optcycle solve processes timed (default 8)")
    ap.add_argument("--quick", action="store_true", help="-10:10:1 and 3 processes")
    ap.add_argument("--json", default=None, metavar="PATH", help="write every figure as JSON")
    args = ap.parse_args()
    if args.quick:
        args.theta, args.sample = "-10:10:1", 3
    from optcycle.continuation import parse_theta

    grid = parse_theta(args.theta).values()
    n = len(grid)
    print(f"optcycle range benchmark: {args.problem or 'problems/paper.yaml'}, --theta {args.theta} ({n} targets), "
          f"the problem's own limits")
    print(f"  optcycle {install_state()}, git {git_state()}; {os.cpu_count()} cores; {load()}")

    header("1. the map, whole range_map() calls (no figures)")
    maps = {}
    for w in (1, 2):
        m = time_map(args.problem, args.theta, w)
        maps[w] = m
        print(f"  {w} worker(s): {m['wall_s']:.1f} s for {m['points']} points ({m['grid_points']} grid + "
              f"{m['points'] - m['grid_points']} bisection; {m['chains']} chains): "
              f"{m['wall_s'] / m['points']:.2f} s per point; statuses {m['statuses']}")
        print("  " + m["others"])

    header(f"2. the same targets, one `optcycle solve --no-plots` process each ({args.sample} of {n} timed)")
    k = max(1, min(args.sample, n))
    idx = sorted({round(i * (n - 1) / max(k - 1, 1)) for i in range(k)}) if k > 1 else [n // 2]
    procs = time_processes(args.problem, [grid[i] for i in idx])
    mean = sum(p["wall_s"] for p in procs) / len(procs)
    total = mean * n
    print(f"  mean {mean:.2f} s per process over {len(procs)} sampled targets; extrapolated to all {n} targets: "
          f"{total:.0f} s (an estimate from the sample, not a measurement of all {n})")

    header("3. where a map point's time goes (one warm-started point)")
    b = point_breakdown(args.problem)
    m, v = b["map"], b["solve"]
    print(f"  Designer.build {b['build_s']:.2f} s and the warm-start IPOPT instance {b['warm_solver_build_s']:.2f} s "
          f"(once per worker); warm IPOPT {1e3 * b['ipopt_s']:.0f} ms ({b['ipopt_iterations']} iterations)")
    print(f"  verification of a map point {m['verify_s']:.2f} s = {m['simulated_cycles']} simulated cycles at "
          f"{m['per_cycle_ms']:.0f} ms (fixed point, finite differences, the 30-cycle perturbed start)")
    print(f"  verification in `optcycle solve` {v['verify_s']:.2f} s = {v['simulated_cycles']} cycles (also the "
          "30-cycle run from the problem's initial state, a warning-only diagnostic a map skips)")

    header("goals vs measured")
    s2, s12 = total / maps[2]["wall_s"], maps[1]["wall_s"] / maps[2]["wall_s"]
    cpu = maps[1]["chain_cpu_s"]
    bound = sum(cpu) / max(cpu) if cpu else float("nan")
    print(f"  map on 2 workers vs one process per target: {s2:.1f}x (goal >= 10x: "
          f"{'met' if s2 >= 10 else 'NOT met'})")
    print(f"  2 workers vs 1: {s12:.2f}x (goal >= 1.7x: {'met' if s12 >= 1.7 else 'NOT met'})")
    print(f"  map on 1 worker vs one process per target: {total / maps[1]['wall_s']:.1f}x")
    print(f"  the chains' CPU times on 1 worker: {', '.join(f'{c:.0f} s' for c in cpu)}: with 2 free cores, 2 "
          f"workers can be at most {bound:.2f}x faster than 1 (the busiest chain bounds the map)")
    contended = [x for x in [maps[1]["others_cores"], maps[2]["others_cores"]] + [p["others_cores"] for p in procs]
                 if x is not None and x > 0.15]
    if contended:
        print(f"  note: other processes used more than 0.15 of a core during {len(contended)} part(s): "
              "wall times are inflated, ratios less so")
    if args.json:
        Path(args.json).write_text(json.dumps({"theta": args.theta, "maps": maps, "processes": procs,
                                               "process_mean_s": mean, "process_total_estimate_s": total,
                                               "speedup_2_workers_vs_processes": s2, "speedup_2_vs_1": s12,
                                               "chain_bound_2_vs_1": bound, "point": b}, indent=2))


if __name__ == "__main__":
    main()
