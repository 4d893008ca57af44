#!/usr/bin/env python
"""Benchmark of optcycle's cycle design, against its speed goals and a random-search baseline.

Run from anywhere with the package installed (``pip install -e .``):

    python bench/bench_design.py            # full run: 5 cold processes, 60 s baseline (a few minutes)
    python bench/bench_design.py --quick    # smoke run: 2 cold processes, 5 s baseline

Parts (all measured in the same run, on the same machine):

1. cold design, whole process: ``optcycle solve --no-plots --quiet --out <tmpdir>`` as a
   subprocess (start-up and imports included) on the shipped problem, N times; median wall
   time, exit codes, spectral radius and verification from the written ``cycle.json``. Then a
   breakdown of one cold process, measured once in a fresh interpreter
   (``bench/_cold_breakdown.py``): interpreter start-up, imports, loading the problem,
   ``Designer.build``, ``designer.guess``, the cold IPOPT solve, ``designer.result``
   (verification, 30 cycles), writing ``cycle.json``, freeing the Designer and the
   interpreter's exit; ``-X importtime`` says which packages the import time belongs to.
2. warm-started designs, as in a sweep over targets: a Designer built once in this process,
   a cold solve at the problem's target (5 deg), then targets 5.5 ... 10 deg each started from
   the previous solution and its multipliers; the warm IPOPT instance's one-time build is
   timed separately. Then the same sweep through ``designer.design(..., warm=prev,
   verify_cycles=30)`` (solve + verification + result).
3. baseline: random search over the bounded plate parameters and the feedback gain K, each
   sample evaluated by a Newton fixed-point solve on the simulator and finite-difference
   multipliers; stops at the designed spectral radius or after the time budget.
4. goals vs measured.

Numbers live here, not in the tests: the tests check correctness, this checks speed.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import math
import os
import platform
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from collections import Counter
from importlib import metadata
from pathlib import Path

from optcycle.optimize.solve import Designer
from optcycle.problem import default_problem_path, load_problem

GOAL_COLD_S = 0.6          # whole `optcycle solve` process, verified feedback design
GOAL_WARM_S = 0.050        # one warm-started design in a sweep over targets
GOAL_BASELINE_S = 60.0
SWEEP_DEG = tuple(5.5 + 0.5 * i for i in range(10))    # 5.5, 6, ..., 10 deg
VERIFY_CYCLES = 30

from _baseline import GOAL_BASELINE_RHO, baseline  # noqa: E402
from _measure import (Others, Timer, children_cpu, cpu_busy, eval_split, git_state, header,  # noqa: E402
                      install_state, load, ms, sec, solver_evals, versions)



def cold_runs(n: int, exe: str, problem: str | None) -> dict:
    header(f"1. Cold design, whole process: median of {n} runs of `optcycle solve --no-plots --quiet --out <tmp>`")
    cmd = [exe, "solve"] + ([problem] if problem else []) + ["--no-plots", "--quiet", "--out"]
    print(f"  command: {' '.join(cmd)} <tmpdir>   ({load()})")
    runs = []
    for i in range(n):
        with tempfile.TemporaryDirectory(prefix="optcycle-bench-") as tmp:
            c0 = children_cpu()
            t0 = time.perf_counter()
            proc = subprocess.run(cmd + [tmp], capture_output=True, text=True)
            wall = time.perf_counter() - t0
            cpu = children_cpu() - c0
            rho, passed, iters, ipopt = None, None, None, None
            path = Path(tmp) / "cycle.json"
            if path.exists():
                data = json.loads(path.read_text())
                rho = data.get("spectral_radius")
                passed = data.get("verification", {}).get("passed")
                iters = data.get("solver", {}).get("iterations")
                ipopt = data.get("solver", {}).get("ipopt_wall_s")
        runs.append({"wall_s": wall, "cpu_s": cpu, "rc": proc.returncode, "spectral_radius": rho,
                     "verified": passed, "iterations": iters, "ipopt_wall_s": ipopt})
        rho_s = f"{rho:.4f}" if rho is not None else "n/a (no cycle.json)"
        ipopt_s = ms(ipopt) if ipopt is not None else "n/a"
        print(f"  run {i + 1}: wall {sec(wall)}   cpu {sec(cpu)}   exit code {proc.returncode}   "
              f"spectral radius {rho_s}   verification.passed {passed}   IPOPT {iters} it, {ipopt_s}")
        if proc.returncode != 0 and proc.stderr.strip():
            print("    stderr: " + proc.stderr.strip().splitlines()[-1])
    walls = [r["wall_s"] for r in runs]
    out = {"runs": runs, "median_s": statistics.median(walls), "min_s": min(walls), "max_s": max(walls),
           "median_cpu_s": statistics.median(r["cpu_s"] for r in runs),
           "all_ok": all(r["rc"] == 0 and r["verified"] for r in runs)}
    rhos = [r["spectral_radius"] for r in runs if r["spectral_radius"] is not None]
    out["spectral_radius"] = statistics.median(rhos) if rhos else None
    print(f"  median wall {sec(out['median_s'])} (min {sec(out['min_s'])}, max {sec(out['max_s'])}); "
          f"median cpu {sec(out['median_cpu_s'])}; all exit 0 and verified: {out['all_ok']}")
    return out


def import_times(reps: int) -> dict:
    """Interpreter start-up, and who the imports of `optcycle solve` belong to (fresh processes)."""
    starts = []
    for _ in range(reps):
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-c", "pass"], check=True)
        starts.append(time.perf_counter() - t0)
    # who the import time belongs to: self times of -X importtime, by top-level package
    proc = subprocess.run([sys.executable, "-X", "importtime", "-c", "import optcycle.cli, optcycle.optimize.solve"],
                          capture_output=True, text=True, check=True)
    by_pkg: Counter = Counter()
    total = 0
    for line in proc.stderr.splitlines():
        m = re.match(r"import time:\s+(\d+)\s+\|\s+(\d+)\s+\|(\s+)(\S+)", line)
        if not m:
            continue
        self_us, name = int(m.group(1)), m.group(4)
        by_pkg[name.split(".")[0].lstrip("_") or name] += self_us
        total += self_us
    return {"startup_s": statistics.median(starts),
            "by_package_s": {k: v / 1e6 for k, v in by_pkg.most_common()}, "importtime_total_s": total / 1e6}


def breakdown(problem_path: str | None, reps: int) -> dict:
    """One cold `optcycle solve`, step by step, in a fresh interpreter (bench/_cold_breakdown.py)."""
    print()
    print("  Breakdown of one cold process, measured once in a fresh interpreter (bench/_cold_breakdown.py "
          "does what `optcycle solve` does, step by step):")
    imp = import_times(reps)
    with tempfile.TemporaryDirectory(prefix="optcycle-bench-") as tmp:
        t0 = time.perf_counter()
        proc = subprocess.run([sys.executable, str(Path(__file__).with_name("_cold_breakdown.py")), tmp,
                               problem_path or "", str(VERIFY_CYCLES)], capture_output=True, text=True)
        t_gone, whole = time.time(), time.perf_counter() - t0
    line = next((ln for ln in proc.stdout.splitlines() if ln.startswith("BREAKDOWN ")), None)
    if proc.returncode != 0 or line is None:
        print(f"    the breakdown process failed (exit code {proc.returncode}): "
              + (proc.stderr.strip().splitlines() or ["no output"])[-1])
        return {"failed": True}
    info = json.loads(line[len("BREAKDOWN "):])
    steps = [{"step": "interpreter start-up (python -c pass, median of %d)" % reps, "wall_s": imp["startup_s"],
              "cpu_s": None}] + info["steps"]
    steps.append({"step": "interpreter exit (finalisation, seen from the parent)",
                  "wall_s": t_gone - info["t_end_epoch"], "cpu_s": None})
    w = 76
    for st in steps:
        cpu = f"   (cpu {ms(st['cpu_s'])})" if st["cpu_s"] is not None else ""
        extra = ""
        if "cold IPOPT" in st["step"]:
            extra = (f"   {info['iterations']} iterations, {info['status']}, "
                     f"{ms(info['ipopt_wall_s'] / max(info['iterations'], 1))}/iteration")
        print(f"    {st['step']:<{w}} {ms(st['wall_s']):>10}{cpu}{extra}")
        if "cold IPOPT" in st["step"] and info.get("evals"):
            print(f"      (IPOPT's time: {eval_split(info['evals'], info['ipopt_wall_s'])})")
        if st["step"] == "import optcycle.optimize.solve":
            shown = [(k, v) for k, v in imp["by_package_s"].items() if v >= 0.01]
            rest = imp["importtime_total_s"] - sum(v for _, v in shown)
            parts = ", ".join(f"{k} {v * 1e3:.0f}" for k, v in shown) + f", other {rest * 1e3:.0f}"
            print(f"      (both imports, -X importtime self time by top-level package, ms: {parts}; "
                  f"total {ms(imp['importtime_total_s'])}, inflated by importtime itself)")
    total = sum(st["wall_s"] for st in steps)
    print(f"    {'sum':<{w}} {ms(total):>10}")
    whole_net = whole - (info.get("cross_check") or {}).get("wall_s", 0.0)
    print(f"    {'the breakdown process, parent clock, less the cross-check below':<{w}} {ms(whole_net):>10}")
    print(f"    NLP size: {info['n_vars']} variables, {info['n_constraints']} constraints; result: spectral radius "
          f"{info['spectral_radius']:.4f}, verification.passed {info['verified']}")
    groups = {"start-up + imports": ("interpreter start-up", "import "),
              "Designer.build": ("Designer.build",), "guess + IPOPT": ("designer.guess", "designer.nlp.solve"),
              "verification + result + save": ("designer.result", "result.save", "summary text"),
              "free + exit": ("free the Designer", "interpreter exit")}
    shares = {g: sum(st["wall_s"] for st in steps if st["step"].startswith(keys)) for g, keys in groups.items()}
    print("    shares: " + ", ".join(f"{g} {v / total:.0%}" for g, v in shares.items()))
    cc = info.get("cross_check")
    if cc:
        steps_s = shares["guess + IPOPT"]
        print(f"    cross-check, not in the sum: designer.solve(theta, X), the solve path design() and the CLI run, "
              f"took {ms(cc['wall_s'])} (last solve {cc['iterations']} iterations; start: {cc['how']}) against "
              f"{ms(steps_s)} for guess + cold IPOPT above")
        if cc["wall_s"] > 1.3 * steps_s + 0.05:
            print("      -> the CLI's solve path does more than guess + one cold IPOPT solve (a homotopy, or a polish "
                  "that builds the warm-start instance): the steps above under-count it by "
                  f"{ms(cc['wall_s'] - steps_s)}")
    return {**info, "steps": steps, "sum_s": total, "whole_s": whole, "shares_s": shares,
            "import_by_package_s": imp["by_package_s"], "startup_s": imp["startup_s"]}


# --- part 2: warm-started designs --------------------------------------------------------------

def warm_sweep(problem_path: str | None) -> dict:
    header("2. Warm-started designs: sweep 5.5, 6, ..., 10 deg, each from the previous solution")
    pb = load_problem(problem_path)
    X = pb.target.X
    with Timer() as tb:
        designer = Designer.build(pb)
    with Timer() as tc:
        start, _ = designer.guess(pb.target.theta)
        cold = designer.nlp.solve(start, (pb.target.theta, X))
    print(f"  Designer built once in this process: {ms(tb.wall)}; cold start at {pb.target.theta_deg:g} deg "
          f"(guess + IPOPT): {ms(tc.wall)}, IPOPT {cold.iterations} iterations, {ms(cold.wall_s)}, {cold.status}"
          f"   ({load()})")
    if not cold.success:
        print("  the cold solve failed: the sweep starts from it anyway")
    with Timer() as t:
        designer.nlp.warm_solver                     # built on first use: its one-time cost, outside the solves
    print(f"  one-time build of the warm-start IPOPT instance: {ms(t.wall)} (cpu {ms(t.cpu)}), not in the per-solve times")
    build_s = t.wall

    print("  a) designer.nlp.solve(prev.x, target, lam=(prev.lam_x, prev.lam_g)):")
    print(f"     {'target':>7} {'solve call':>11} {'IPOPT':>10} {'iter':>5}  status")
    prev, rows = cold, []
    for deg in SWEEP_DEG:
        with Timer() as t:
            s = designer.nlp.solve(prev.x, (math.radians(deg), X), lam=(prev.lam_x, prev.lam_g))
        rows.append({"deg": deg, "wall_s": t.wall, "ipopt_s": s.wall_s, "iterations": s.iterations,
                     "status": s.status, "success": s.success, "violations": s.violations,
                     "evals": solver_evals(designer.nlp.warm_solver)})
        viol = f"  violated: {', '.join(s.violations)}" if s.violations else ""
        print(f"     {deg:>5.1f}deg {ms(t.wall):>11} {ms(s.wall_s):>10} {s.iterations:>5}  {s.status}"
              f"{'' if s.success else '  (FAILED)'}{viol}")
        if s.success:
            prev = s
    ok = [r for r in rows if r["success"]]
    solve_med = statistics.median(r["wall_s"] for r in rows)
    print(f"     median per solve {ms(solve_med)} (IPOPT {ms(statistics.median(r['ipopt_s'] for r in rows))}), "
          f"median {statistics.median(r['iterations'] for r in rows):g} iterations; "
          f"{len(ok)}/{len(rows)} succeeded")
    tot: dict = {}
    for r in rows:
        for k, (tt, nn) in r["evals"].items():
            tot[k] = [tot.get(k, [0.0, 0])[0] + tt, tot.get(k, [0.0, 0])[1] + nn]
    print(f"     IPOPT's time over the {len(rows)} solves: {eval_split(tot, sum(r['ipopt_s'] for r in rows))}")

    print(f"  b) designer.design(theta, warm=prev, verify_cycles={VERIFY_CYCLES}): solve + verification + result:")
    print(f"     {'target':>7} {'design':>10} {'IPOPT':>10} {'iter':>5}  {'rho':>7}  verified  start")
    prev, drows = cold, []
    for deg in SWEEP_DEG:
        with Timer() as t:
            r = designer.design(math.radians(deg), X, warm=prev, verify_cycles=VERIFY_CYCLES)
        sv = r.solver
        drows.append({"deg": deg, "wall_s": t.wall, "ipopt_s": sv["ipopt_wall_s"], "iterations": sv["iterations"],
                      "spectral_radius": r.spectral_radius, "verified": r.verification.passed, "start": sv["start"]})
        print(f"     {deg:>5.1f}deg {ms(t.wall):>10} {ms(sv['ipopt_wall_s']):>10} {sv['iterations']:>5}  "
              f"{r.spectral_radius:>7.4f}  {str(r.verification.passed):<8}  {sv['start']}")
        prev = designer.last
    design_med = statistics.median(r["wall_s"] for r in drows)
    print(f"     median per design {ms(design_med)}; {sum(r['verified'] for r in drows)}/{len(drows)} verified")
    return {"designer_build_s": tb.wall, "cold_s": tc.wall, "warm_build_s": build_s, "solves": rows, "median_solve_s": solve_med,
            "median_iterations": statistics.median(r["iterations"] for r in rows),
            "all_success": len(ok) == len(rows), "designs": drows, "median_design_s": design_med,
            "all_verified": all(r["verified"] for r in drows)}


# --- part 4: goals -----------------------------------------------------------------------------

def summary(cold: dict, warm: dict, base: dict) -> list[dict]:
    header("4. Goals vs measured")
    rows = []

    def add(what, goal, measured, met, how):
        rows.append({"what": what, "goal": goal, "measured": measured, "met": met, "by": how})

    r = cold["median_s"] / GOAL_COLD_S
    ok = cold["median_s"] <= GOAL_COLD_S and cold["all_ok"]
    add("whole `optcycle solve` process, verified feedback design", f"<= {GOAL_COLD_S:g} s",
        f"{sec(cold['median_s'])} median" + ("" if cold["all_ok"] else " (NOT all verified)"), ok,
        f"{r:.2f}x the goal" + ("" if ok or r > 1 else " (verification failed)"))
    r = warm["median_solve_s"] / GOAL_WARM_S
    ok = warm["median_solve_s"] <= GOAL_WARM_S and warm["all_success"]
    add("warm-started design (IPOPT solve from the previous target)", f"<= {GOAL_WARM_S * 1e3:g} ms",
        f"{ms(warm['median_solve_s'])} median, {warm['median_iterations']:g} it", ok,
        f"{r:.2f}x the goal" + ("" if ok or r > 1 else " (a solve failed)"))
    r = warm["median_design_s"] / GOAL_WARM_S
    ok = warm["median_design_s"] <= GOAL_WARM_S and warm["all_verified"]
    add("  same, with verification (designer.design, warm)", f"<= {GOAL_WARM_S * 1e3:g} ms",
        f"{ms(warm['median_design_s'])} median", ok,
        f"{r:.2f}x the goal" + ("" if ok or r > 1 else " (not all verified)"))
    best = base["best_rho"]
    reached = base["t_goal_s"] is not None
    short = base["budget_s"] < GOAL_BASELINE_S
    meas = (f"rho {best:.4g} best" if best is not None else "no feasible sample") + \
        f", {base['samples']} samples in {base['elapsed_s']:.0f} s"
    how = (f"reached at {base['t_goal_s']:.1f} s" if reached else
           (f"best is {best / GOAL_BASELINE_RHO:.3g}x the threshold" if best is not None else "nothing feasible"))
    if short:
        how += f" (budget {base['budget_s']:g} s < {GOAL_BASELINE_S:g} s: indicative only)"
    add("random-search baseline", f"does not reach rho <= {GOAL_BASELINE_RHO} in {GOAL_BASELINE_S:g} s", meas,
        not reached, how)

    w = [max(len(r[k]) for r in rows) for k in ("what", "goal", "measured")]
    print(f"  {'what':<{w[0]}}  {'goal':<{w[1]}}  {'measured':<{w[2]}}  verdict  by how much")
    for r in rows:
        print(f"  {r['what']:<{w[0]}}  {r['goal']:<{w[1]}}  {r['measured']:<{w[2]}}  "
              f"{'met    ' if r['met'] else 'NOT met'}  {r['by']}")
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="smoke run: 2 cold processes, 1 import rep, 5 s baseline")
    ap.add_argument("--runs", type=int, default=None, help="cold `optcycle solve` processes (default 5; quick 2)")
    ap.add_argument("--baseline-seconds", type=float, default=None,
                    help=f"random-search time budget, s (default {GOAL_BASELINE_S:g}; quick 5)")
    ap.add_argument("--seed", type=int, default=0, help="random-search seed (default 0)")
    ap.add_argument("--problem", default=None,
                    help="problem file (default: the shipped one, which is what `optcycle solve` uses without one)")
    ap.add_argument("--json", default=None, metavar="PATH", help="also write every measured figure to PATH")
    args = ap.parse_args(argv)
    runs = args.runs or (2 if args.quick else 5)
    budget = args.baseline_seconds if args.baseline_seconds is not None else (5.0 if args.quick else GOAL_BASELINE_S)
    reps = 1 if args.quick else 3

    exe = shutil.which("optcycle")
    if exe is None:
        print("bench: the `optcycle` command is not on PATH (pip install -e .)", file=sys.stderr)
        return 2
    now = _dt.datetime.now().astimezone()
    print(f"optcycle design benchmark{' (--quick)' if args.quick else ''}: {now:%Y-%m-%d %H:%M %Z}")
    print(f"  machine: {os.cpu_count()} cores, {platform.machine()}, {platform.system()} {platform.release()}; "
          f"{versions()}")
    print(f"  optcycle {metadata.version('optcycle')} at {install_state()}; repository git {git_state()}")
    print(f"  problem: {args.problem or default_problem_path()}; `optcycle` = {exe}; {load()}")
    print(f"  {cpu_busy()}")
    t_all = time.perf_counter()
    others = {}
    with Others() as o:
        cold = cold_runs(runs, exe, args.problem)
        bd = breakdown(args.problem, reps)
    print(o.line())
    others["1"] = o.cores
    with Others() as o:
        warm = warm_sweep(args.problem)
    print(o.line())
    others["2"] = o.cores
    stop = cold["spectral_radius"] if cold["spectral_radius"] is not None else bd.get("spectral_radius", 0.0)
    with Others() as o:
        base = baseline(args.problem, budget, stop, args.seed)
    print(o.line())
    others["3"] = o.cores
    goals = summary(cold, warm, base)
    print("  CPU used by other processes (cores, average): " + ", ".join(
        f"part {k} {'?' if v is None else f'{v:.2f}'}" for k, v in others.items()))
    print(f"\n  benchmark wall time {time.perf_counter() - t_all:.0f} s; {load()}")
    print(f"  {cpu_busy()}")
    if args.json:
        Path(args.json).write_text(json.dumps({"date": now.isoformat(), "cores": os.cpu_count(), "quick": args.quick,
                                               "cold": cold, "breakdown": bd, "warm": warm, "baseline": base, "other_cores": others,
                                               "goals": goals}, indent=2, default=str) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
