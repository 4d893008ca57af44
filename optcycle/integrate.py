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

import math
from dataclasses import dataclass, field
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
    return sum((w * K[j] for j, w in row.items() if w != 0.0), ca.SX.zeros(K[0].shape))


class Dense:
    """Piecewise dense output of a solve, evaluated like scipy's ``OdeSolution`` (a point on a step
    boundary belongs to the earlier step; outside the span the nearest step's polynomial is used)."""

    def __init__(self, ts: np.ndarray, t_old: np.ndarray, h: np.ndarray, y_old: np.ndarray, F: np.ndarray) -> None:
        self.ts, self.t_old, self.h, self.y_old, self.F = ts, t_old, h, y_old, F   # F: (steps, 7, n)

    def __call__(self, t: Any) -> np.ndarray:
        """``y(t)``: shape ``(n,)`` for a scalar ``t``, ``(n, len(t))`` for an array."""
        t = np.asarray(t, float)
        m = len(self.h)
        if m == 0:
            return self.y_old[0].copy() if t.ndim == 0 else np.repeat(self.y_old[0][:, None], t.size, 1)
        i = np.clip(np.searchsorted(self.ts, t, side="left") - 1, 0, m - 1)
        x = (t - self.t_old[i]) / self.h[i]
        F = self.F[i]
        if t.ndim:
            x = x[:, None]
        y = np.zeros(F.shape[:-2] + F.shape[-1:])
        for k in range(6, -1, -1):          # Hairer's CONTD8: alternating factors x and 1 - x
            y += F[..., k, :]
            y *= x if k % 2 == 0 else 1 - x
        y += self.y_old[i]
        return y.T


@dataclass
class Solution:
    """What a solve returns: the fields of scipy's ``OdeResult`` that the simulator uses."""

    t: np.ndarray
    y: np.ndarray                     # (n, len(t)): states at the accepted steps' ends (the event last)
    sol: Dense
    t_events: list[np.ndarray] | None
    y_events: list[np.ndarray] | None
    status: int
    message: str
    nfev: int = 0
    nsteps: int = 0
    nrejected: int = 0
    stats: dict[str, int] = field(default_factory=dict)

    @property
    def success(self) -> bool:
        return self.status >= 0


