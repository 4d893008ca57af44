"""Gains that filter the noise (MODEL.md section 8): ``K`` and ``K_i`` designed together on the augmented
map ``(s, z)`` of every scenario copy of a robust plate motion.

An optimisation over the gains only. Each copy ``j`` contributes its linear map at its own orbit: ``A_j =
dP/ds`` and ``B_j = dP/dp`` (the design NLP's derivatives), how timing jitter moves the state (``B_jit``),
and how the roll's and the hop's friction ratios move with the state, the corrections and the jitter
(``Rs``, ``Rp``, ``Rj``: finite differences of the simulator). Every copy's closed loop

    [[A_j + B_j K, B_j K_i],
     [C,           I      ]]

should have its spectral radius below ``rho_max`` (a penalty: a slow loop on purpose, the noise decides),
and the cost is what a robot sees: the
steady-state variances of ``theta``, ``X`` and the friction ratios that the declared sensing noise and
timing jitter cause, each over a typical size, averaged over the copies. A deadbeat gain amplifies the
noise and slips; this trades the radius against both.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

W_RADIUS = 100.0
"""Weight of the squared excess of a copy's radius over ``rho_max``."""
SIZES = {"theta": math.radians(0.7), "X": 0.003, "ratio": 0.03}
"""Typical sizes the variances are measured in: rad, m, and the friction ratio."""


@dataclass
class CopyLin:
    """One copy's linear data at its orbit (SI units, radians)."""

    A: np.ndarray                  # 3 x 3
    B: np.ndarray                  # 3 x nfb
    B_jit: np.ndarray              # 3 x nj
    Rs: np.ndarray                 # 2 x 3   (roll, hop friction ratio) per state
    Rp: np.ndarray                 # 2 x nfb per corrected parameter
    Rj: np.ndarray                 # 2 x nj  per jittered duration


@dataclass
class GainProblem:
    copies: list[CopyLin]
    sigma_noise: np.ndarray        # (3,) 1 sigma of the measured theta, dtheta, X
    sigma_jitter: np.ndarray       # (nj,)
    err_idx: list[int]
    scales: np.ndarray             # (3,) the problem's design.scales (the certificate's coordinates)
    kmax: float                    # |K_ij| scale_j <= kmax
    rho_max: float
    w_gain: float = 1e-6
    sizes: dict[str, float] = field(default_factory=lambda: dict(SIZES))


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


def _augmented(c: CopyLin, K: np.ndarray, Ki: np.ndarray, err_idx: list[int]) -> tuple[np.ndarray, np.ndarray]:
    """The closed loop on ``(s, z)`` and how the measurement noise enters it."""
    return closed_map(c.A, c.B, K, Ki, err_idx), np.vstack([c.B @ K, selector(err_idx)])


def stats(gp: GainProblem, c: CopyLin, K: np.ndarray, Ki: np.ndarray) -> dict | None:
    """One copy's closed-loop radius and steady-state covariances under the declared noise (None when the
    loop is unstable): the state's ``P`` (SI) and the friction ratios' variances."""
    Acl, Gv = _augmented(c, K, Ki, gp.err_idx)
    rho = float(np.max(np.abs(np.linalg.eigvals(Acl))))
    if not rho < 1:
        return {"rho": rho}
    ne = len(gp.err_idx)
    Sv, Sj = np.diag(gp.sigma_noise**2), np.diag(gp.sigma_jitter**2)
    Gj = np.vstack([c.B_jit, np.zeros((ne, c.B_jit.shape[1]))])
    n = Acl.shape[0]
    Q = Gv @ Sv @ Gv.T + Gj @ Sj @ Gj.T
    try:                                         # P = A P A^T + Q, small: vec(P) = (I - A (x) A)^-1 vec(Q)
        P = np.linalg.solve(np.eye(n * n) - np.kron(Acl, Acl), Q.ravel()).reshape(n, n)
    except np.linalg.LinAlgError:
        return {"rho": max(rho, 1.0)}
    H = np.hstack([c.Rs + c.Rp @ K, c.Rp @ Ki])
    var_r = np.diag(H @ P @ H.T + (c.Rp @ K) @ Sv @ (c.Rp @ K).T + c.Rj @ Sj @ c.Rj.T)
    return {"rho": rho, "P": P, "var_r": var_r}


