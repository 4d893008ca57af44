"""The verdict on a design, from the independent simulator (MODEL.md section 6, "verified").

A stability claim is believed only when the event-located simulator agrees with the NLP: the
designed ``s*`` is a fixed point of the simulated map, the simulator's finite-difference monodromy
matches the NLP's, a perturbed start converges at the predicted rate, and the physics holds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .analysis import fd_jacobian, multipliers, relative_error
from .cycle import FeedbackLaw, Plate, plate_peaks
from .problem import Problem
from .result import Verification, complex_list
from .simulate import PhaseError, Simulator

RESIDUAL_TOL = 1e-8
AGREEMENT_TOL = 1e-5
PERTURB_THETA = math.radians(2.0)
PERTURB_X = 0.002
RATE_TOL = 0.05
NOISE_FLOOR = 1e-7
"""Scaled errors below this are at the simulator's precision and do not measure a rate."""


@dataclass
class Design:
    """What the verifier needs to know of a design."""

    plate: Plate
    s_star: np.ndarray
    law: FeedbackLaw | None
    M_design: np.ndarray          # 3 x 3 map the NLP claims (open loop: the full M, neutral mode in)
    designed_modes: int           # 2 open loop (theta, dtheta), 3 with feedback


def verify(problem: Problem, sim: Simulator, d: Design, cycles: int = 30,
           progress=None) -> Verification:
    failures: list[str] = []
    scales = np.array(problem.design.scales.vector())
    n = d.designed_modes
    try:
        rec = sim.cycle_map(d.s_star, d.law.plate(d.s_star) if d.law else d.plate)
    except PhaseError as exc:
        return _failed(f"the designed orbit cannot be simulated: {exc}")
    residual = float(np.max(np.abs(rec.s1 - d.s_star)))
    if residual > RESIDUAL_TOL:
        failures.append(f"fixed-point residual {residual:.2e} > {RESIDUAL_TOL:g}")
    try:
        M_fd = fd_jacobian(sim, d.s_star, d.plate, d.law)
    except PhaseError as exc:
        return _failed(f"finite differences left the orbit's phases: {exc}")
    agreement = relative_error(d.M_design, M_fd, scales)
    if agreement > AGREEMENT_TOL:
        failures.append(f"NLP and simulator monodromies differ by {agreement:.2e} > {AGREEMENT_TOL:g}")
    ev_fd = multipliers(M_fd[:n, :n])
    rho_fd = float(np.max(np.abs(ev_fd)))
    if rho_fd >= 1:
        failures.append(f"the simulator's spectral radius {rho_fd:.4g} >= 1")

    # perturbed start
    delta = np.array([PERTURB_THETA, 0.0, PERTURB_X if n == 3 else 0.0])
    run = sim.run(d.s_star + delta, d.plate, cycles, feedback=d.law, progress=progress)
    errs = np.array([np.linalg.norm(((s - d.s_star) / scales)[:n]) for s in run.states])
    # the linear prediction of the same start: M^k delta (non-normal and merged-multiplier transients
    # included), fitted over the same cycles as the observation
    pred, x = [], delta.copy()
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
    viol = [v for r in run.records for v in r.violations]

    physics = []
    if rec.min_normal_force < 0:
        physics.append(f"negative normal force ({rec.min_normal_force:.3g} N)")
    if rec.max_friction_ratio > problem.object.mu:
        physics.append(f"slip: |f|/N = {rec.max_friction_ratio:.3g} > mu = {problem.object.mu:g}")
    if rec.min_clearance < -1e-9:
        physics.append(f"the disk meets the plate in flight ({rec.min_clearance:.3g} m)")
    if rec.liftoff_gap_accel < -1e-9:
        physics.append(f"re-contact after lift-off (gap'' = {rec.liftoff_gap_accel:.3g} m/s^2)")
    lim = problem.limits
    if rec.apex > lim.apex * (1 + 1e-6):
        physics.append(f"apex {rec.apex:.3g} m above the limit {lim.apex:g} m")
    for name, value in plate_peaks(d.plate, rec.dt3, rec.dx3).items():
        limit = lim.speed if name.endswith("speed") else lim.accel
        if value > limit * (1 + 1e-6):
            physics.append(f"plate {name.replace('_', ' ')} {value:.4g} above the limit {limit:g}")
    strokes = {"dx1": d.plate.dx1, "dx2": d.plate.dx2, "dx3": rec.dx3}
    for name, value in strokes.items():
        if abs(value) > lim.stroke * (1 + 1e-6):
            physics.append(f"plate stroke {name} = {value:.4g} m beyond the limit {lim.stroke:g} m")
    failures += physics
    warnings = [f"perturbed start, {len(viol)} cycle(s): {viol[0]}"] if viol else []
    return Verification(
        passed=not failures, fixed_point_residual=residual, fd_multipliers=complex_list(multipliers(M_fd)),
        fd_monodromy=M_fd.tolist(), monodromy_agreement=agreement, converged=bool(converged),
        observed_rate=rate, predicted_rate=predicted, perturbation=delta.tolist(), min_normal_force=rec.min_normal_force,
        max_friction_ratio=rec.max_friction_ratio, slip_window_s=rec.slip_window_s,
        min_clearance=rec.min_clearance, apex=rec.apex, liftoff_gap_accel=rec.liftoff_gap_accel,
        drift=float(rec.s1[2] - d.s_star[2]), failures=failures, warnings=warnings)


def _window(errs: np.ndarray) -> np.ndarray:
    """Cycles that measure a rate: after the first (transients), above the simulator's noise floor."""
    k = np.arange(errs.size)
    return (errs > NOISE_FLOOR) & (k >= 1) & np.isfinite(errs)


def _rate(errs: np.ndarray, window: np.ndarray) -> float:
    """Contraction per cycle: log-linear fit of ``errs`` over ``window``; with fewer than two
    cycles there, the first step's contraction."""
    errs = np.asarray(errs, float)
    if not np.all(np.isfinite(errs)) or errs.size < 3:
        return float("inf")
    k = np.arange(errs.size)
    if window.sum() < 2:
        return float(max(errs[1], NOISE_FLOOR * 1e-3) / errs[0])
    slope = np.polyfit(k[window], np.log(np.maximum(errs[window], 1e-300)), 1)[0]
    return float(np.exp(slope))


def _failed(msg: str) -> Verification:
    nan = float("nan")
    return Verification(passed=False, fixed_point_residual=nan, fd_multipliers=[], fd_monodromy=[],
                        monodromy_agreement=nan, converged=False, observed_rate=nan, perturbation=[],
                        min_normal_force=nan, max_friction_ratio=nan, slip_window_s=nan, min_clearance=nan,
                        apex=nan, liftoff_gap_accel=nan, drift=nan, failures=[msg])
