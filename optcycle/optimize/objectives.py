"""Smooth stability objectives on a monodromy matrix (docs/model.md section 6).

- :func:`charpoly`: coefficients of ``det(zI - M)`` (Faddeev-LeVerrier, any dimension).
- :func:`schur_cohn`: the Schur-Cohn recursion, in a strict and lifted form. All roots of a monic
  polynomial lie in ``|z| < gamma`` iff every reflection coefficient ``k_j`` of the polynomial of
  ``z / gamma`` satisfies ``|k_j| < 1``. The ``k_j`` are lifted as variables, tied to the
  coefficients by the polynomial equations ``k_j a_n^(j) - a_0^(j) = 0``, and bounded by
  ``|k_j| <= 1 - margin``: a compact subset of the open stable set, so the roots are strictly
  inside (with non-strict bounds boundary root sets are admitted). For degree 2 and 3 this is
  equivalent to the Jury conditions (tested).
- :func:`smoothed_radius`: the smoothed spectral radius of Diehl, Mombaur & Noll (IEEE TAC 2009)
  in its Stein-equation form: ``gamma`` such that ``P - (M/gamma)^T P (M/gamma) = I`` has a
  positive definite solution (``P = L L^T``) with ``eps tr(P) <= 1``. ``tr(P)`` grows without bound
  as ``gamma`` approaches the spectral radius and grows with non-normality, so minimising
  ``gamma`` penalises both.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np
from scipy.linalg import solve_discrete_lyapunov


def charpoly(M) -> list:
    """Coefficients ``[c_0, ..., c_{n-1}]`` of ``det(zI - M) = z^n + c_{n-1} z^{n-1} + ... + c_0``
    (Faddeev-LeVerrier; ``M`` a CasADi matrix)."""
    n = M.shape[0]
    c = [None] * n
    Mk = ca.DM.zeros(n, n)
    ck = 1.0                                   # c_n
    for k in range(1, n + 1):
        Mk = ca.mtimes(M, Mk) + ck * ca.DM.eye(n)
        ck = -ca.trace(ca.mtimes(M, Mk)) / k
        c[n - k] = ck
    return c


def jury_margins(c: np.ndarray) -> np.ndarray:
    """The Jury inequalities (must be > 0) of a monic polynomial of degree 2 or 3, numerically."""
    c = np.asarray(c, float)
    if c.size == 2:
        b0, b1 = c
        return np.array([1 - b0, 1 + b0 - b1, 1 + b0 + b1])
    if c.size == 3:
        b0, b1, b2 = c
        return np.array([1 + b2 + b1 + b0, 1 - b2 + b1 - b0, 1 - abs(b0),
                         1 - b0**2 - abs(b0 * b2 - b1)])
    raise ValueError("Jury conditions written out for degree 2 and 3 only")


def reflection_coefficients(c) -> list:
    """Schur-Cohn reflection coefficients of the monic polynomial with low-order coefficients ``c``
    (numbers or CasADi expressions)."""
    a = list(c) + [1.0]
    ks = []
    while len(a) > 1:
        n = len(a) - 1
        k = a[0] / a[n]
        ks.append(k)
        a = [a[i + 1] - k * a[n - 1 - i] for i in range(n)]
    return ks


@dataclass
class Lifted:
    """Variables, equality constraints and bounds that a stability formulation adds to the NLP."""

    variables: list[tuple[str, ca.SX, float, float]] = field(default_factory=list)   # name, sym, lb, ub
    equalities: list[ca.SX] = field(default_factory=list)
    inequalities: list[tuple[ca.SX, float, float]] = field(default_factory=list)

    prefix: str = ""

    def var(self, name: str, lb: float, ub: float) -> ca.SX:
        v = ca.SX.sym(self.prefix + name)
        self.variables.append((self.prefix + name, v, lb, ub))
        return v


def schur_cohn(M, gamma, margin: float, prefix: str = "") -> Lifted:
    """Strict lifted Schur-Cohn conditions that all eigenvalues of ``M`` lie in ``|z| < gamma``:
    the coefficients ``c`` of ``det(zI - M)`` and the reflection coefficients ``k_j`` of the
    polynomial of ``w = z / gamma`` are variables; ``|k_j| <= 1 - margin``."""
    n = M.shape[0]
    out = Lifted(prefix=prefix)
    c_expr = charpoly(M)
    cs = [out.var(f"charpoly{i}", -ca.inf, ca.inf) for i in range(n)]
    out.equalities += [cs[i] - c_expr[i] for i in range(n)]
    a = [cs[i] / gamma ** (n - i) for i in range(n)] + [1.0]
    bound = 1.0 - margin
    while len(a) > 1:
        m = len(a) - 1
        k = out.var(f"reflection{n - m}", -bound, bound)
        out.equalities.append(k * a[m] - a[0])
        a = [a[i + 1] - k * a[m - 1 - i] for i in range(m)]
    return out


def schur_cohn_start(M0: np.ndarray, gamma0: float, margin: float) -> list[float]:
    """Values of :func:`schur_cohn`'s variables at ``(M0, gamma0)`` (reflections clipped to the bounds)."""
    n = M0.shape[0]
    c0 = list(np.real(np.poly(M0))[::-1][:n])
    ks = reflection_coefficients([c0[i] / gamma0 ** (n - i) for i in range(n)])
    bound = 1.0 - margin
    return c0 + [float(np.clip(k, -bound, bound)) for k in ks]


