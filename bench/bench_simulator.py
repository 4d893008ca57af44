#!/usr/bin/env python
"""Benchmark of the simulator: ms per cycle with scipy's solve_ivp and with optcycle's compiled DOP853.

    PYTHONPATH=. python bench/bench_simulator.py              # 50 cycles x 5 rounds per engine and tolerance
    PYTHONPATH=. python bench/bench_simulator.py --quick      # 20 cycles x 2 rounds
    PYTHONPATH=. python bench/bench_simulator.py --json /tmp/bench_sim.json

The shipped design (``results/paper/cycle.json``, event feedback) runs ``--cycles`` feedback cycles from
its fixed point, as the verification and the Monte-Carlo do, with two simulator settings:

- verification: the problem's tolerances (rtol 1e-12, atol 1e-13) and 241 force samples per contact phase;
- Monte-Carlo: ``robustness.MC_RTOL``/``MC_ATOL`` (1e-9, 1e-11) and ``MC_SAMPLES`` (121).

Both engines run in the same process, alternating round by round (the machine is shared: alternating
spreads other processes' load over both); the figure is the median round. Then one instrumented run of
each engine says where a cycle's time goes (exclusive times: a timed part called inside another is
counted once, in the inner part), and the per-call cost of the compiled step functions says how much of
the integration is CasADi's arithmetic and how much the Python step loop.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from _measure import Others, cpu_busy, git_state, header, load  # noqa: E402

from optcycle import integrate, plates, simulator  # noqa: E402
from optcycle.cycle import Cycle  # noqa: E402
from optcycle.result import load_result  # noqa: E402
from optcycle.montecarlo import MC_ATOL, MC_RTOL, MC_SAMPLES  # noqa: E402

GOAL = 5.0
"""Speed-up per cycle asked of the compiled integrator."""
ENGINES = ("scipy", "dop853")


def settings(problem) -> dict[str, dict]:
    sim = problem.simulation
    return {"verification": {"rtol": sim.rtol, "atol": sim.atol, "samples": simulator.SAMPLES},
            "monte-carlo": {"rtol": MC_RTOL, "atol": MC_ATOL, "samples": MC_SAMPLES}}


def make(cycle: Cycle, engine: str, cfg: dict) -> simulator.Simulator:
    sim = simulator.Simulator(cycle, **cfg)
    sim.integrator = engine
    return sim


def run(sim, r, cycles: int):
    return sim.run(r.s_star_rel(), r.plate_params(), cycles, feedback=r.feedback_law())


# --- where the time goes ----------------------------------------------------------------------------

class Parts:
    """Exclusive wall time of selected functions (patched for one run, restored after)."""

    def __init__(self) -> None:
        self.total: dict[str, float] = {}
        self.calls: dict[str, int] = {}
        self._stack: list[list[float]] = []
        self._undo: list[tuple] = []
        self.steps: dict[str, int] = {}

    def wrap(self, owner, attr: str, label: str) -> None:
        fn = getattr(owner, attr)
        parts = self

        def timed(*a, **k):
            parts._stack.append([time.perf_counter(), 0.0])
            try:
                return fn(*a, **k)
            finally:
                t0, inner = parts._stack.pop()
                dt = time.perf_counter() - t0
                parts.total[label] = parts.total.get(label, 0.0) + dt - inner
                parts.calls[label] = parts.calls.get(label, 0) + 1
                if parts._stack:
                    parts._stack[-1][1] += dt
        setattr(owner, attr, timed)
        self._undo.append((owner, attr, fn))

    def restore(self) -> None:
        for owner, attr, fn in reversed(self._undo):
            setattr(owner, attr, fn)
        self._undo.clear()


def breakdown(cycle: Cycle, engine: str, cfg: dict, r, cycles: int) -> tuple[float, Parts]:
    from scipy.integrate import solve_ivp

    OdeSolution = type(solve_ivp(lambda t, y: -y, (0, 1), [1.0], dense_output=True).sol)   # scipy's dense output
    sim = make(cycle, engine, cfg)
    run(sim, r, 2)
    parts = Parts()
    S, C = simulator.Simulator, Cycle
    parts.wrap(S, "_solve", "integration: steps, step control, events (Simulator._solve)")
    parts.wrap(integrate.Dense if engine == "dop853" else OdeSolution, "__call__",
               "dense output at the force samples, flight samples, slip window")
    parts.wrap(S, "forces", "contact forces at the samples: arguments and results (numpy)")
    mapped = S._mapped

    def timed_map(self, fn, n):
        m = mapped(self, fn, n)
        box = type("Mapped", (), {"__call__": lambda _, *a: m(*a)})
        parts.wrap(box, "__call__", "mapped CasADi calls on DM (forces at the samples, centre in flight)")
        parts._undo.pop()                                       # a throw-away class: nothing to restore
        return box()
    S._mapped = timed_map
    parts._undo.append((S, "_mapped", mapped))
    parts.wrap(S, "_slip_window", "slip window before lift-off (brentq on the forces)")
    parts.wrap(S, "_contact_quantities", "normal-force and friction-ratio reductions")
    for name in ("liftoff_state", "flight_law", "liftoff_gap_accel", "section_after"):
        parts.wrap(C, name, "junctions: lift-off state, flight law, gap acceleration, collision (CasADi on DM)")
    parts.wrap(C, "plate_in_flight", "plate in flight at 401 samples (plates.motion, numpy)")
    parts.wrap(plates, "peaks", "plate peaks per segment (closed forms)")
    orig_solve = S._solve

    def counting(self, rhs, guard, *a, **k):
        sol = orig_solve(self, rhs, guard, *a, **k)
        key = f"{rhs}/{guard}"
        parts.steps[key] = parts.steps.get(key, 0) + len(sol.t) - 1
        return sol
    S._solve = counting
    try:
        t0 = time.perf_counter()
        out = run(sim, r, cycles)
        wall = time.perf_counter() - t0
    finally:
        S._solve = orig_solve
        parts.restore()
    assert out.stopped is None, out.stopped
    parts.total["the rest of cycle_map and run (feedback law, record, loops)"] = wall - sum(parts.total.values())
    parts.sim = sim
    return wall, parts


def mapped_costs(sim, r) -> dict[str, float]:
    """Microseconds per call of the forces at a contact phase's samples: as the simulator calls them (a mapped
    function on DM) and through CasADi's buffer API on the expanded map (a change outside the integrator)."""
    n, pv = sim.samples, r.plate_params().vector()
    ts, q = np.linspace(0.0, 0.01, n), np.full((2, n), 0.05)
    fast = simulator.Numeric(sim.cycle.forces["hop"].map(n).expand())
    P = np.tile(pv[:, None], (1, n)).ravel("F")
    np.testing.assert_allclose(fast(q.ravel("F"), ts, P)[0], sim.forces("hop", q, ts, pv)[0], rtol=1e-14)
    out = {}
    for label, fn in (("DM", lambda: sim.forces("hop", q, ts, pv)), ("buffer", lambda: fast(q.ravel("F"), ts, P))):
        fn()
        t0 = time.perf_counter()
        for _ in range(300):
            fn()
        out[label] = (time.perf_counter() - t0) / 300 * 1e6
    return out


