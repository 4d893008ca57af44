"""Symmetric matrices of NLP variables (the joint NLP's covariances and Gramians, docs/model.md section 9) and the
small matrix pieces their equations use."""

from __future__ import annotations

import casadi as ca
import numpy as np

from ..layout import Layout


def sym_matrix(V: Layout, name: str, n: int, diag_lb: float = -ca.inf) -> ca.SX:
    """A symmetric ``n x n`` matrix of variables (its lower triangle)."""
    rows = [[None] * n for _ in range(n)]
    for i in range(n):
        for j in range(i + 1):
            rows[i][j] = rows[j][i] = V.add(f"{name}{i}{j}", ca.SX.sym(f"{name}{i}{j}"), diag_lb if i == j else -ca.inf)
    return ca.vertcat(*[ca.horzcat(*r) for r in rows])


def tri(M: ca.SX) -> ca.SX:
    """The lower triangle of a symmetric matrix, row by row: its independent entries."""
    n = M.shape[0]
    return ca.vertcat(*[M[i, j] for i in range(n) for j in range(i + 1)])


def unit(n: int, i: int) -> np.ndarray:
    """The ``n x n`` matrix with a 1 at ``(i, i)``: one state's squared error."""
    E = np.zeros((n, n))
    E[i, i] = 1.0
    return E


def power(A: ca.SX, k: int) -> ca.SX:
    """``A^k`` by repeated squaring."""
    out, sq = ca.SX.eye(A.shape[0]), A
    while k:
        if k & 1:
            out = ca.mtimes(out, sq)
        k >>= 1
        if k:
            sq = ca.mtimes(sq, sq)
    return out


def sym_values(name: str, M: np.ndarray) -> dict[str, float]:
    """The variables of :func:`sym_matrix` ``name`` at the symmetric matrix ``M``."""
    n = M.shape[0]
    return {f"{name}{i}{j}": float(M[i, j]) for i in range(n) for j in range(i + 1)}


__all__ = ["power", "sym_matrix", "sym_values", "tri", "unit"]
