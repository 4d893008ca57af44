#!/usr/bin/env python
"""Benchmark of the Monte-Carlo (issue 16, item 2: 20 runs x 150 cycles in <= 1 s).

    python bench/bench_montecarlo.py                  # the shipped paper result, in this process and on 2 workers
    python bench/bench_montecarlo.py --result results/rigid/cycle.json --workers 0,2

Each row is one ``api.robustness`` call on the result's own set (its runs, cycles and seed; the set's corners
run too), timed inside one process, so the figure is the Monte-Carlo's work, not the interpreter's start-up:
``--workers 0`` runs the runs in this process (what ``optcycle solve`` does by default), N > 0 on N local Dask
workers (the cluster's start included). It checks that every setting gives the same verdict and the same runs,
and prints the time per simulated cycle beside the goal. Numbers live here, not in the tests.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from _measure import Others, cpu_busy, git_state, header, load  # noqa: E402

import optcycle  # noqa: E402
from optcycle import api  # noqa: E402

GOAL_S = 1.0
"""Issue 16's goal for 20 runs x 150 cycles."""


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--result", default=str(REPO / "results" / "paper" / "cycle.json"))
    ap.add_argument("--workers", default="0,2", help="comma-separated worker counts (0: in this process)")
    args = ap.parse_args(argv)
    r = optcycle.load_result(args.result)
    mc = r.problem.uncertainty.monte_carlo
    print(f"optcycle Monte-Carlo benchmark: {args.result}, {mc.runs} runs x {mc.cycles} cycles (seed {mc.seed}) and "
          f"the set's corners")
    print(f"tree {REPO} at {git_state()}; {load()}")
    print(cpu_busy())
    api.robustness(r, runs=1, cycles=2)                      # warm-up: imports, the first simulator's build
    first = None
    for w in (int(x) for x in args.workers.split(",")):
        header(f"--workers {w}" + (" (in this process)" if w == 0 else f" ({w} local Dask workers)"))
        with Others() as others:
            t0 = time.perf_counter()
            rob, runs = api.robustness(r, workers=w)
            wall = time.perf_counter() - t0
        cycles = sum(s["cycles"] for s in runs["samples"]) + sum(c["cycles"] for c in runs["corners"])
        same = "" if first is None else ("  the same verdict and runs as the first setting" if
                                         (rob, runs["samples"]) == first else "  DIFFERENT from the first setting")
        first = first or (rob, runs["samples"])
        print(f"  {wall:6.2f} s for {cycles} cycles ({1e3 * wall / cycles:.2f} ms a cycle); goal {GOAL_S:g} s for "
              f"{mc.runs} x {mc.cycles}: {'met' if wall <= GOAL_S else 'NOT met'}{same}")
        print(others.line())
    return 0


if __name__ == "__main__":
    sys.exit(main())
