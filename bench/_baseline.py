"""Part 3 of bench_design.py: the random-search baseline (plate parameters and gains, each sample a
Newton fixed-point solve on the simulator with finite-difference multipliers)."""

from __future__ import annotations

import math
import time
import warnings
from collections import Counter

import numpy as np

from optcycle.analysis import AnalysisError, fd_jacobian, find_fixed_point
from optcycle.cycle import Cycle, FeedbackLaw, Plate
from optcycle.problem import PLATE_PARAMS, load_problem
from optcycle.simulator import PhaseError, Simulator

from _measure import Timer, header, load, ms, sec  # noqa: E402

THETA_TOL_DEG = 0.5        # a sample counts only if its fixed point is this close to the target
GOAL_BASELINE_RHO = 0.25   # the baseline must not reach this within its budget


def baseline(problem_path: str | None, budget_s: float, stop_rho: float, seed: int) -> dict:
    header(f"3. Baseline: random search over plate parameters and K, budget {budget_s:g} s, seed {seed}")
    pb = load_problem(problem_path)
    with Timer() as t:
        sim = Simulator(Cycle(pb))
    lo, hi, free = [], [], []
    for k, v in zip(PLATE_PARAMS, pb.plate.values()):
        b = getattr(pb.bounds, k)
        lo.append(b[0] if b else v)
        hi.append(b[1] if b else v)
        if b:
            free.append(k)
    lo, hi = np.array(lo), np.array(hi)
    fb = tuple(pb.feedback.parameters)
    scale = np.array(pb.design.scales.vector())
    kmax = pb.feedback.max_correction / scale                       # |K_ij| * scale_j <= max_correction
    guess = np.array([pb.target.theta, 0.0, pb.target.X])
    tol = math.radians(THETA_TOL_DEG)
    print(f"  free: {', '.join(free)} (uniform in problem.bounds); fixed: "
          f"{', '.join(k for k in PLATE_PARAMS if k not in free)}; K {len(fb)}x3 (rows {', '.join(fb)}) uniform in "
          f"|K_ij| <= max_correction / scale_j = [{', '.join(f'{k:.4g}' for k in kmax)}] (rad, rad/s, m)")
    print(f"  each sample: find_fixed_point (scipy hybr on the simulator) from (theta_target, 0, X_target), "
          f"fd_jacobian, eigvals; counts if |theta* - target| <= {THETA_TOL_DEG} deg and no physics violations")
    print(f"  stops at rho <= {stop_rho:.4f} (the designed radius) or after {budget_s:g} s; "
          f"simulator build {ms(t.wall)} (outside the budget)   ({load()})")

    rng = np.random.default_rng(seed)
    outcome: Counter = Counter()
    best, t_best, t_goal, t_stable, n = math.inf, None, None, None, 0
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        while time.perf_counter() - t0 < budget_s:
            n += 1
            p = Plate(*(lo + rng.random(lo.size) * (hi - lo)))
            K = (2 * rng.random((len(fb), 3)) - 1) * kmax
            law = FeedbackLaw(fb, K, guess, p)
            try:
                fp = find_fixed_point(sim, p, guess, law)
            except (AnalysisError, PhaseError):
                outcome["no fixed point"] += 1
                continue
            except Exception:              # the simulator refusing a sample (e.g. integration errors)
                outcome["simulator error"] += 1
                continue
            if abs(fp.s[0] - guess[0]) > tol:
                outcome[f"fixed point off target (> {THETA_TOL_DEG} deg)"] += 1
                continue
            if fp.record.violations:
                outcome["physics violated"] += 1
                continue
            try:
                J = fd_jacobian(sim, fp.s, p, law)
            except Exception:
                outcome["FD Jacobian failed"] += 1
                continue
            rho = float(np.max(np.abs(np.linalg.eigvals(J))))
            outcome["feasible"] += 1
            el = time.perf_counter() - t0
            if rho < 1 and t_stable is None:
                t_stable = el
            if rho <= GOAL_BASELINE_RHO and t_goal is None:
                t_goal = el
            if rho < best:
                best, t_best = rho, el
                print(f"    {el:7.2f} s  sample {n:5d}: new best rho {rho:.4g} at theta* "
                      f"{math.degrees(fp.s[0]):.3f} deg")
            if rho <= stop_rho:
                break
    elapsed = time.perf_counter() - t0
    feasible = outcome["feasible"]
    print(f"  {n} samples in {sec(elapsed)} ({n / elapsed:.1f} samples/s); feasible {feasible}; "
          + "; ".join(f"{k} {v}" for k, v in outcome.most_common() if k != "feasible"))
    print("  best rho " + (f"{best:.4g} (at {sec(t_best)})" if t_best is not None else "n/a (no feasible sample)")
          + f"; rho <= {GOAL_BASELINE_RHO}: " + (f"reached at {sec(t_goal)}" if t_goal is not None
                                                  else f"not reached in {budget_s:g} s")
          + "; stable (rho < 1): " + (f"first at {sec(t_stable)}" if t_stable is not None else "never"))
    return {"budget_s": budget_s, "elapsed_s": elapsed, "samples": n, "feasible": feasible,
            "outcomes": dict(outcome), "best_rho": best if math.isfinite(best) else None,
            "t_best_s": t_best, "t_goal_s": t_goal, "t_stable_s": t_stable, "seed": seed}
