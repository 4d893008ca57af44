#!/usr/bin/env python
"""How long the stage's controller takes per cycle (docs/stage.md): one measured landing to the next cycle's
plate parameters (``Controller.plate``), and to its setpoints at 1 kHz (``Controller.setpoints``).

    PYTHONPATH=. python bench/bench_controller.py                      # results/paper/cycle.json, 2000 cycles
    PYTHONPATH=. python bench/bench_controller.py --result FILE --cycles 500 --rate 2000

States are drawn around the fixed point (1 deg, 10 deg/s, 2 mm) before timing; the figures are the median
and the 99th percentile of single calls (time.perf_counter_ns), in the same process, after a warm-up.
"""

from __future__ import annotations

import argparse
import math
import os
import time
from pathlib import Path

import numpy as np

from optcycle.controller import Controller

REPO = Path(__file__).resolve().parents[1]


def timed(fn, args) -> np.ndarray:
    out = np.empty(len(args))
    for i, a in enumerate(args):
        t0 = time.perf_counter_ns()
        fn(a)
        out[i] = (time.perf_counter_ns() - t0) * 1e-3
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--result", default=str(REPO / "results" / "paper" / "cycle.json"))
    ap.add_argument("--cycles", type=int, default=2000)
    ap.add_argument("--rate", type=float, default=1000.0, help="setpoint rate, Hz")
    a = ap.parse_args()
    ctl = Controller.load(a.result)
    rng = np.random.default_rng(0)
    states = ctl.s_star + rng.normal(0, 1, (a.cycles, 3)) * [math.radians(1), math.radians(10), 2e-3]
    plates = [ctl.plate(m) for m in states[:50]]                        # warm-up
    ctl.reset()
    law = timed(ctl.plate, states)
    plates = [ctl.plate(m) for m in states]
    sp = timed(lambda p: ctl.setpoints(p, a.rate), plates[: max(a.cycles // 10, 20)])
    n = ctl.setpoints(plates[0], a.rate).t.size
    print(f"optcycle controller benchmark: {a.result}, {a.cycles} cycles, load average "
          f"{os.getloadavg()[0]:.2f} (1 min)")
    print(f"  law (landing -> plate parameters):     median {np.median(law):8.1f} us   p99 {np.percentile(law, 99):8.1f} us")
    print(f"  setpoints ({n} samples at {a.rate:g} Hz): median {np.median(sp):8.1f} us   "
          f"p99 {np.percentile(sp, 99):8.1f} us")
    print(f"  both, per cycle:                       median {np.median(law) + np.median(sp):8.1f} us "
          f"(the roll starts at the landing; one sample is {1e6 / a.rate:.0f} us)")


if __name__ == "__main__":
    main()
