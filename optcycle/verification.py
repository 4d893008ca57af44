"""The verdict on a design, from the independent simulator (docs/model.md section 6, "verified").

A stability claim is believed only when the event-located simulator agrees with the NLP: the designed
``s*`` is a fixed point of the simulated map, the simulator's finite-difference monodromy matches the
NLP's, a perturbed start converges at the predicted rate, and every check of the cycle holds
(:mod:`optcycle.checks`). The run from the problem file's initial state is reported beside it.
States are relative to the target position; with integral action the map acts on ``(s, z)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .analysis import fd_jacobian, multipliers, relative_error
from .checks import cycle_checks, failed
from .feedback import FeedbackLaw
from .plates import Plate
from .problem import Problem
from .result import CheckOut, InitialRun, Verification, complex_list
from .simulator import PhaseError, Simulation, Simulator

RESIDUAL_TOL = 1e-8
AGREEMENT_TOL = 1e-5
PERTURB_THETA = math.radians(2.0)
PERTURB_X = 0.002
RATE_TOL = 0.05
NOISE_FLOOR = 1e-7
"""Scaled errors below this are at the simulator's precision and do not measure a rate."""
SETTLED = 1e-3
"""A run has converged when its scaled distance to the fixed point ends below this."""


@dataclass
class Design:
    """What the verifier needs to know of a design (section coordinates relative to the target)."""

    plate: Plate
    s_star: np.ndarray
    law: FeedbackLaw | None
    M_design: np.ndarray          # the map the NLP claims (open loop: the full 3 x 3 M, neutral mode in)
    designed_modes: int           # 2 open loop (theta, dtheta); 3 (+ integrators) with feedback

    @property
    def x_star(self) -> np.ndarray:
        """The fixed point of the (augmented) map: ``s*`` and, with integral action, ``z* = 0``."""
        return np.concatenate([self.s_star, np.zeros(self.law.n_integral if self.law else 0)])


def scales_of(problem: Problem, d: Design) -> np.ndarray:
    """Scaling of the (augmented) state: the problem's scales, the integrators by their states'."""
    sc = np.array(problem.design.scales.vector())
    if d.law is not None and d.law.integral is not None:
        sc = np.concatenate([sc, sc[d.law.integral.index]])
    return sc


def distances(run: Simulation, d: Design, scales: np.ndarray) -> np.ndarray:
    """Scaled distance of each section state (and integrator) of a run to the fixed point."""
    S = run.states
    if d.law is not None and d.law.integral is not None and len(S):
        z = np.cumsum([np.zeros(d.law.n_integral)] + [d.law.error(m) for m in run.measured[:len(S) - 1]], axis=0)
        S = np.hstack([S, z])
    n = d.designed_modes
    return np.array([np.linalg.norm(((x - d.x_star) / scales)[:n]) for x in S])


def verify(problem: Problem, sim: Simulator, d: Design, cycles: int = 30, progress=None,
           initial_run: bool = True) -> Verification:
    """The verdict. ``initial_run=False`` skips the run from the problem file's initial state: it decides
    nothing (its outcome is a warning, for the convergence figure) and a range map's targets are mostly far
    from that state; the result records that it was skipped."""
    failures: list[str] = []
    scales = scales_of(problem, d)
    n = d.designed_modes
    try:
        rec = sim.cycle_map(d.s_star, d.law.plate(d.s_star) if d.law else d.plate)
    except PhaseError as exc:
        return Verification(passed=False, failures=[f"the designed orbit cannot be simulated: {exc}"])
    residual = float(np.max(np.abs(rec.s1 - d.s_star)))
    if residual > RESIDUAL_TOL:
        failures.append(f"fixed-point residual {residual:.2e} > {RESIDUAL_TOL:g}")
    try:
        M_fd = fd_jacobian(sim, d.x_star, d.plate, d.law)
    except PhaseError as exc:
        return Verification(passed=False, fixed_point_residual=residual,
                            failures=[f"finite differences left the orbit's phases: {exc}"])
    agreement = relative_error(d.M_design, M_fd, scales)
    if agreement > AGREEMENT_TOL:
        failures.append(f"NLP and simulator monodromies differ by {agreement:.2e} > {AGREEMENT_TOL:g}")
    rho_fd = float(np.max(np.abs(multipliers(M_fd[:n, :n]))))
    if rho_fd >= 1:
        failures.append(f"the simulator's spectral radius {rho_fd:.4g} >= 1")

    # perturbed start, judged against its own linearisation M^k delta over the same cycles
    delta = np.array([PERTURB_THETA, 0.0, PERTURB_X if d.law is not None else 0.0])
    run = sim.run(d.s_star + delta, d.plate, cycles, feedback=d.law, progress=progress)
    errs = distances(run, d, scales)
    pred, x = [], np.concatenate([delta, np.zeros(d.x_star.size - 3)])
    for _ in range(errs.size):
        pred.append(np.linalg.norm((x / scales)[:n]))
        x = d.M_design @ x
    window = _window(errs)
    rate, predicted = _rate(errs, window), _rate(np.array(pred), window)
    converged = (run.stopped is None and errs[-1] < errs[0] and rate < 1
                 and rate <= max(predicted, rho_fd) + RATE_TOL)
    if run.stopped:
        failures.append(f"the perturbed start did not survive: {run.stopped}")
    elif not converged:
        failures.append(f"the perturbed start converges at {rate:.4g} per cycle, predicted {predicted:.4g} "
                        f"(linearisation over the same cycles; spectral radius {rho_fd:.4g})")
    excursion = run.excursion
    if excursion > problem.limits.stroke * (1 + 1e-9):
        failures.append(f"the stage moves {excursion:.4g} m from where it started over the perturbed transient, "
                        f"beyond limits.stroke = {problem.limits.stroke:g} m")
    transient = [(k + 1, c) for k, r in enumerate(run.records) for c in failed(cycle_checks(r, problem))]
    checks = cycle_checks(rec, problem)
    failures += [f"the designed cycle: {c.text()}" for c in failed(checks)]
    warnings = []
    if transient:
        k, c = transient[0]
        warnings.append(f"perturbed start, {len({k for k, _ in transient})} cycle(s) violate a check, first "
                        f"cycle {k}: {c.text()}")
    initial = _initial_run(problem, sim, d, cycles, scales) if initial_run else None
    if initial is not None and not initial.reaches:
        where = (f"it ends at theta {math.degrees(initial.final_state[0]):.3g} deg, X {1e3 * initial.final_state[2]:.4g} mm, "
                 "not closing in" if initial.final_state else "no cycle completed")
        warnings.append("start-up: the disk does not get from the problem's initial state (initial:) to the designed "
                        + (f"cycle: the run stops in {initial.stopped}" if initial.stopped else
                           f"cycle within {initial.cycles} cycles ({where})"))
    q = rec.quantities
    return Verification(
        passed=not failures, fixed_point_residual=residual, fd_multipliers=complex_list(multipliers(M_fd)),
        fd_monodromy=M_fd.tolist(), monodromy_agreement=agreement, converged=bool(converged),
        observed_rate=_finite(rate), predicted_rate=_finite(predicted), perturbation=delta.tolist(),
        min_normal_force=q["min_normal_force"], max_friction_ratio=q["max_friction_ratio"],
        slip_window_s=q["slip_window_s"], min_clearance=q["min_clearance"], apex=q["apex"],
        liftoff_gap_accel=q["liftoff_gap_accel"], drift=float(rec.s1[2] - d.s_star[2]), plate_travel=rec.travel,
        stage_excursion=excursion, failures=failures,
        warnings=warnings, initial=initial, checks=[CheckOut(name=c.name, what=c.what, value=c.value, sense=c.sense, limit=c.limit,
                                            unit=c.unit, key=c.key, ok=c.ok, binding=c.binding()) for c in checks])


