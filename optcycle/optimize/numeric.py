"""A numpy function as an IPOPT function: ``y -> (f, g)`` evaluated in numpy, its first derivatives and its
second derivatives supplied by the object that evaluates it (the gain NLP's :class:`~.gains._Batch`: exact first
derivatives by the complex step, second ones by differences of them), through CasADi's ``Callback`` so that
``nlpsol`` can use it like any expression. Points where the function is NaN make IPOPT cut its step back."""

from __future__ import annotations

from typing import Protocol

import casadi as ca
import numpy as np


class Numeric(Protocol):
    """What :class:`NumericFunction` needs: the number of constraints and the three evaluations."""

    ng: int

    def values(self, Y: np.ndarray) -> tuple[np.ndarray, np.ndarray]: ...              # (b,), (b, ng)

    def jacobian(self, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]: ...            # (nx,), (ng, nx)

    def hessians(self, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]: ...            # (nx, nx), (ng, nx, nx)


class NumericFunction(ca.Callback):
    """``y -> (f, g)`` for IPOPT, with its Jacobian and that Jacobian's Jacobian (the Hessians)."""

    def __init__(self, batch: Numeric, nx: int, level: int = 0, name: str = "numeric") -> None:
        ca.Callback.__init__(self)
        self.batch, self.nx, self.level = batch, nx, level
        self.construct(name, {})

    def _outs(self) -> list[tuple[int, int]]:
        nx, ng = self.nx, self.batch.ng
        return [[(1, 1), (ng, 1)], [(1, nx), (ng, nx)], [(nx, nx), (nx, 1), (nx, ng), (ng * nx, nx), (ng * nx, 1),
                                                          (ng * nx, ng)]][self.level]

    def get_n_in(self) -> int:
        return [1, 3][min(self.level, 1)] if self.level < 2 else 5

    def get_n_out(self) -> int:
        return len(self._outs())

    def get_sparsity_in(self, i: int) -> ca.Sparsity:
        nx, ng = self.nx, self.batch.ng
        shapes = [(nx, 1), (1, 1), (ng, 1), (1, nx), (ng, nx)]
        if i == 0:
            return ca.Sparsity.dense(nx, 1)
        return ca.Sparsity(*shapes[i])                      # nominal outputs: not needed

    def get_sparsity_out(self, i: int) -> ca.Sparsity:
        r, c = self._outs()[i]
        if self.level == 2 and i not in (0, 3):
            return ca.Sparsity(r, c)                        # derivatives with respect to nominal outputs: zero
        return ca.Sparsity.dense(r, c)

    def eval(self, arg):
        y = np.asarray(arg[0], float).ravel()
        if self.level == 0:
            f, g = self.batch.values(y[None])
            return [f[0], g[0]]
        if self.level == 1:
            df, dg = self.batch.jacobian(y)
            return [df[None], dg]
        Hf, Hg = self.batch.hessians(y)
        ng, nx = self.batch.ng, self.nx
        # d vec(dg)/dy: vec is column-major, entry (i, k) of dg at row i + k ng
        Hg_vec = np.transpose(Hg, (1, 0, 2)).reshape(nx * ng, nx) if ng else np.zeros((0, nx))
        return [Hf, ca.DM(nx, 1), ca.DM(nx, ng), Hg_vec, ca.DM(ng * nx, 1), ca.DM(ng * nx, ng)]

    def has_jacobian(self) -> bool:
        return self.level < 2

    def get_jacobian(self, name, inames, onames, opts):
        self._jac = NumericFunction(self.batch, self.nx, self.level + 1, name)
        return self._jac


__all__ = ["Numeric", "NumericFunction"]
