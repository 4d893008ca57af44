"""The basin of a designed cycle (docs/model.md section 8): starts offset from the fixed point in (theta, dtheta),
nominal model, no noise, each run long enough for the designed loop to settle, and each classed by how it ends
(the robustness figure's basin panel)."""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from .montecarlo import MC_ATOL, MC_RTOL, MC_SAMPLES
from .result import Result

BASIN_SETTLE = 1e-2
"""A basin start has settled when its error in scaled coordinates (``design.scales``) is below this."""
BASIN_CAP = 150
"""The most cycles a basin start runs (the Monte-Carlo's own length)."""
BASIN_CLASSES = ("converged", "converged, slipped on the way", "converging (contracting, not yet settled)",
                 "did not settle", "fell (the disk dropped)")
"""The outcomes :func:`basin` codes 0 .. 4."""


def basin_cycles(result: Result, offsets_deg: Sequence[float], offsets_degps: Sequence[float],
                 settle: float = BASIN_SETTLE, cap: int = BASIN_CAP) -> int:
    """Cycles a basin grid runs: enough for the designed loop to settle every start of the grid.

    The designed map's linearisation (``result.monodromy``, integral states from zero) predicts each start's
    error ``M^k (d0, 0)`` (scaled by ``design.scales``); it falls like ``rho^k`` at the spectral radius, after
    the transient growth a non-normal loop shows first. The grid runs a quarter more than the last cycle any
    start's prediction is above ``settle`` (margin for the nonlinearity far out): at least 12, at most ``cap``
    (also when the prediction has not settled by then)."""
    M = np.array(result.monodromy, float)
    scales = np.array(result.problem.design.scales.vector())
    n = 2 if result.feedback_law() is None else 3
    D = np.zeros((len(M), len(offsets_deg) * len(offsets_degps)))
    D[:2] = np.radians([[a for b in offsets_degps for a in offsets_deg], [b for b in offsets_degps for _ in offsets_deg]])
    last = 0
    for k in range(1, cap + 1):
        D = M @ D
        if np.any(np.linalg.norm(D[:n] / scales[:n, None], axis=0) > settle):
            last = k
    return int(min(cap, max(12, math.ceil(1.25 * last))))


def contracting(errors: np.ndarray, rho: float, window: int = 8) -> bool:
    """Whether an error sequence still shrinks at about the designed rate ``rho`` at its end: over its last
    ``window`` cycles its envelope (the largest of 4 consecutive errors, so that oscillating modes count by
    their size) falls at least at ``(1 + rho) / 2`` per cycle."""
    e = np.asarray(errors, float)
    if len(e) < window + 4 or not 0 < rho < 1:
        return False
    late, early = np.max(e[-4:]), np.max(e[-window - 4:-window])
    return bool(early > 0 and (late / early) ** (1.0 / window) <= 0.5 * (1.0 + rho))


def basin(result: Result, offsets_deg: Sequence[float], offsets_degps: Sequence[float], cycles: int | None = None,
          settle: float = BASIN_SETTLE) -> np.ndarray:
    """Outcome of starts offset from the fixed point in (theta, dtheta), nominal model, no noise, each run
    ``cycles`` cycles (default :func:`basin_cycles`: long enough for the designed rate to settle it): 0
    converged (scaled error below ``settle``), 1 converged but slipped on the way, 2 converging (above
    ``settle`` but still contracting at about the designed rate, :func:`contracting`), 3 did not settle,
    4 fell (the disk dropped). Shape (len(dtheta), len(theta)); codes name :data:`BASIN_CLASSES`."""
    from .cycle import Cycle
    from .simulator import Simulator

    if cycles is None:
        cycles = basin_cycles(result, offsets_deg, offsets_degps, settle)
    sim = Simulator(Cycle(result.problem, result.model), rtol=MC_RTOL, atol=MC_ATOL, samples=MC_SAMPLES)
    law, plate, s_star = result.feedback_law(), result.plate_params(), result.s_star_rel()
    scales = np.array(result.problem.design.scales.vector())
    n = 2 if law is None else 3
    rho = float(result.spectral_radius)
    out = np.zeros((len(offsets_degps), len(offsets_deg)), int)
    for i, dw in enumerate(offsets_degps):
        for j, dth in enumerate(offsets_deg):
            run = sim.run(s_star + [math.radians(dth), math.radians(dw), 0.0], plate, cycles, feedback=law)
            if run.stopped:
                out[i, j] = 4
                continue
            err = np.linalg.norm(((run.states - s_star) / scales)[:, :n], axis=1)
            slipped = any(r.max_friction_ratio > result.problem.object.mu for r in run.records)
            if err[-1] <= settle:
                out[i, j] = 1 if slipped else 0
            else:
                out[i, j] = 2 if contracting(err, rho) else 3
    return out


__all__ = ["BASIN_CAP", "BASIN_CLASSES", "BASIN_SETTLE", "basin", "basin_cycles", "contracting"]