class DOP853:
    """A compiled DOP853 for ``ydot = f(t, y, p)`` with an optional guard ``g(t, y, p)`` (a vector):
    each component is a terminal event crossing downwards (scipy's ``terminal=True, direction=-1``)."""

    def __init__(self, f: ca.Function, guard: ca.Function | None = None) -> None:
        self.n, self.np = f.nnz_in(1), f.nnz_in(2)
        self.ng = guard.nnz_out(0) if guard is not None else 0
        n, SX = self.n, ca.SX
        t, h, rtol, atol = SX.sym("t"), SX.sym("h"), SX.sym("rtol"), SX.sym("atol")
        y, f0, p = SX.sym("y", n), SX.sym("f0", n), SX.sym("p", self.np)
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
        g_new = guard(t + h, y_new, p) if guard is not None else SX.zeros(0)
        # one packed output: a single copy per step
        out = ca.vertcat(y_new, f_new, err, g_new, *F)
        self._step = _Buffered(ca.Function("dop853_step", [ca.vertcat(t, h, y, f0), p, ca.vertcat(rtol, atol)],
                                           [out]))
        ty, tt = SX.sym("y", n), SX.sym("t")
        self._rhs = _Buffered(ca.Function("rhs", [tt, ty, p], [f(tt, ty, p)]))
        if guard is not None:
            self._guard = _Buffered(ca.Function("guard", [tt, ty, p], [guard(tt, ty, p)]))
            # the guard on the dense output, for the root finder: t -> g(t, y(t))
            t_old, hh, y_old, FF = SX.sym("t_old"), SX.sym("h"), SX.sym("y_old", n), SX.sym("F", n, 7)
            x, yd = (tt - t_old) / hh, SX.zeros(n)
            for k in range(6, -1, -1):
                yd = (yd + FF[:, k]) * (x if k % 2 == 0 else 1 - x)
            self._gdense = _Buffered(ca.Function("guard_dense", [tt, ca.vertcat(t_old, hh, y_old, FF[:]), p],
                                                 [guard(tt, yd + y_old, p)]))

    # --- building blocks ---------------------------------------------------------------------------
    def _f(self, t: float, y: np.ndarray) -> np.ndarray:
        r = self._rhs
        r.args[0][0] = t
        r.args[1][:] = y
        r.trigger()
        return r.res[0].copy()

    def _g(self, t: float, y: np.ndarray) -> np.ndarray:
        g = self._guard
        g.args[0][0] = t
        g.args[1][:] = y
        g.trigger()
        return g.res[0].copy()

    def _initial_step(self, t0: float, y0: np.ndarray, f0: np.ndarray, t1: float, max_step: float,
                      rtol: float, atol: float) -> float:
        """Hairer's starting step (scipy's ``select_initial_step``): one extra right-hand side."""
        length = abs(t1 - t0)
        if length == 0.0:
            return 0.0
        scale = atol + np.abs(y0) * rtol
        rms = math.sqrt(self.n)
        d0, d1 = np.linalg.norm(y0 / scale) / rms, np.linalg.norm(f0 / scale) / rms
        h0 = 1e-6 if d0 < 1e-5 or d1 < 1e-5 else 0.01 * d0 / d1
        h0 = min(h0, length)
        f1 = self._f(t0 + h0, y0 + h0 * f0)
        d2 = np.linalg.norm((f1 - f0) / scale) / rms / h0
        if d1 <= 1e-15 and d2 <= 1e-15:
            h1 = max(1e-6, h0 * 1e-3)
        else:
            h1 = (0.01 / max(d1, d2)) ** (1.0 / 8.0)
        return min(100 * h0, h1, length, max_step)

    def _root(self, k: int, t_old: float, t_new: float, seg: np.ndarray) -> float:
        """Where guard ``k`` vanishes on the step's dense output (brentq to 4 eps, as scipy)."""
        gd = self._gdense
        gd.args[1][:] = seg

        def g(t: float) -> float:
            gd.args[0][0] = t
            gd.trigger()
            return float(gd.res[0][k])
        return brentq(g, t_old, t_new, xtol=4 * EPS, rtol=4 * EPS)

    # --- a solve ----------------------------------------------------------------------------------
    def solve(self, t0: float, t1: float, y0: Any, p: Any = (), rtol: float = 1e-3, atol: float = 1e-6,
              max_step: float = np.inf, max_rhs: int | None = None, events: bool = True) -> Solution:
        """Integrate from ``t0`` to ``t1 > t0`` (or to the first event) with scipy's DOP853 control.

        ``max_rhs`` caps the right-hand-side evaluations (:class:`WorkLimit` beyond); ``events=False``
        ignores the guard."""
        if not t1 >= t0:
            raise ValueError(f"integration backwards is not supported (t0 = {t0}, t1 = {t1})")
        if not max_step > 0:
            raise ValueError("max_step must be positive")
        n = self.n
        y = np.array(y0, float).reshape(n)
        st = self._step
        st.args[1][:] = np.asarray(p, float).ravel()
        st.args[2][:] = (rtol, atol)
        self._rhs.args[2][:] = st.args[1]
        z = st.args[0]
        t, f = float(t0), self._f(t0, y)
        nfev, nsteps, nrej = 1, 0, 0
        h_abs = self._initial_step(t, y, f, t1, max_step, rtol, atol)
        nfev += 1
        use_events = events and self.ng > 0
        if use_events:
            self._guard.args[2][:] = st.args[1]
            self._gdense.args[2][:] = st.args[1]
            g = self._g(t, y)
            t_events: list[list[float]] | None = [[] for _ in range(self.ng)]
            y_events: list[list[np.ndarray]] | None = [[] for _ in range(self.ng)]
        else:
            t_events = y_events = None
        ts, ys, segs = [t], [y], []
        status = None
        i_err, i_g, i_F = 2 * n, 2 * n + 1, 2 * n + 1 + self.ng
        while status is None:
            if t == t1:                                  # an empty interval (scipy's corner case)
                status = 0
                break
            min_step = 10 * abs(np.nextafter(t, np.inf) - t)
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
                z[0], z[1], z[2:2 + n], z[2 + n:] = t, h, y, f
                st.trigger()
                nfev += RHS_PER_STEP
                if max_rhs is not None and nfev > max_rhs:
                    raise WorkLimit(f"more than {max_rhs} right-hand-side evaluations (at t = {t:.6g} of "
                                    f"[{t0:.6g}, {t1:.6g}], step {h_abs:.3g})")
                out = st.res[0]
                err = out[i_err]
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
            out = out.copy()
            nsteps += 1
            segs.append((t, h, y, out[i_F:]))
            t_old, t, y, f = t, t_new, out[:n], out[n:2 * n]
            if t >= t1:
                status = 0
            if use_events:
                g_new = out[i_g:i_F]
                active = np.nonzero((g >= 0) & (g_new <= 0))[0]
                if active.size:
                    seg = np.concatenate(([t_old, h], segs[-1][2], segs[-1][3]))
                    roots = [self._root(int(k), t_old, t, seg) for k in active]
                    j = int(np.argmin(roots))                # all events terminal: the first one ends it
                    te = roots[j]
                    t_events[int(active[j])].append(te)
                    status, t = 1, te
                g = g_new
            ys.append(y)
            ts.append(t)
        dense = self._dense(ts, segs, y)
        if status == 1:
            k = next(i for i, v in enumerate(t_events) if v)
            ys[-1] = dense(ts[-1])
            y_events[k].append(ys[-1])
        return Solution(
            t=np.array(ts), y=np.array(ys).T, sol=dense,
            t_events=None if t_events is None else [np.array(v) for v in t_events],
            y_events=None if y_events is None else [np.array(v).reshape(-1, n) for v in y_events],
            status=status, message=MESSAGES[status], nfev=nfev, nsteps=nsteps, nrejected=nrej)

    def _dense(self, ts: list[float], segs: list, y_end: np.ndarray) -> Dense:
        n = self.n
        if not segs:
            return Dense(np.array(ts), np.zeros(0), np.zeros(0), y_end[None, :], np.zeros((0, 7, n)))
        t_old = np.array([s[0] for s in segs])
        h = np.array([s[1] for s in segs])
        y_old = np.array([s[2] for s in segs])
        F = np.array([s[3] for s in segs]).reshape(len(segs), 7, n)   # packed F_0 .. F_6
        return Dense(np.array(ts), t_old, h, y_old, F)


def solve_ivp(f: ca.Function, t_span: tuple[float, float], y0: Any, p: Any = (), guard: ca.Function | None = None,
              **options: Any) -> Solution:
    """One-off convenience: build a :class:`DOP853` and solve (builders should keep the integrator)."""
    return DOP853(f, guard).solve(t_span[0], t_span[1], y0, p, **options)


__all__ = ["DOP853", "Dense", "Solution", "WorkLimit", "solve_ivp"]
