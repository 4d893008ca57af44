"""Gains that filter the noise (docs/model.md sections 8, 9): ``K`` and ``K_i`` designed together, by IPOPT, on the
augmented map ``(s, z)`` of every scenario copy of a robust plate motion.

Each copy ``j`` contributes its linear data at its own orbit: ``A_j = dP/ds`` and ``B_j = dP/dp`` (the design
NLP's derivatives), how timing jitter moves the state (``B_jit``), and, for every quantity a limit bounds (the
friction ratios, the plate's peaks, the apex), its value on the orbit and how it moves with the state, the
corrections and the jitter (:class:`Rows`: finite differences of the simulator). With the measured state
``m = s + n`` (noise covariance ``N``) and jitter ``d`` (covariance ``J``) the error ``x = (s - s*, z)`` obeys

    x+ = A_cl x + G_n n + G_j d,    A_cl = [[A + B K, B K_i], [C, I]],  G_n = [[B K], [C]],  G_j = [[B_jit], [0]]

and its steady-state covariance solves the discrete Lyapunov equation ``P = A_cl P A_cl^T + W``. The NLP:

- variables: the gains (scaled by their bound ``max_correction / scale``, so ``|y| <= 1`` is the gain bound)
  and one elastic slack per chance constraint;
- cost: per copy the variances of ``theta``, ``X`` and the friction ratios over their typical sizes, from
  ``P`` (what the Monte-Carlo measures) plus ``beta`` times the same from ``S``, the solution of the
  Lyapunov equation of the loop slowed by ``rho_max`` (``S = (A_cl/rho) S (A_cl/rho)^T + W + eps``): ``S``
  grows without bound as any copy's radius approaches ``rho_max`` and does not exist beyond it, so it is a
  barrier that certifies every radius below ``rho_max`` at every iterate (points beyond it evaluate to NaN,
  and IPOPT cuts its step back);
- chance constraints: each limited quantity's value plus three predicted standard deviations within its
  limit, in every copy (elastic: a slack with an exact L1 penalty, so a set that cannot be held in full
  gives the design that breaks it least, and says which row and by how much).

The Lyapunov equations are solved in closed form (``vec P = (I - A (x) A)^-1 vec W``, the 5 x 5 maps make
that a 25 x 25 solve), so the NLP is posed in the gains alone and every iterate is a stable design. First
derivatives are exact (complex step), second derivatives central differences of them. The result is
deterministic: the same data give the same gains to the last digit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence

import casadi as ca
import numpy as np

from ..progress import ipopt_options as ipopt_progress
from .numeric import NumericFunction

SIZES = {"theta": math.radians(0.7), "X": 0.003, "ratio": 0.03}
"""Typical sizes the variances are measured in: rad, m, and the friction ratio."""
FRICTION_ROWS = ("roll_friction_ratio", "hop_friction_ratio")
"""The rows whose variances enter the cost (the rest are held by chance constraints only)."""
BETA = 0.1
"""Weight of the barrier's variances (the loop slowed by ``rho_max``) beside the true ones."""
EPS = 1e-3
"""The barrier's Lyapunov equation adds ``EPS`` times the squared typical state sizes (a positive definite
right-hand side, so that its solution exists exactly when the slowed loop is stable)."""
MU_BOUND = 1e-3
"""Weight of the barrier (log tr S) beside the bound in the certifying phase."""
CERTIFY = 0.97
"""The certifying phase lowers the bound to this fraction of ``rho_max``, not further."""
W_ELASTIC = 100.0
"""Penalty per unit of a chance constraint's violation (relative to its limit)."""
STARTUP_WEIGHT = 0.1
"""The start-up's weight beside the steady-state variances (its summed squared errors over the transient's
cycles, times this). Measured (2026-12-17, the joint NLP, shipped sets): 1.0 gave rigid 10 deg 0.63 deg median
theta error (goal missed) and paper 10 deg 0.49 deg; 0.1 gave 0.45 and 0.38 deg, every run surviving."""
SIGMAS = 3.0
"""Chance constraints: mean plus this many predicted standard deviations within the limit."""
STEP = 1e-30
"""The complex step."""
PRINT = 0
"""IPOPT's print level for the gain NLP."""
TYPICAL_MIN = 0.05
"""The gains are scaled by the start's own sizes, not below this fraction of their bound."""