def cost(gp: GainProblem, K: np.ndarray, Ki: np.ndarray, copies: list[CopyLin] | None = None) -> float:
    """Mean over the copies of var(theta), var(X) and the friction ratios' variances over their typical sizes,
    plus a penalty on every radius above ``rho_max``. Where a copy is unstable the cost is ``1e6 (1 + the worst
    radius)``: still graded, so a search started from gains that do not stabilise every copy finds some."""
    sz = gp.sizes
    J = 0.0
    copies = gp.copies if copies is None else copies
    all_stats = [stats(gp, c, K, Ki) for c in copies]
    unstable = [st["rho"] for st in all_stats if "P" not in st]
    if unstable:
        return 1e6 * (1 + max(st["rho"] for st in all_stats))
    for st in all_stats:
        P = st["P"]
        J += P[0, 0] / sz["theta"] ** 2 + P[2, 2] / sz["X"] ** 2 + float(np.sum(st["var_r"])) / sz["ratio"] ** 2
        J += W_RADIUS * max(0.0, st["rho"] - gp.rho_max) ** 2
    return J / len(copies)


def design(gp: GainProblem, K0: np.ndarray, Ki0: np.ndarray, max_iter: int = 1500, starts=()):
    """Minimise :func:`cost` over the gains (Nelder-Mead, then BFGS), from the best of ``(K0, Ki0)`` and the
    other ``starts`` ((K, K_i) pairs), and from the nominal copy's own optimum; returns ``(K, K_i, info)``."""
    from scipy.optimize import minimize

    nfb, ne = gp.copies[0].B.shape[1], len(gp.err_idx)
    scale = np.concatenate([np.tile(gp.kmax / gp.scales, nfb), np.tile(gp.kmax / gp.scales[gp.err_idx], nfb)])
    extra_starts = [np.concatenate([K.ravel(order="F"), Ki.ravel(order="F")]) / scale for K, Ki in starts]
    bound = 1.0                                          # |gain| <= kmax / scale_j, in units of scale

    def unpack(y):
        k = np.clip(y, -bound, bound) * scale
        return k[:3 * nfb].reshape((nfb, 3), order="F"), k[3 * nfb:].reshape((nfb, ne), order="F")

    def f(y, copies):
        over = np.sum(np.maximum(np.abs(y) - bound, 0.0) ** 2)
        return cost(gp, *unpack(y), copies) + 1e3 * over

    def run(y0, copies):
        """Nelder-Mead first (robust to the wall at instability), then BFGS and Nelder-Mead in turn while they
        improve (BFGS where the cost is smooth, Nelder-Mead where it stalls on a kink: a radius at rho_max)."""
        best = minimize(f, y0, args=(copies,), method="Nelder-Mead",
                        options={"maxiter": max_iter, "adaptive": True, "xatol": 1e-7, "fatol": 1e-10})
        for _ in range(3):
            b = minimize(f, best.x, args=(copies,), method="Nelder-Mead",
                         options={"maxiter": max_iter, "adaptive": True, "xatol": 1e-7, "fatol": 1e-10})
            b = min(b, minimize(f, b.x, args=(copies,), method="BFGS", options={"maxiter": 300, "gtol": 1e-8}),
                    key=lambda r: r.fun)
            if b.fun < best.fun - 1e-9 * max(1.0, abs(best.fun)):
                best = b
            else:
                break
        return best

    y0 = np.concatenate([K0.ravel(order="F"), Ki0.ravel(order="F")]) / scale
    y0 = min([y0] + list(extra_starts), key=lambda y: f(y, gp.copies))
    candidates = [run(y0, gp.copies)]
    if len(gp.copies) > 1:
        nominal = run(y0, gp.copies[:1])
        candidates.append(run(nominal.x, gp.copies))
    best = min(candidates, key=lambda r: r.fun)
    K, Ki = unpack(best.x)
    return K, Ki, {"status": "solved" if best.fun < 1e5 else "no stabilising gain found", "cost": float(best.fun),
                   **predicted(gp, K, Ki)}


def predicted(gp: GainProblem, K: np.ndarray, Ki: np.ndarray) -> dict:
    """Each copy's closed-loop radius and the standard deviations of theta (deg), X (m) and the friction
    ratios that the linear model predicts under the declared noise."""
    out: dict = {"radii": [], "sd_theta_deg": [], "sd_X": [], "sd_ratio": []}
    for c in gp.copies:
        st = stats(gp, c, K, Ki)
        out["radii"].append(st["rho"])
        if "P" not in st:
            out["sd_theta_deg"].append(math.inf)
            out["sd_X"].append(math.inf)
            out["sd_ratio"].append([math.inf, math.inf])
            continue
        # a loop at the edge of stability leaves round-off of either sign on the diagonal of the covariance
        out["sd_theta_deg"].append(math.degrees(math.sqrt(max(st["P"][0, 0], 0.0))))
        out["sd_X"].append(math.sqrt(max(st["P"][2, 2], 0.0)))
        out["sd_ratio"].append(np.sqrt(np.maximum(st["var_r"], 0.0)).tolist())
    return out


__all__ = ["CopyLin", "GainProblem", "SIZES", "closed_map", "cost", "design", "predicted", "stats"]
