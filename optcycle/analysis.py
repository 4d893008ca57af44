"""Fixed points, Jacobians (AD and finite differences) and Floquet multipliers of the cycle map.

This is the article's analysis, automated: for *fixed* plate parameters, find the fixed point of the
cycle map by Newton on the simulator, differentiate the map two independent ways (CasADi derivatives
through the shooting transcription with event-time sensitivities, and central finite differences of
the event-located simulator) and compute the multipliers. With event feedback the map is the closed
loop; with integral action it acts on the augmented state ``(s, z)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import Callable

import casadi as ca
import numpy as np

from .cycle import Cycle
from .feedback import FeedbackLaw
from .plates import Plate
from .problem import Problem
from .simulator import CycleRecord, PhaseError, Simulator
from .transcription import Transcription, grids

FD_STEP = np.array([1e-5, 1e-4, 1e-5])
"""Central-difference steps for (theta, dtheta, X): rad, rad/s, m (and for the integrators of theta, X)."""
NEWTON_PENALTY = 1e3
"""Residual returned for a trial point whose cycle cannot go on: pushes Newton away."""


class AnalysisError(RuntimeError):
    """No fixed point found, or the transcription does not close at the simulator's orbit."""


def solve_on_simulator(sim: Simulator, cycle_of: Callable[[np.ndarray], tuple[np.ndarray, Plate]],
                       residual: Callable[[np.ndarray, CycleRecord], np.ndarray], z0: np.ndarray,
                       tol: float = 1e-13) -> tuple[np.ndarray, CycleRecord]:
    """Newton (scipy ``hybr``) on the simulator: unknowns ``z`` give a cycle ``(s, plate)``; ``residual``
    of its record must vanish. The one place optcycle solves equations on simulated cycles."""
    from scipy.optimize import root

    def F(z):
        s, p = cycle_of(z)
        try:
            return residual(z, sim.cycle_map(s, p))
        except PhaseError:
            return np.full(len(z0), NEWTON_PENALTY)

    sol = root(F, np.asarray(z0, float), method="hybr", tol=tol)
    s, p = cycle_of(sol.x)
    try:
        rec = sim.cycle_map(s, p)
    except PhaseError as exc:
        raise AnalysisError(f"no solution near the guess: {exc}") from None
    return sol.x, rec


@dataclass
class FixedPoint:
    s: np.ndarray              # (theta, dtheta, X) at the section
    residual: float            # |P(s) - s| on the solved components
    drift: float               # X_{k+1} - X_k, m (zero when X is part of the fixed point)
    record: CycleRecord


def find_fixed_point(sim: Simulator, p: Plate, guess, law: FeedbackLaw | None = None,
                     tol: float = 1e-13) -> FixedPoint:
    """Fixed point of the (closed-loop, if ``law``) map.

    Open loop the position is neutral, so only ``(theta, dtheta)`` are solved and the drift of ``X`` is
    reported; with a feedback law all three components are (its integrator held at zero)."""
    guess = np.asarray(guess, float)
    n = 3 if law is not None else 2

    def cycle_of(z):
        s = np.concatenate([z, guess[n:]])
        return s, law.plate(s) if law is not None else p

    z, rec = solve_on_simulator(sim, cycle_of, lambda z, r: r.s1[:n] - z, guess[:n], tol)
    s = np.concatenate([z, guess[n:]])
    res = float(np.max(np.abs(rec.s1[:n] - s[:n])))
    if not np.isfinite(res) or res > 1e-8:
        raise AnalysisError(f"no fixed point near the guess (residual {res:.2e})")
    return FixedPoint(s=s, residual=res, drift=float(rec.s1[2] - s[2]), record=rec)


def closed_loop_step(sim: Simulator, x: np.ndarray, law: FeedbackLaw | None, p: Plate) -> np.ndarray:
    """One step of the (augmented) closed-loop map: ``x = (s, z)`` to ``(s_next, z + e)``."""
    x = np.asarray(x, float)
    s = x[:3]
    if law is None:
        return sim.cycle_map(s, p).s1
    z = x[3:]
    s1 = sim.cycle_map(s, law.plate(s, z if z.size else None)).s1
    return np.concatenate([s1, z + law.error(s)])


def fd_jacobian(sim: Simulator, x, p: Plate, law: FeedbackLaw | None = None,
                steps: np.ndarray = FD_STEP) -> np.ndarray:
    """Central finite differences of the (closed-loop, augmented) simulator map at ``x``."""
    x = np.asarray(x, float)
    n = x.size
    h = np.concatenate([steps, steps[law.integral.index] if law is not None and law.integral else []])[:n]
    J = np.zeros((n, n))
    for j in range(n):
        e = np.zeros(n)
        e[j] = h[j]
        J[:, j] = (closed_loop_step(sim, x + e, law, p) - closed_loop_step(sim, x - e, law, p)) / (2 * h[j])
    return J