@dataclass
class Rows:
    """Quantities a limit bounds, at a copy's orbit: ``value + Rs ds + Rp dp + Rj dt`` near it (SI units)."""

    names: list[str]               # quantity names (CycleRecord.quantities keys)
    keys: list[str]                # the problem-file key of each limit
    values: np.ndarray             # (m,) on the orbit
    limits: np.ndarray             # (m,)
    Rs: np.ndarray                 # (m, 3)  per state
    Rp: np.ndarray                 # (m, nfb) per corrected parameter
    Rj: np.ndarray                 # (m, nj)  per jittered duration

    def pick(self, names: Sequence[str]) -> np.ndarray:
        return np.array([self.names.index(n) for n in names if n in self.names], int)


@dataclass
class CopyLin:
    """One copy's linear data at its orbit (SI units, radians)."""

    A: np.ndarray                  # 3 x 3
    B: np.ndarray                  # 3 x nfb
    B_jit: np.ndarray              # 3 x nj
    rows: Rows
    name: str = ""
    ds0: np.ndarray | None = None  # (3,) the nominal fixed point less this copy's: where a run on it starts
    dq: np.ndarray | None = None   # (nfb,) this copy's corrected parameters less the nominal ones


@dataclass
class GainProblem:
    copies: list[CopyLin]
    sigma_noise: np.ndarray        # (3,) 1 sigma of the measured theta, dtheta, X
    sigma_jitter: np.ndarray       # (nj,)
    err_idx: list[int]
    scales: np.ndarray             # (3,) the problem's design.scales (the gains' scale)
    kmax: float                    # |K_ij| scale_j <= kmax
    rho_max: float                 # every copy's closed-loop radius certified below this
    w_gain: float = 1e-6
    sizes: dict[str, float] = field(default_factory=lambda: dict(SIZES))
    chance: bool = True
    transient: int = 0             # the start-up's weight: its summed squared errors over this many cycles
    cycles: int = 0                # the Monte-Carlo's cycles: its window is cycles transient..cycles-1 (0: none)
    weights: list[float] | None = None       # each copy's share of the cost (:func:`.scenarios.weights`); None: alike

    @property
    def shares(self) -> list[float]:
        """Each copy's share of the cost (summing to 1)."""
        n = len(self.copies)
        return list(self.weights) if self.weights is not None else [1.0 / n] * n

    @property
    def nfb(self) -> int:
        return self.copies[0].B.shape[1]

    @property
    def scale(self) -> np.ndarray:
        """The gains' scale: ``K`` and ``K_i`` (column-major) = ``y * scale``, ``|y| <= 1`` the gain bound."""
        sc = np.asarray(self.scales, float)
        return np.concatenate([np.repeat(self.kmax / sc, self.nfb), np.repeat(self.kmax / sc[self.err_idx], self.nfb)])

    def pack(self, K: np.ndarray, Ki: np.ndarray) -> np.ndarray:
        return np.concatenate([np.asarray(K).ravel(order="F"), np.asarray(Ki).ravel(order="F")]) / self.scale

    def unpack(self, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        k = np.asarray(y) * self.scale
        nfb, ne = self.nfb, len(self.err_idx)
        return k[:3 * nfb].reshape((nfb, 3), order="F"), k[3 * nfb:].reshape((nfb, ne), order="F")


def selector(err_idx: list[int]) -> np.ndarray:
    """The rows of the section state whose errors the integrators sum."""
    Csel = np.zeros((len(err_idx), 3))
    Csel[np.arange(len(err_idx)), err_idx] = 1.0
    return Csel


def closed_map(A: np.ndarray, B: np.ndarray, K: np.ndarray, Ki: np.ndarray | None, err_idx: list[int]) -> np.ndarray:
    """The (augmented) closed-loop monodromy, numbers (:func:`.builders.closed_loop` is the NLP's expression)."""
    if Ki is None:
        return A + B @ K
    return np.block([[A + B @ K, B @ Ki], [selector(err_idx), np.eye(len(err_idx))]])


def lyapunov(A: np.ndarray, Q: np.ndarray) -> np.ndarray:
    """``P = A P A^T + Q`` for a stack of small maps (``A``: (..., n, n)), by the Kronecker form; NaN where a
    map has a pair of multipliers whose product is 1 (a mode on the unit circle: no solution)."""
    n = A.shape[-1]
    Q = np.broadcast_to(Q, np.broadcast_shapes(A.shape, Q.shape))
    kron = np.einsum("...ij,...kl->...ikjl", A, A).reshape(*A.shape[:-2], n * n, n * n)
    lhs, rhs = np.eye(n * n) - kron, Q.reshape(*Q.shape[:-2], n * n, 1)
    try:
        vec = np.linalg.solve(lhs, rhs)
    except np.linalg.LinAlgError:                       # one singular map in the stack: solve them one by one
        flat_l, flat_r = lhs.reshape(-1, n * n, n * n), rhs.reshape(-1, n * n, 1)
        vec = np.full(flat_r.shape, np.nan, dtype=np.result_type(lhs, rhs))
        for i in range(flat_l.shape[0]):
            try:
                vec[i] = np.linalg.solve(flat_l[i], flat_r[i])
            except np.linalg.LinAlgError:
                pass
    return vec.reshape(Q.shape)


class _Batch:
    """The NLP's functions of a batch of gain vectors (real, or complex for the complex step), all copies at
    once. ``values(Y)`` gives the cost ``(b,)`` and the chance constraints ``(b, ng)`` (without slacks)."""

    def __init__(self, gp: GainProblem, certify: bool = False) -> None:
        self.gp = gp
        self.certify = certify                 # the certifying phase: the bound is the last variable, minimised
        c = gp.copies
        self.A = np.stack([x.A for x in c])
        self.B = np.stack([x.B for x in c])
        self.Bj = np.stack([x.B_jit for x in c])
        self.ne = len(gp.err_idx)
        self.C = selector(gp.err_idx)
        self.Sv, self.Sj = np.diag(np.asarray(gp.sigma_noise, float) ** 2), np.diag(np.asarray(gp.sigma_jitter, float) ** 2)
        typ = np.concatenate([gp.scales, np.asarray(gp.scales)[gp.err_idx]])
        self.E = EPS * np.diag(typ ** 2)
        self.fric = [x.rows.pick(FRICTION_ROWS) for x in c]
        self.ng = sum(len(x.rows.names) for x in c) if gp.chance and not certify else 0

    def loops(self, Y: np.ndarray):
        """Per batch row and copy: the closed loop, the noise's and the jitter's covariance in it, the gains."""
        gp, ne = self.gp, self.ne
        b, nc = Y.shape[0], len(gp.copies)
        Ks = [gp.unpack(y) for y in Y]
        K = np.stack([k for k, _ in Ks])[:, None]                    # (b, 1, nfb, 3)
        Ki = np.stack([k for _, k in Ks])[:, None]                   # (b, 1, nfb, ne)
        A, B = self.A[None], self.B[None]
        top = np.concatenate([A + B @ K, B @ Ki], axis=-1)
        bottom = np.broadcast_to(np.concatenate([self.C, np.eye(ne)], axis=1), (b, nc, ne, 3 + ne))
        Acl = np.concatenate([top, bottom.astype(top.dtype)], axis=-2)
        Gv = np.concatenate([B @ K, np.broadcast_to(self.C, (b, nc, ne, 3)).astype(top.dtype)], axis=-2)
        Gj = np.concatenate([self.Bj, np.zeros((nc, ne, self.Bj.shape[-1]))], axis=-2)[None]
        W = Gv @ self.Sv @ np.swapaxes(Gv, -1, -2) + Gj @ self.Sj @ np.swapaxes(Gj, -1, -2)
        return Acl, W, K, Ki

    def startup(self, j: int, Acl: np.ndarray, K: np.ndarray, Ki: np.ndarray,
                weights: tuple[float, float] | None = None) -> tuple[np.ndarray, np.ndarray]:
        """The start-up on copy ``j``: a run starts at the nominal fixed point with the integrators at zero, while
        this copy holds its target with ``K_i z* = dq + K ds0``; the summed squared errors of theta and X
        (``weights``: per unit of each; default over their typical sizes) of ``x_k = A_cl^k x_0``,
        ``x_0 = (ds0, -z*)``, are ``x_0^T X x_0`` with the observability Gramian ``X = A_cl^T X A_cl + Q``. Returns
        that sum over every cycle and over the Monte-Carlo's window (``x_T^T X x_T``, ``T`` its transient: the
        cycles from ``T`` on; beyond the window's end the sum is ``radius^(2 (cycles - T))`` smaller)."""
        c, sz = self.gp.copies[j], self.gp.sizes
        r = c.dq[None, :, None] + K @ c.ds0[None, :, None]                        # (b, nfb, 1)
        KiT = np.swapaxes(Ki, -1, -2)
        try:
            z = np.linalg.solve(KiT @ Ki, KiT @ r)                                # least squares, analytic
        except np.linalg.LinAlgError:                   # integral gains that cannot hold the target: no start-up
            return np.full(len(r), np.nan), np.full(len(r), np.nan)
        x0 = np.concatenate([np.broadcast_to(c.ds0[None, :, None], (len(z), 3, 1)).astype(z.dtype), -z], axis=1)
        q = np.zeros(3 + self.ne)
        q[0], q[2] = weights or (1 / sz["theta"] ** 2, 1 / sz["X"] ** 2)
        X = lyapunov(np.swapaxes(Acl, -1, -2), np.diag(q)[None])
        xT = np.linalg.matrix_power(Acl, self.gp.transient) @ x0
        return tuple((np.swapaxes(x, -1, -2) @ X @ x)[:, 0, 0] for x in (x0, xT))

    def window(self) -> int:
        """The Monte-Carlo window's cycles (0: no window declared)."""
        return max(self.gp.cycles - self.gp.transient, 0)

    def row_variances(self, j: int, P: np.ndarray, K: np.ndarray, Ki: np.ndarray) -> np.ndarray:
        """Variances of copy ``j``'s rows: the state's spread through them, the noise through the corrections,
        the jitter. ``P``, ``K``, ``Ki``: (b, ...) for this copy."""
        r = self.gp.copies[j].rows
        RpK = r.Rp[None] @ K
        H = np.concatenate([r.Rs[None] + RpK, r.Rp[None] @ Ki], axis=-1)
        V = H @ P @ np.swapaxes(H, -1, -2) + RpK @ self.Sv @ np.swapaxes(RpK, -1, -2) + r.Rj @ self.Sj @ r.Rj.T
        return np.diagonal(V, axis1=-2, axis2=-1)

    def values(self, Y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        with np.errstate(all="ignore"):                          # loops beyond rho_max are NaN below
            return self._values(Y)

    def _values(self, Y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        gp, sz = self.gp, self.gp.sizes
        if self.certify:
            return self._bound(Y)
        Acl, W, K, Ki = self.loops(Y)
        radius = np.max(np.abs(np.linalg.eigvals(Acl.real)), axis=-1)        # (b, nc)
        bad = ~np.all(radius < gp.rho_max, axis=1)
        P = lyapunov(Acl, W)
        S = lyapunov(Acl / gp.rho_max, W + self.E)
        f = np.zeros(Y.shape[0], dtype=P.dtype)
        gs = []
        shares = gp.shares
        for j, c in enumerate(gp.copies):
            share = shares[j]
            for M, w in ((P[:, j], share), (S[:, j], share * BETA)):
                v = self.row_variances(j, M, K[:, 0], Ki[:, 0])
                f = f + w * (M[:, 0, 0] / sz["theta"] ** 2 + M[:, 2, 2] / sz["X"] ** 2
                             + np.sum(v[:, self.fric[j]], axis=1) / sz["ratio"] ** 2)
            if gp.transient and c.ds0 is not None and self.ne:
                f = f + share * STARTUP_WEIGHT * self.startup(j, Acl[:, j], K[:, 0], Ki[:, 0])[0] / gp.transient
            if self.ng:
                v = self.row_variances(j, P[:, j], K[:, 0], Ki[:, 0])
                floor = (1e-6 * c.rows.limits) ** 2              # keeps the square root smooth at zero spread
                gs.append((c.rows.values + SIGMAS * np.sqrt(v + floor) - c.rows.limits) / np.abs(c.rows.limits))
        f = f + gp.w_gain * np.sum(Y * Y, axis=1)
        g = np.concatenate(gs, axis=1) if gs else np.zeros((Y.shape[0], 0))
        f = np.where(bad, np.nan, f)
        g = np.where(bad[:, None], np.nan, g)
        return f, g

    def _bound(self, Y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The certifying phase's cost: the bound ``rho`` (the last column) plus ``MU_BOUND log tr S`` of the loops
        slowed by it (scaled by the typical state sizes); NaN where a copy's loop is not below ``rho``."""
        rho = Y[:, -1]
        Acl, W, _, _ = self.loops(Y[:, :-1])
        radius = np.max(np.abs(np.linalg.eigvals(Acl.real)), axis=-1)
        bad = ~np.all(radius < rho.real[:, None], axis=1)
        S = lyapunov(Acl / rho[:, None, None, None], W + self.E)
        tr = np.einsum("bcii->b", S / np.diag(self.E)[None, None, None, :]) * EPS / len(self.gp.copies)
        f = rho + MU_BOUND * np.log(tr)
        return np.where(bad | ~(tr.real > 0), np.nan, f), np.zeros((Y.shape[0], 0))

    def jacobian(self, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Exact first derivatives by the complex step: (nx,) and (ng, nx)."""
        n = y.size
        Y = np.tile(y.astype(complex), (n, 1)) + 1j * STEP * np.eye(n)
        f, g = self.values(Y)
        return np.imag(f) / STEP, np.imag(g).T / STEP

    def hessians(self, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Second derivatives by central differences of :meth:`jacobian`: (nx, nx) and (ng, nx, nx)."""
        n = y.size
        Hf, Hg = np.zeros((n, n)), np.zeros((self.ng, n, n))
        for k in range(n):
            h = 1e-5 * max(1.0, abs(y[k]))
            e = np.zeros(n)
            e[k] = h
            fp, gp_ = self.jacobian(y + e)
            fm, gm = self.jacobian(y - e)
            Hf[:, k] = (fp - fm) / (2 * h)
            Hg[:, :, k] = (gp_ - gm) / (2 * h)
        return 0.5 * (Hf + Hf.T), 0.5 * (Hg + np.swapaxes(Hg, 1, 2))


def _solve(gp: GainProblem, y0: np.ndarray, max_iter: int, certify: bool = False) -> tuple[np.ndarray, dict]:
    """One IPOPT solve of the gain NLP from ``y0`` (certified below ``gp.rho_max``). ``certify``: the certifying
    phase, ``y0`` ends with a bound its loops are below, and the bound is minimised (no chance constraints)."""
    batch = _Batch(gp, certify=certify)
    nx, ng = y0.size, batch.ng
    typ = np.maximum(np.abs(y0), TYPICAL_MIN)          # the start's own sizes: gains differ by decades
    fn = NumericFunction(batch, nx)
    u = ca.MX.sym("u", nx)
    slack = ca.MX.sym("slack", ng)
    f, g = fn(u * typ)
    _, g0 = batch.values(y0[None])
    x0 = np.concatenate([y0 / typ, np.maximum(g0[0], 0.0) + 1e-3])
    lo, hi = -np.ones(nx), np.ones(nx)
    if certify:                                        # no lower than needed: the bound rests on CERTIFY x rho_max
        lo[-1], hi[-1] = CERTIFY * gp.rho_max, np.inf
    opts = {"ipopt.print_level": PRINT, "print_time": False, "ipopt.sb": "yes", "ipopt.tol": 1e-9,
            "ipopt.max_iter": max_iter, "show_eval_warnings": False, **ipopt_progress()}
    solver = ca.nlpsol("gains", "ipopt", {"x": ca.vertcat(u, slack), "f": f + W_ELASTIC * ca.sum1(slack),
                                          "g": g - slack}, opts)
    sol = solver(x0=x0, lbx=np.concatenate([lo / typ, np.zeros(ng)]),
                 ubx=np.concatenate([hi / typ, np.full(ng, np.inf)]), lbg=-np.inf, ubg=0.0)
    st = solver.stats()
    y = np.asarray(sol["x"]).ravel()[:nx] * typ
    return y, {"status": st["return_status"], "iterations": int(st["iter_count"]), "cost": float(sol["f"])}


def _worst_radius(gp: GainProblem, y: np.ndarray) -> float:
    Acl = _Batch(gp).loops(y[None])[0]
    return float(np.max(np.abs(np.linalg.eigvals(Acl[0]))))


def design(gp: GainProblem, starts: Sequence[tuple[np.ndarray, np.ndarray]], max_iter: int = 200):
    """``K`` and ``K_i`` minimising the predicted spreads with every copy's radius below ``rho_max`` (IPOPT from
    the best certified of ``starts``); returns ``(K, K_i, info)``.

    When no start certifies every copy below ``rho_max``, a certifying phase comes first: from the start with
    the smallest worst radius, the bound itself is minimised (a variable, started just above that radius, above
    1 too), with the loops slowed by it as the barrier; the spreads are minimised from where it ends."""
    Y0 = np.clip(np.array([gp.pack(K, Ki) for K, Ki in starts]), -1, 1)
    f0, _ = _Batch(gp).values(Y0)
    ok = np.isfinite(f0)
    iterations, notes = 0, []
    if ok.any():
        y0 = Y0[int(np.nanargmin(np.where(ok, f0, np.nan)))]
    else:
        radii = [_worst_radius(gp, y) for y in Y0]
        y0, r0 = Y0[int(np.argmin(radii))], min(radii)
        yb, info0 = _solve(gp, np.append(y0, 1.02 * r0 + 0.01), max_iter, certify=True)
        iterations += info0["iterations"]
        r = _worst_radius(gp, yb[:-1])
        if not r < gp.rho_max:
            K, Ki = gp.unpack(yb[:-1] if r < r0 else y0)
            why = "no stabilising gain found" if min(r, r0) >= 1 else "no gain found with every radius below design.rho_max"
            return K, Ki, {"status": why, "iterations": iterations, "cost": math.inf, "rho": gp.rho_max,
                           "note": f"the smallest worst radius the certifying phase found is {min(r, r0):.4g}"}
        y0 = yb[:-1]
        notes.append(f"certified below rho_max first ({iterations} iterations)")
    y, info = _solve(gp, y0, max_iter)
    K, Ki = gp.unpack(y)
    return K, Ki, {**info, "iterations": info["iterations"] + iterations, "rho": gp.rho_max,
                   "note": "; ".join(notes)}


__all__ = ["CopyLin", "GainProblem", "Rows", "SIZES", "closed_map", "design", "lyapunov", "selector"]