def step_costs(sim) -> dict[str, float]:
    """Microseconds per call of each compiled step function (the CasADi part of a step)."""
    out = {}
    for (rhs, guard), integ in sim._compiled.items():
        trig = integ._step.trigger
        for _ in range(200):
            trig()
        t0 = time.perf_counter()
        for _ in range(3000):
            trig()
        out[f"{rhs}/{guard}"] = (time.perf_counter() - t0) / 3000 * 1e6
    return out


# --- main -------------------------------------------------------------------------------------------

def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--cycles", type=int, default=50)
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--quick", action="store_true", help="20 cycles, 2 rounds")
    ap.add_argument("--result", default=str(REPO / "results" / "paper" / "cycle.json"))
    ap.add_argument("--json", help="write every figure here")
    a = ap.parse_args(argv)
    cycles, rounds = (20, 2) if a.quick else (a.cycles, a.rounds)

    r = load_result(a.result)
    cycle = Cycle(r.problem, r.model)
    print(f"optcycle simulator benchmark: {a.result} ({r.model} model, feedback on {r.feedback.parameters}), "
          f"{cycles} feedback cycles from the fixed point, {rounds} rounds per engine and setting")
    print(f"tree {REPO} at {git_state()}; {load()}")
    print(cpu_busy())
    report: dict = {"cycles": cycles, "rounds": rounds, "settings": {}}

    for name, cfg in settings(r.problem).items():
        header(f"{name}: rtol {cfg['rtol']:g}, atol {cfg['atol']:g}, {cfg['samples']} force samples per contact phase")
        sims = {e: make(cycle, e, cfg) for e in ENGINES}
        t0 = time.perf_counter()
        for e in ENGINES:
            run(sims[e], r, 2)                                   # warm-up: builds the compiled steps
        warm = time.perf_counter() - t0
        per: dict[str, list[float]] = {e: [] for e in ENGINES}
        runs = {}
        with Others() as others:
            for _ in range(rounds):
                for e in ENGINES:
                    t0 = time.perf_counter()
                    runs[e] = run(sims[e], r, cycles)
                    per[e].append((time.perf_counter() - t0) / cycles * 1e3)
        for e in ENGINES:
            assert runs[e].stopped is None, (e, runs[e].stopped)
        med = {e: statistics.median(v) for e, v in per.items()}
        speed = med["scipy"] / med["dop853"]
        dstate = float(np.abs(runs["scipy"].states - runs["dop853"].states).max())
        devent = max(abs(x.events[k] - y.events[k]) for x, y in zip(runs["scipy"].records, runs["dop853"].records)
                     for k in x.events)
        for e in ENGINES:
            print(f"  {e:7s} {med[e]:7.2f} ms per cycle (median of {rounds}; min {min(per[e]):.2f}, "
                  f"max {max(per[e]):.2f})")
        print(f"  speed-up {speed:.1f}x  (goal {GOAL:g}x: {'met' if speed >= GOAL else 'NOT met'})")
        print(f"  agreement over the run: section states {dstate:.1e}, event times {devent:.1e} s")
        print(f"  warm-up (first 2 cycles of both engines, incl. building the compiled steps): {warm:.2f} s")
        print(others.line())
        entry = {"ms_per_cycle": med, "rounds_ms": per, "speedup": speed, "goal_met": speed >= GOAL,
                 "max_state_diff": dstate, "max_event_diff_s": devent, "parts_ms_per_cycle": {}}

        for e in ENGINES:
            wall, parts = breakdown(cycle, e, cfg, r, cycles)
            ms_cycle = wall / cycles * 1e3
            print(f"  where a cycle's time goes, {e} (one instrumented run: {ms_cycle:.2f} ms per cycle):")
            rows = sorted(parts.total.items(), key=lambda kv: -kv[1])
            for label, t in rows:
                n = parts.calls.get(label)
                calls = f"  ({n / cycles:.0f} calls per cycle)" if n else ""
                print(f"    {t / cycles * 1e3:6.2f} ms  {t / wall:4.0%}  {label}{calls}")
            steps = {k: v / cycles for k, v in parts.steps.items()}
            print("    accepted steps per cycle: " + ", ".join(f"{k} {v:.1f}" for k, v in steps.items())
                  + f"; total {sum(steps.values()):.1f}")
            entry["parts_ms_per_cycle"][e] = {k: v / cycles * 1e3 for k, v in parts.total.items()}
            entry.setdefault("steps_per_cycle", {})[e] = steps
            if e == "dop853":
                costs = step_costs(parts.sim)
                arith = sum(costs[k] * steps.get(k, 0.0) for k in costs) / 1e3
                integ = parts.total[next(k for k in parts.total if k.startswith("integration"))] / cycles * 1e3
                print("    compiled step call (all stages, error norm, dense coefficients, guard): "
                      + ", ".join(f"{k} {v:.1f} us" for k, v in costs.items()))
                print(f"    of the integration's {integ:.2f} ms per cycle, about {arith:.2f} ms is CasADi's stage "
                      f"arithmetic (accepted steps x call cost; rejected steps add a little), the rest the Python "
                      "step loop, the starting step, brentq's callbacks and assembling the solution")
                entry["step_call_us"] = costs
                mc = mapped_costs(parts.sim, r)
                save = 3 * (mc["DM"] - mc["buffer"]) / 1e3
                print(f"    outside the integrator: forces at {cfg['samples']} samples take {mc['DM']:.0f} us a call "
                      f"as Simulator.forces makes it (a mapped function on DM), {mc['buffer']:.0f} us through the "
                      f"buffer API on the expanded map: {save:.2f} ms per cycle to gain there (3 calls per cycle)")
                entry["forces_call_us"] = mc
        report["settings"][name] = entry

    if a.json:
        Path(a.json).write_text(json.dumps(report, indent=2))
        print(f"\nfigures written to {a.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