class ShootingJacobian:
    """AD Jacobians of the cycle map from the shooting transcription, closed at the simulator's orbit."""

    def __init__(self, cycle: Cycle, directions: tuple[str, ...] = ()) -> None:
        self.tr = Transcription(cycle, grids(cycle.problem.discretisation), directions)
        self.fn = self.tr.function()
        gaps = ca.vertcat(self.tr.out["gaps"], self.tr.out["sensitivities"])
        self.gap_jac = ca.Function("gap_jac", [self.tr.s, self.tr.p, self.tr.w], [gaps, ca.jacobian(gaps, self.tr.w)])

    def close(self, rec: CycleRecord, iters: int = 20) -> np.ndarray:
        """Solve the shooting equations at ``(rec.s0, rec.plate)`` by Newton, from the simulator's orbit."""
        s, p = rec.s0, rec.plate.vector()
        w = self.tr.initial_w(rec)
        for _ in range(iters):
            g, J = self.gap_jac(s, p, w)
            g = np.asarray(g).ravel()
            if np.max(np.abs(g)) < 1e-12:
                break
            step = np.linalg.solve(np.asarray(J), g)
            w = w - step
            if np.max(np.abs(step)) < 1e-15 * (1 + np.max(np.abs(w))):
                break
        g = np.asarray(self.gap_jac(s, p, w)[0]).ravel()
        if not np.max(np.abs(g)) < 1e-9:
            raise AnalysisError(f"the shooting equations do not close (|gap| = {np.max(np.abs(g)):.2e})")
        return w

    def evaluate(self, rec: CycleRecord) -> dict[str, np.ndarray]:
        w = self.close(rec)
        out = self.fn(s=rec.s0, p=rec.plate.vector(), w=w)
        return {"w": w, "s_next": np.asarray(out["s_next"]).ravel(), "M": np.asarray(out["M"]),
                "B": np.asarray(out["B"]), "dtau": np.asarray(out["dtau"])}


def multipliers(M: np.ndarray) -> np.ndarray:
    """Eigenvalues sorted by decreasing modulus."""
    ev = np.linalg.eigvals(M)
    return ev[np.argsort(-np.abs(ev), kind="stable")]


def spectral_radius(M: np.ndarray) -> float:
    return float(np.max(np.abs(np.linalg.eigvals(M)))) if np.size(M) else 0.0


def relative_error(A: np.ndarray, B: np.ndarray, scale: np.ndarray | None = None) -> float:
    """``|A - B| / |B|`` (Frobenius), in coordinates scaled by ``diag(scale)`` if given."""
    if scale is not None:
        S = np.diag(scale)
        Si = np.diag(1 / np.asarray(scale))
        A, B = Si @ A @ S, Si @ B @ S
    return float(np.linalg.norm(A - B) / max(np.linalg.norm(B), 1e-300))


@dataclass
class Analysis:
    """The fixed point of given plate parameters and its stability, both Jacobians side by side."""

    problem: Problem
    model: str
    plate: Plate
    fixed_point: FixedPoint
    M_ad: np.ndarray
    M_fd: np.ndarray
    dtau_ds: np.ndarray        # d(t_nmin, t_liftoff, t_flight)/ds

    @cached_property
    def multipliers(self) -> np.ndarray:
        return multipliers(self.M_ad)

    @cached_property
    def fd_multipliers(self) -> np.ndarray:
        return multipliers(self.M_fd)

    @property
    def agreement(self) -> float:
        return relative_error(self.M_ad, self.M_fd, np.array(self.problem.design.scales.vector()))

    @property
    def det_bound(self) -> float:
        """``|cos theta*|`` in ``paper`` (``sqrt|det A|`` of the (theta, dtheta) block in general)."""
        return math.sqrt(abs(np.linalg.det(self.M_ad[:2, :2])))

    @property
    def designed_radius(self) -> float:
        """Spectral radius of the (theta, dtheta) modes (open loop the position mode is neutral)."""
        return spectral_radius(self.M_ad[:2, :2])


def analyze(problem: Problem, model: str | None = None, guess=None) -> Analysis:
    """Fixed point, AD and FD Jacobians and multipliers of the problem's plate parameters (open loop),
    in coordinates relative to the target position."""
    cycle = Cycle(problem, model)
    sim = Simulator(cycle)
    p = cycle.plate(problem.plate.values())
    if guess is None:
        guess = (problem.target.theta, 0.0, 0.0)
    fp = find_fixed_point(sim, p, guess)
    ad = ShootingJacobian(cycle).evaluate(fp.record)
    M_fd = fd_jacobian(sim, fp.s, p)
    return Analysis(problem=problem, model=cycle.model, plate=p, fixed_point=fp, M_ad=ad["M"], M_fd=M_fd,
                    dtau_ds=ad["dtau"][:, :3])


__all__ = ["Analysis", "AnalysisError", "FixedPoint", "ShootingJacobian", "analyze", "closed_loop_step",
           "fd_jacobian", "find_fixed_point", "multipliers", "relative_error", "solve_on_simulator",
           "spectral_radius"]