def _initial_run(problem: Problem, sim: Simulator, d: Design, cycles: int, scales: np.ndarray) -> InitialRun:
    """What the run from the problem file's initial state does (the convergence figure shows it): whether it
    settles, and whether it reaches the cycle at all (settled, or closing in when the cycles end: a slow loop
    on purpose, :func:`_closing_in`)."""
    s0 = np.array(problem.initial.vector()) - np.array([0.0, 0.0, problem.target.X])
    run = sim.run(s0, d.plate, cycles, feedback=d.law)
    errs = distances(run, d, scales)
    S = run.states
    final = (S[-1] + np.array([0.0, 0.0, problem.target.X])).tolist() if len(S) else []
    dist = float(errs[-1]) if errs.size and np.isfinite(errs[-1]) else None
    settled = run.stopped is None and dist is not None and dist < SETTLED
    reaches = settled or (run.stopped is None and dist is not None and _closing_in(errs))
    return InitialRun(converged=settled, cycles=len(run.records), stopped=run.stopped, final_state=final,
                      final_distance=dist, reaches=bool(reaches))


REACHED = 1e-2
"""A run that has not settled still reaches the cycle when it has come this close, relative to its farthest point,
and its last quarter stays below the quarter before."""


def _closing_in(errs: np.ndarray) -> bool:
    """Whether a run that has not settled is on its way: ``REACHED`` of its largest distance at its end, and still
    shrinking quarter by quarter (a slowly turning pair of multipliers makes the last few cycles' envelope a poor
    judge: 0.92 per cycle with a 90-cycle period)."""
    e = np.asarray(errs, float)
    q = len(e) // 4
    if q < 2 or not np.all(np.isfinite(e)):
        return False
    return bool(e[-1] < REACHED * np.max(e) and np.max(e[-q:]) < np.max(e[-2 * q:-q]))


def _finite(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


LONG_WINDOW = 20
"""A run above the noise floor for at least this many cycles is judged on its second half: a slow,
non-normal loop (a robust design's, on purpose) first grows before it decays at its asymptotic rate."""


def _window(errs: np.ndarray) -> np.ndarray:
    """Cycles that measure a rate: after the first (transients), above the simulator's noise floor; of a long
    such run, its second half."""
    k = np.arange(errs.size)
    w = (errs > NOISE_FLOOR) & (k >= 1) & np.isfinite(errs)
    idx = np.nonzero(w)[0]
    if idx.size >= LONG_WINDOW:
        w &= k >= idx[idx.size // 2]
    return w


def _rate(errs: np.ndarray, window: np.ndarray) -> float:
    """Contraction per cycle: log-linear fit of ``errs`` over ``window``; with fewer than two cycles there,
    the first step's contraction."""
    errs = np.asarray(errs, float)
    if not np.all(np.isfinite(errs)) or errs.size < 3:
        return float("inf")
    k = np.arange(errs.size)
    if window.sum() < 2:
        return float(max(errs[1], NOISE_FLOOR * 1e-3) / errs[0])
    slope = np.polyfit(k[window], np.log(np.maximum(errs[window], 1e-300)), 1)[0]
    return float(np.exp(slope))


__all__ = ["AGREEMENT_TOL", "Design", "RESIDUAL_TOL", "distances", "scales_of", "verify"]