def smoothed_radius(M, gamma, eps: float, prefix: str = "") -> Lifted:
    """Stein-equation form of the smoothed spectral radius: ``P = L L^T``, ``P - X^T P X = I``,
    ``X = M / gamma``, ``eps tr(P) <= 1``."""
    n = M.shape[0]
    out = Lifted(prefix=prefix)
    rows = []
    for i in range(n):
        rows.append([out.var(f"stein_L{i}{j}", 1e-6 if i == j else -ca.inf, ca.inf) if j <= i else 0
                     for j in range(n)])
    L = ca.vertcat(*[ca.horzcat(*r) for r in rows])
    P = ca.mtimes(L, L.T)
    X = M / gamma
    R = P - ca.mtimes([X.T, P, X]) - ca.DM.eye(n)
    out.equalities += [R[i, j] for i in range(n) for j in range(i + 1)]
    out.inequalities.append((eps * ca.trace(P), -ca.inf, 1.0))
    return out


def smoothed_start(M0: np.ndarray, gamma0: float) -> list[float]:
    n = M0.shape[0]
    P0 = _stein(M0 / gamma0)
    try:
        L0 = np.linalg.cholesky(P0)
    except np.linalg.LinAlgError:
        L0 = np.eye(n)
    return [float(L0[i, j]) for i in range(n) for j in range(i + 1)]


def _stein(X: np.ndarray) -> np.ndarray:
    """The Stein solution ``P`` of ``P - X^T P X = I`` for a stable ``X``; the identity otherwise."""
    if np.max(np.abs(np.linalg.eigvals(X))) >= 1:
        return np.eye(X.shape[0])
    return solve_discrete_lyapunov(X.T, np.eye(X.shape[0]))


def smoothed_radius_value(M: np.ndarray, eps: float) -> float:
    """Numerical smoothed spectral radius (bisection on ``gamma``), for reporting and tests."""
    rho = float(np.max(np.abs(np.linalg.eigvals(M))))
    lo, hi = rho, max(rho, 1e-12) * 2 + 1.0
    n = M.shape[0]
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        P = solve_discrete_lyapunov((M / mid).T, np.eye(n))
        if eps * np.trace(P) <= 1.0 and np.all(np.linalg.eigvalsh(0.5 * (P + P.T)) > 0):
            hi = mid
        else:
            lo = mid
    return hi


# --- the registry: what the NLP builder asks of an objective --------------------------------------

class Objective:
    """A stability formulation on the scaled designed map ``Ms``: the radius variable ``gamma``'s
    bounds and start, the lifted variables and constraints, and the cost.

    Adding an objective is adding a subclass here and an entry in :data:`OBJECTIVES` and its name in
    :data:`optcycle.problem.schema.OBJECTIVE_NAMES`."""

    name = ""
    minimises_gamma = True

    def gamma_bounds(self, des: Any) -> tuple[float, float]:
        return des.rho_floor, 10.0

    def gamma_start(self, rho0: float, des: Any) -> float:
        return max(rho0 * 1.05, des.rho_floor)

    def lifted(self, Ms: Any, gamma: ca.SX, des: Any, prefix: str = "") -> Lifted:  # pragma: no cover
        raise NotImplementedError

    def start(self, Ms0: np.ndarray, gamma0: float, des: Any) -> list[float]:  # pragma: no cover
        raise NotImplementedError

    def cost(self, gamma: ca.SX, hop_accel2: Any, des: Any) -> Any:
        """The objective's own terms (``gamma`` and the optional hop-acceleration weight)."""
        return gamma + des.accel_weight * hop_accel2


class Jury(Objective):
    """Minimise ``gamma`` subject to the strict lifted Schur-Cohn conditions (Jury's for n = 2, 3)."""

    name = "jury"

    def lifted(self, Ms, gamma, des, prefix=""):
        return schur_cohn(Ms, gamma, des.margin, prefix)

    def start(self, Ms0, gamma0, des):
        return schur_cohn_start(Ms0, gamma0, des.margin)


class Smoothed(Objective):
    """Minimise the smoothed spectral radius (Diehl, Mombaur & Noll), Stein-equation form."""

    name = "smoothed"

    def lifted(self, Ms, gamma, des, prefix=""):
        return smoothed_radius(Ms, gamma, des.smoothing, prefix)

    def start(self, Ms0, gamma0, des):
        return smoothed_start(Ms0, gamma0)


class Bound(Jury):
    """``rho <= rho_max`` as a constraint (strict Schur-Cohn at ``gamma = rho_max``); the cost is the
    least hop acceleration."""

    name = "bound"
    minimises_gamma = False
    ACCEL = 1e-3

    def gamma_bounds(self, des):
        return des.rho_max, des.rho_max

    def gamma_start(self, rho0, des):
        return des.rho_max

    def cost(self, gamma, hop_accel2, des):
        return (des.accel_weight + self.ACCEL) * hop_accel2


OBJECTIVES: dict[str, Objective] = {o.name: o for o in (Jury(), Smoothed(), Bound())}
"""Every stability objective, by the name a problem file gives in ``design.objective``
(:data:`optcycle.problem.schema.OBJECTIVE_NAMES`, which the schema accepts)."""
