"""Adaptive, event-locating DOP853 whose stage arithmetic runs in compiled CasADi.

The method is Dormand & Prince's explicit 8(5,3) pair (Hairer, Norsett & Wanner, *Solving Ordinary
Differential Equations I*, 2nd ed., 1993, Sec. II.10; the DOP853 code), with the step-size control,
the initial step selection, the dense output and the event location that scipy's
``solve_ivp(method="DOP853")`` uses, so that both agree to rounding for the same tolerances.

Why: the simulator's cycles take about 40 steps each, and with scipy every one of a step's 15
right-hand-side calls, its stage sums and its error norm go through Python. Here one
``casadi.Function`` call per step evaluates all 12 stages, the 8th-order solution, the 5th- and
3rd-order error estimates and their norm, the three extra stages of the dense output with its
coefficients, and the guard at the step's end; Python only accepts or rejects steps, and roots of
the guard are polished with ``scipy.optimize.brentq`` on the dense output, itself a compiled call.

The right-hand side and the guard are CasADi functions ``f(t, y, p)`` (``p`` constant during a solve).
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np
from scipy.optimize import brentq

from .rk8 import A, B, C

# --- the rest of the published tableau (DOP853; the same numbers as scipy's dop853_coefficients) -------
E5 = {0: 0.01312004499419488, 5: -1.2251564463762044, 6: -0.4957589496572502, 7: 1.6643771824549864,
      8: -0.35032884874997366, 9: 0.3341791187130175, 10: 0.08192320648511571, 11: -0.022355307863886294}
"""5th-order error estimate: weights of the stages."""
_BHH = {0: 0.244094488188976377952755905512, 8: 0.733846688281611857341361741547,
        11: 0.220588235294117647058823529412e-1}
E3 = {j: B[j] - _BHH.get(j, 0.0) for j in range(12) if B[j] - _BHH.get(j, 0.0) != 0.0}
"""3rd-order error estimate: ``B - bhh`` (Hairer's ``er``/``bhh`` pair)."""
A_EXTRA = (
    {0: 0.056167502283047954, 6: 0.25350021021662483, 7: -0.2462390374708025, 8: -0.12419142326381637,
     9: 0.15329179827876568, 10: 0.00820105229563469, 11: 0.007567897660545699, 12: -0.008298},
    {0: 0.03183464816350214, 5: 0.028300909672366776, 6: 0.053541988307438566, 7: -0.05492374857139099,
     10: -0.00010834732869724932, 11: 0.0003825710908356584, 12: -0.00034046500868740456, 13: 0.1413124436746325},
    {0: -0.42889630158379194, 5: -4.697621415361164, 6: 7.683421196062599, 7: 4.06898981839711,
     8: 0.3567271874552811, 12: -0.0013990241651590145, 13: 2.9475147891527724, 14: -9.15095847217987},
)
"""The three extra stages of the dense output (stage 12 is ``f`` at the step's end)."""
C_EXTRA = (0.1, 0.2, 0.7777777777777778)
D = (
    {0: -8.428938276109013, 5: 0.5667149535193777, 6: -3.0689499459498917, 7: 2.38466765651207,
     8: 2.117034582445028, 9: -0.871391583777973, 10: 2.2404374302607883, 11: 0.6315787787694688,
     12: -0.08899033645133331, 13: 18.148505520854727, 14: -9.194632392478356, 15: -4.436036387594894},
    {0: 10.427508642579134, 5: 242.28349177525817, 6: 165.20045171727028, 7: -374.5467547226902,
     8: -22.113666853125306, 9: 7.733432668472264, 10: -30.674084731089398, 11: -9.332130526430229,
     12: 15.697238121770845, 13: -31.139403219565178, 14: -9.35292435884448, 15: 35.81684148639408},
    {0: 19.985053242002433, 5: -387.0373087493518, 6: -189.17813819516758, 7: 527.8081592054236,
     8: -11.57390253995963, 9: 6.8812326946963, 10: -1.0006050966910838, 11: 0.7777137798053443,
     12: -2.778205752353508, 13: -60.19669523126412, 14: 84.32040550667716, 15: 11.99229113618279},
    {0: -25.69393346270375, 5: -154.18974869023643, 6: -231.5293791760455, 7: 357.6391179106141,
     8: 93.40532418362432, 9: -37.45832313645163, 10: 104.0996495089623, 11: 29.8402934266605,
     12: -43.53345659001114, 13: 96.32455395918828, 14: -39.17726167561544, 15: -149.72683625798564},
)
"""Dense-output coefficients 4..7 (the first three follow from the step's ends)."""

SAFETY, MIN_FACTOR, MAX_FACTOR = 0.9, 0.2, 10.0
ERROR_EXPONENT = -1.0 / 8.0          # the error estimate is of order 7 in h (scipy's error_estimator_order)
RHS_PER_STEP = 16                    # stages 2..12, f at the end, 3 dense stages, the guard (counted as one)
EPS = float(np.finfo(float).eps)
MESSAGES = {0: "The solver successfully reached the end of the integration interval.",
            1: "A termination event occurred.",
            -1: "Required step size is less than spacing between numbers."}


class WorkLimit(RuntimeError):
    """More right-hand-side evaluations than the caller allowed (``max_rhs``)."""


class _Buffered:
    """A ``casadi.Function`` called through its buffer API (about 1 us a call, no conversions)."""

    def __init__(self, fn: ca.Function) -> None:
        self.fn = fn
        self.args = [np.zeros(fn.nnz_in(i)) for i in range(fn.n_in())]
        self.res = [np.zeros(fn.nnz_out(i)) for i in range(fn.n_out())]
        self._buf, self.trigger = fn.buffer()
        for i, a in enumerate(self.args):
            self._buf.set_arg(i, memoryview(a))
        for i, r in enumerate(self.res):
            self._buf.set_res(i, memoryview(r))


def _combine(K: list, row: dict[int, float]) -> Any:
    """``sum_j row[j] K_j`` as one product with a sparse column (building term by term is 10x slower)."""
    s = max(row) + 1
    w = ca.DM.triplet([j for j in row if row[j] != 0.0], [0] * sum(v != 0.0 for v in row.values()),
                      [v for v in row.values() if v != 0.0], s, 1)
    return ca.mtimes(ca.horzcat(*K[:s]), w)


class Dense:
    """Piecewise dense output of a solve, evaluated like scipy's ``OdeSolution``: a point on a step boundary
    belongs to the earlier step; outside the span the nearest step's polynomial is used."""

    def __init__(self, ts: list[float], rows: np.ndarray, y_end: np.ndarray, fn: _Buffered | None = None) -> None:
        self._ts, self.ts, self.rows, self._fn = ts, np.array(ts), rows, fn   # rows: t_old, h, y_old, F_0..F_6
        self._inner = self.ts[1:-1]                        # searching the inner boundaries clamps to the steps
        self.n, self.y_end = len(y_end), y_end

    def __getstate__(self) -> dict[str, Any]:
        return {**self.__dict__, "_fn": None}              # a CasADi buffer does not pickle: numpy path then

    def __call__(self, t: Any) -> np.ndarray:
        """``y(t)``: shape ``(n,)`` for a scalar ``t``, ``(n, len(t))`` for an array."""
        m, n, R = len(self.rows), self.n, self.rows
        if np.ndim(t) == 0 and self._fn is not None and m:
            i = min(max(bisect.bisect_left(self._ts, t) - 1, 0), m - 1)
            fn = self._fn                                  # one compiled call (brentq in the slip window)
            fn.args[0][0] = t
            fn.args[1][:] = R[i]
            fn.trigger()
            return fn.res[0][-n:].copy()
        t = np.asarray(t, float)
        if m == 0:
            return np.broadcast_to(self.y_end, t.shape + (n,)).T.copy()
        r = R[np.searchsorted(self._inner, np.atleast_1d(t), side="left")]
        x = (np.atleast_1d(t) - r[:, 0]) / r[:, 1]
        # Hairer's CONTD8 form, expanded: y = y_old + sum_k F_k w_k, w = cumprod(x, 1 - x, x, ...)
        w = np.empty((x.size, 7))
        w[:, 0::2], w[:, 1::2] = x[:, None], (1 - x)[:, None]
        y = np.einsum("mk,mkn->nm", np.cumprod(w, axis=1), r[:, 2 + n:].reshape(-1, 7, n)) + r[:, 2:2 + n].T
        return y[:, 0] if t.ndim == 0 else y


@dataclass
class Solution:
    """What a solve returns: the fields of scipy's ``OdeResult`` that the simulator uses."""

    sol: Dense
    t_events: list[np.ndarray] | None
    y_events: list[np.ndarray] | None
    status: int
    message: str
    nfev: int = 0
    nsteps: int = 0
    nrejected: int = 0

    @property
    def success(self) -> bool:
        return self.status >= 0

    @property
    def t(self) -> np.ndarray:
        """The start, the accepted steps' ends, the event last if one ended the solve."""
        return self.sol.ts

    @property
    def y(self) -> np.ndarray:
        """``(n, len(t))``: the states at :attr:`t` (built on demand: the simulator mostly needs the last)."""
        d = self.sol
        return np.vstack([d.rows[:, 2:2 + d.n], d.y_end[None, :]]).T


class DOP853:
    """A compiled DOP853 for ``ydot = f(t, y, p)`` with an optional guard ``g(t, y, p)`` (a vector):
    each component is a terminal event crossing downwards (scipy's ``terminal=True, direction=-1``)."""

    def __init__(self, f: ca.Function, guard: ca.Function | None = None) -> None:
        n = self.n = f.nnz_in(1)
        ng = self.ng = guard.nnz_out(0) if guard is not None else 0
        SX = ca.SX
        t, h, t1, max_step = SX.sym("t"), SX.sym("h"), SX.sym("t1"), SX.sym("max_step")
        y, f0, p, tol = SX.sym("y", n), SX.sym("f0", n), SX.sym("p", f.nnz_in(2)), SX.sym("tol", 2)
        rtol, atol = tol[0], tol[1]

        def g_of(tt: Any, yy: Any) -> Any:
            return guard(tt, yy, p) if guard is not None else SX.zeros(0)

        # the step: 12 stages, the solution, the error norm, 3 dense stages, the dense coefficients, the guard
        K = [f0]
        for i in range(1, 12):                       # as scipy: y + (sum a_ij K_j) h
            K.append(f(t + C[i] * h, y + _combine(K, A[i]) * h, p))
        y_new = y + h * _combine(K, dict(enumerate(B)))
        f_new = f(t + h, y_new, p)
        K.append(f_new)
        scale = atol + ca.fmax(ca.fabs(y), ca.fabs(y_new)) * rtol
        e5, e3 = _combine(K, E5) / scale, _combine(K, E3) / scale
        n5, n3 = ca.dot(e5, e5), ca.dot(e3, e3)
        # scipy's norm |h| |e5|^2 / sqrt((|e5|^2 + 0.01 |e3|^2) n); the floor only guards 0/0 (error 0)
        err = ca.fabs(h) * n5 / ca.sqrt(ca.fmax(n5 + 0.01 * n3, 1e-300) * n)
        for a, c in zip(A_EXTRA, C_EXTRA):
            K.append(f(t + c * h, y + _combine(K, a) * h, p))
        dy = y_new - y
        F = [dy, h * f0 - dy, 2 * dy - h * (f_new + f0)] + [h * _combine(K, d) for d in D]
        # one packed output (one copy per step): err, g, y_new, f_new | the dense row t, h, y, F_0..F_6
        out = ca.vertcat(err, g_of(t + h, y_new), y_new, f_new, t, h, y, *F)
        self._step = _Buffered(ca.Function("dop853_step", [ca.vertcat(t, h, y, f0), p, tol], [out]))
        self._o_y, self._o_seg = 1 + ng, 1 + ng + 2 * n

        # the starting step (scipy's select_initial_step, order 7), f and the guard at the start
        length, rms = t1 - t, math.sqrt(n)
        sc = atol + ca.fabs(y) * rtol
        fy = f(t, y, p)
        d0, d1 = ca.norm_2(y / sc) / rms, ca.norm_2(fy / sc) / rms
        h0 = ca.fmin(ca.if_else(ca.logic_or(d0 < 1e-5, d1 < 1e-5), 1e-6, 0.01 * d0 / d1), length)
        d2 = ca.norm_2((f(t + h0, y + h0 * fy, p) - fy) / sc) / rms / h0
        h1 = ca.if_else(ca.logic_and(d1 <= 1e-15, d2 <= 1e-15), ca.fmax(1e-6, h0 * 1e-3),
                        (0.01 / ca.fmax(d1, d2)) ** (1.0 / 8.0))
        h_init = ca.fmin(ca.fmin(ca.fmin(100 * h0, h1), length), max_step)
        self._init = _Buffered(ca.Function("dop853_init", [ca.vertcat(t, t1, max_step, y), p, tol],
                                           [ca.vertcat(h_init, fy, g_of(t, y))]))

        # the dense output of one step (and the guard on it, for the root finder): t -> (g, y)(t)
        tt, seg = SX.sym("t"), SX.sym("seg", 2 + 8 * n)
        x, yd = (tt - seg[0]) / seg[1], SX.zeros(n)
        for k in range(6, -1, -1):                   # Hairer's CONTD8: alternating factors x and 1 - x
            yd = (yd + seg[2 + n + k * n:2 + n + (k + 1) * n]) * (x if k % 2 == 0 else 1 - x)
        yd = yd + seg[2:2 + n]
        self._dense = _Buffered(ca.Function("dop853_dense", [tt, seg, p], [ca.vertcat(g_of(tt, yd), yd)]))

    def _root(self, k: int, t_old: float, t_new: float, seg: np.ndarray) -> float:
        """Where guard ``k`` vanishes on the step's dense output (brentq to 4 eps, as scipy)."""
        d = self._dense
        d.args[1][:] = seg
        a, r, trigger = d.args[0], d.res[0], d.trigger

        def g(t: float) -> float:
            a[0] = t
            trigger()
            return float(r[k])
        try:
            return brentq(g, t_old, t_new, xtol=4 * EPS, rtol=4 * EPS)
        except ValueError:           # a root at a step's end, where the dense output's sign differs by rounding
            return t_old if g(t_old) <= 0 else t_new

    def solve(self, t0: float, t1: float, y0: Any, p: Any = (), rtol: float = 1e-3, atol: float = 1e-6,
              max_step: float = np.inf, max_rhs: int | None = None, events: bool = True) -> Solution:
        """Integrate from ``t0`` to ``t1 >= t0`` (or to the first event) with scipy's DOP853 control.

        ``max_rhs`` caps the right-hand-side evaluations (:class:`WorkLimit` beyond); ``events=False``
        ignores the guard."""
        t0, t1, max_step = float(t0), float(t1), float(max_step)
        if not t1 >= t0:
            raise ValueError(f"integration backwards is not supported (t0 = {t0}, t1 = {t1})")
        if not max_step > 0:
            raise ValueError("max_step must be positive")
        n, ng, st, ini = self.n, self.ng, self._step, self._init
        y = np.array(y0, float).reshape(n)
        pv = np.asarray(p, float).ravel()
        st.args[1][:] = ini.args[1][:] = self._dense.args[2][:] = pv
        st.args[2][:] = ini.args[2][:] = (rtol, atol)
        ini.args[0][:] = np.concatenate(([t0, t1, max_step], y))
        ini.trigger()
        z = st.args[0]
        z[2:2 + n], z[2 + n:] = y, ini.res[0][1:1 + n]
        h_abs = float(ini.res[0][0])
        use_events = events and ng > 0
        g = ini.res[0][1 + n:].tolist() if use_events else []
        nfev, nrej, o_y, o_seg = 2, 0, self._o_y, self._o_seg
        ts, rows, status, t, k_event = [t0], [], None, t0, -1
        while status is None:
            if t == t1:                                  # an empty interval (scipy's corner case)
                status = 0
                break
            min_step = 10 * abs(math.nextafter(t, math.inf) - t)
            h_abs = max_step if h_abs > max_step else (min_step if h_abs < min_step else h_abs)
            rejected = False
            while True:
                if h_abs < min_step:
                    status = -1
                    break
                t_new = t + h_abs
                if t_new > t1:
                    t_new = t1
                h = t_new - t
                h_abs = abs(h)
                z[0], z[1] = t, h
                st.trigger()
                nfev += RHS_PER_STEP
                if max_rhs is not None and nfev > max_rhs:
                    raise WorkLimit(f"more than {max_rhs} right-hand-side evaluations (at t = {t:.6g} of "
                                    f"[{t0:.6g}, {t1:.6g}], step {h_abs:.3g})")
                err = float(st.res[0][0])
                if err < 1:                              # accepted: scipy's factor, no growth after a rejection
                    factor = MAX_FACTOR if err == 0 else min(MAX_FACTOR, SAFETY * err ** ERROR_EXPONENT)
                    if rejected:
                        factor = min(1.0, factor)
                    h_abs *= factor
                    break
                h_abs *= max(MIN_FACTOR, SAFETY * err ** ERROR_EXPONENT)
                rejected = True
                nrej += 1
            if status == -1:
                break
            out = st.res[0].copy()
            rows.append(out)
            z[2:] = out[o_y:o_seg]
            t_old, t = t, t_new
            if t >= t1:
                status = 0
            if use_events:
                g_new = out[1:o_y].tolist()
                active = [k for k in range(ng) if g[k] >= 0 and g_new[k] <= 0]
                if active:                               # all events terminal: the first root ends the solve
                    roots = [(self._root(k, t_old, t, out[o_seg:]), k) for k in active]
                    t, k_event = min(roots)
                    status = 1
                g = g_new
            ts.append(t)
        R = np.array(rows)[:, o_seg:] if rows else np.zeros((0, 2 + 8 * n))
        dense = Dense(ts, R, rows[-1][o_y:o_y + n] if rows else y, self._dense)
        t_events = y_events = None
        if use_events:
            t_events = [np.array([t] if k == k_event else []) for k in range(ng)]
            y_events = [np.zeros((0, n)) for _ in range(ng)]
        if status == 1:                                  # the solve ends at the event, on the dense output
            dense.y_end = dense(t)
            y_events[k_event] = dense.y_end[None, :].copy()
        return Solution(sol=dense, t_events=t_events, y_events=y_events, status=status, message=MESSAGES[status],
                        nfev=nfev, nsteps=len(rows), nrejected=nrej)


def solve_ivp(f: ca.Function, t_span: tuple[float, float], y0: Any, p: Any = (), guard: ca.Function | None = None,
              **options: Any) -> Solution:
    """One-off convenience: build a :class:`DOP853` and solve (builders should keep the integrator)."""
    return DOP853(f, guard).solve(t_span[0], t_span[1], y0, p, **options)


__all__ = ["DOP853", "Dense", "Solution", "WorkLimit", "solve_ivp"]
