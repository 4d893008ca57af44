"""Fixed points, Jacobians (AD and finite differences) and Floquet multipliers of the cycle map.

This is the article's analysis, automated: for *fixed* plate parameters, find the fixed point of
the cycle map by Newton on the simulator, differentiate the map two independent ways (CasADi
derivatives through the shooting transcription with event-time sensitivities, and central finite
differences of the event-located simulator) and compute the multipliers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import casadi as ca
import numpy as np
from scipy.optimize import root

from .cycle import Cycle, FeedbackLaw, Plate
from .problem import Problem
from .simulate import CycleRecord, PhaseError, Simulator
from .transcription import Grid, Transcription

FD_STEP = np.array([1e-5, 1e-4, 1e-5])
"""Central-difference steps for (theta, dtheta, X): rad, rad/s, m."""


class AnalysisError(RuntimeError):
    """No fixed point found, or the transcription does not close at the simulator's orbit."""


@dataclass
class FixedPoint:
    s: np.ndarray              # (theta, dtheta, X) at the section
    residual: float            # |P(s) - s| on the solved components
    drift: float               # X_{k+1} - X_k, m (zero when X is part of the fixed point)
    record: CycleRecord


def closed_loop_map(sim: Simulator, s, law: FeedbackLaw | None, p: Plate) -> CycleRecord:
    return sim.cycle_map(s, law.plate(s) if law is not None else p)


def find_fixed_point(sim: Simulator, p: Plate, guess, law: FeedbackLaw | None = None,
                     tol: float = 1e-13) -> FixedPoint:
    """Newton (scipy ``hybr``) on the simulator's map.

    Open loop the position is neutral, so only ``(theta, dtheta)`` are solved and the drift of
    ``X`` is reported; with a feedback law all three components are.
    """
    guess = np.asarray(guess, float)
    n = 3 if law is not None else 2

    def F(z):
        s = np.concatenate([z, guess[n:]])
        try:
            return closed_loop_map(sim, s, law, p).s1[:n] - z
        except PhaseError:        # a trial point whose cycle cannot go on: push Newton away
            return np.full(n, 1e3)

    sol = root(F, guess[:n], method="hybr", tol=tol)
    s = np.concatenate([sol.x, guess[n:]])
    try:
        rec = closed_loop_map(sim, s, law, p)
    except PhaseError as exc:
        raise AnalysisError(f"no fixed point near the guess: {exc}") from None
    res = float(np.max(np.abs(rec.s1[:n] - s[:n])))
    if not np.isfinite(res) or res > 1e-8:
        raise AnalysisError(f"no fixed point near the guess (residual {res:.2e}; {sol.message})")
    return FixedPoint(s=s, residual=res, drift=float(rec.s1[2] - s[2]), record=rec)


def fd_jacobian(sim: Simulator, s, p: Plate, law: FeedbackLaw | None = None,
                steps: np.ndarray = FD_STEP) -> np.ndarray:
    """Central finite differences of the (closed-loop, if ``law``) simulator map, 3 x 3."""
    s = np.asarray(s, float)
    J = np.zeros((3, 3))
    for j in range(3):
        e = np.zeros(3)
        e[j] = steps[j]
        J[:, j] = (closed_loop_map(sim, s + e, law, p).s1 - closed_loop_map(sim, s - e, law, p).s1) / (2 * steps[j])
    return J


class ShootingJacobian:
    """AD Jacobians of the cycle map from the shooting transcription, closed at the simulator's orbit."""

    def __init__(self, cycle: Cycle, grid: Grid | None = None) -> None:
        d = cycle.problem.discretisation
        self.tr = Transcription(cycle, grid or Grid(d.roll, d.hop))
        self.fn = self.tr.function()
        self.gap_jac = ca.Function("gap_jac", [self.tr.s, self.tr.p, self.tr.w],
                                   [self.tr.gaps, ca.jacobian(self.tr.gaps, self.tr.w)])

    def close(self, rec: CycleRecord, iters: int = 20) -> np.ndarray:
        """Solve the shooting equations at ``(rec.s0, rec.plate)`` by Newton, from the simulator's orbit."""
        s, p = rec.s0, np.array(rec.plate, float)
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
        _, s_next, M, B, dtau = self.fn(rec.s0, np.array(rec.plate, float), w)
        return {"w": w, "s_next": np.asarray(s_next).ravel(), "M": np.asarray(M), "B": np.asarray(B),
                "dtau": np.asarray(dtau)}


def multipliers(M: np.ndarray) -> np.ndarray:
    """Eigenvalues sorted by decreasing modulus."""
    ev = np.linalg.eigvals(M)
    return ev[np.argsort(-np.abs(ev), kind="stable")]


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
    dtau_ds: np.ndarray        # d(t_liftoff, t_flight)/ds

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


def analyze(problem: Problem, model: str | None = None, guess=None) -> Analysis:
    """Fixed point, AD and FD Jacobians and multipliers of the problem's plate parameters (open loop)."""
    cycle = Cycle(problem, model)
    sim = Simulator(cycle)
    p = Plate(*problem.plate.values())
    if guess is None:
        guess = (problem.target.theta, 0.0, problem.target.X)
    fp = find_fixed_point(sim, p, guess)
    ad = ShootingJacobian(cycle).evaluate(fp.record)
    M_fd = fd_jacobian(sim, fp.s, p)
    return Analysis(problem=problem, model=cycle.model, plate=p, fixed_point=fp, M_ad=ad["M"], M_fd=M_fd,
                    dtau_ds=ad["dtau"][:, :3])
