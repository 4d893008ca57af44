#!/usr/bin/env python
"""The issue's transition cases (issue 17 item 4), robust end designs and the Monte-Carlo:

    PYTHONPATH=. python bench/transition_cases.py                        # rigid 5 -> -5, paper 5 -> 15 deg, 10 cycles
    PYTHONPATH=. python bench/transition_cases.py --case rigid --designs /tmp/designs --runs 40
    PYTHONPATH=. python bench/transition_cases.py --case startup      # paper: from rest at X 0 into 5 deg at X 0.1 m

Each case designs its end cycles (`optcycle solve`'s pipeline, robust; 1.5 to 7 minutes each) unless
``--designs DIR`` holds them as ``DIR/<problem>_<theta>/cycle.json``, plans the transition, verifies it and runs
its Monte-Carlo; it writes ``results/<problem>/transition_<a>_<b>/`` and prints one table row per case. The
start-up's end design is the 5 deg design at X 0 shifted to X 0.1 m (every design is translation invariant,
docs/model.md section 5), written to ``results/paper/startup/``.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from optcycle import api
from optcycle.result import load_result
from optcycle.api import write_transition as write

CASES = {"rigid": ("problems/rigid.yaml", 5.0, -5.0), "paper": ("problems/paper.yaml", 5.0, 15.0),
         "startup": ("problems/paper.yaml", None, 5.0)}
STARTUP_X = 0.1


def shifted(r, X: float):
    """A design moved to the target position ``X`` (m): the same plate, law and orbit, shifted."""
    fp, pb = {**r.fixed_point, "X": r.fixed_point["X"] - r.origin + X}, r.problem
    return r.model_copy(update={"fixed_point": fp, "target": {**r.target, "X": X},
                                "problem": pb.model_copy(update={"target": pb.target.model_copy(update={"X": X})})})


def design(path: str, theta: float, designs: Path | None):
    name = Path(path).stem
    f = None if designs is None else designs / f"{name}_{theta:g}" / "cycle.json"
    if f is not None and f.is_file():
        return load_result(f), 0.0
    t0 = time.perf_counter()
    r = api.design(path, theta)
    if designs is not None:
        r.save(f)
    return r, time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", action="append", choices=sorted(CASES), default=None)
    ap.add_argument("--cycles", type=int, default=10)
    ap.add_argument("--runs", type=int, default=None, help="Monte-Carlo runs (default: the problem's)")
    ap.add_argument("--settle", type=int, default=None, help="cycles of the end law after the plan (default: transient)")
    ap.add_argument("--startup-cycles", type=int, default=None, help="the start-up's plan length (default: the ladder)")
    ap.add_argument("--designs", type=Path, default=None, help="folder of ready end designs (written if absent)")
    ap.add_argument("--out", type=Path, default=Path("results"))
    args = ap.parse_args()
    print("| case | cycles | NLP status (iterations, s) | simulator | arrival (scaled) | Monte-Carlo share "
          "(runs) | slipped | limits | survived | end designs s | plan + checks s |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for case in args.case or sorted(CASES, reverse=True):
        path, a, b = CASES[case]
        if a is None:
            B, tb = design(path, b, args.designs)
            ta, B = 0.0, shifted(B, STARTUP_X)
            t0 = time.perf_counter()
            ladder = api.START_UP_CYCLES if args.startup_cycles is None else (args.startup_cycles,)
            tr = api.startup(path, (b, STARTUP_X), ladder, design_=B, runs=args.runs, settle=args.settle)
            folder = "startup"
        else:
            (A, ta), (B, tb) = design(path, a, args.designs), design(path, b, args.designs)
            t0 = time.perf_counter()
            tr = api.transition(path, (a, None), (b, None), args.cycles, designs=(A, B), runs=args.runs,
                                settle=args.settle)
            folder = f"transition_{a:g}_{b:g}"
        wall = time.perf_counter() - t0
        write(tr, args.out / Path(path).stem / folder)
        v, mc = tr.verification, tr.monte_carlo
        share = "-" if mc is None else f"{100 * mc.share:.1f} % ({mc.runs})"
        rest = ["-"] * 3 if mc is None else [f"{100 * x:.1f} %" for x in (mc.slipped, mc.limits, mc.survived)]
        what = f"{case} {a:g} -> {b:g} deg" if a is not None else f"start-up: rest -> {b:g} deg at X {STARTUP_X:g} m"
        print(f"| {what} | {tr.cycles} | {tr.solver['status']} ({tr.solver['iterations']}, "
              f"{tr.solver['wall_s']:.1f}) | {'passed' if v.passed else 'FAILED: ' + '; '.join(v.failures)} | "
              f"{v.arrival_distance:.2g} | {share} | {' | '.join(rest)} | {ta + tb:.0f} | {wall:.0f} |", flush=True)


if __name__ == "__main__":
    main()
