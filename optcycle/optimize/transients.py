"""Each corner copy's first cycles from the nominal fixed point, shot inside the joint NLP (docs/model.md
section 9).

A Monte-Carlo run starts on the nominal cycle with the integrators at zero. On a machine at a corner of the
set the first landing is then degrees off the target (7 deg at paper 10 deg), far outside the region where the
copy's linear certificate (at its own fixed point, with its own corrections) says anything; there the
proportional gains can drive the disk away instead of back (measured: the corner ``rc +10 %, I -10 %`` falls
in five cycles with the linear design's gains, survives with half of them). So the NLP shoots each copy's first
:data:`SCHEDULE` cycles as a run makes them: the first with the nominal plate ``p*``, then the law
``p_k = p* + K (m_k - s*) + K_i z_k``, ``z_{k+1} = z_k + e(m_k)``. Each cycle is valid (contact, the friction
cone at the set's lowest friction, clearance, apex, the landing-angle bound), and the copy's start-up cost (its
summed squared errors, which the linear design takes as ``x_0^T G x_0`` with the Gramian ``G``) counts the shot
cycles' own errors and the Gramian's tail from the last of them: the nonlinear start-up, where the linear one is
exact for a linear loop.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from ..feedback import FeedbackLaw, Integral
from ..layout import Layout
from ..problem import Problem
from ..simulator import PhaseError, Simulator
from ..transcription import Transcription
from .builders import Constraints, stage, validity

SCHEDULE = (3, 6)
"""Cycles shot per corner copy from the nominal fixed point: the first count, then the next where a corner's run
still falls with the first. Measured: at paper 10 deg the falling corner's divergence shows by the third landing
and three hold it; at rigid 5 deg the corner ``rc -10 %, I +10 %`` still fell in cycle 15 with three shot (at
their full share) and survives with six; six everywhere made paper 10 deg's shot NLP run past 20 minutes."""


@dataclass
class SymbolicLaw:
    """The NLP's law: the plate vector ``pv`` (its feedback entries at ``idx``), ``q0`` those entries,
    the gains and the nominal fixed point ``s0``; ``err_idx`` the integrated states."""

    pv: ca.SX
    idx: list[int]
    q0: ca.SX
    K: ca.SX
    Ki: ca.SX
    s0: ca.SX
    err_idx: list[int]

    def plate_vector(self, m: ca.SX, z: ca.SX) -> ca.SX:
        q = self.q0 + ca.mtimes(self.K, m - self.s0) + ca.mtimes(self.Ki, z)
        entries = ca.vertsplit(self.pv)
        for k, i in enumerate(self.idx):
            entries[i] = q[k]
        return ca.vertcat(*entries)


def shoot(V: Layout, C: Constraints, tr: Transcription, plate_of: Any, law: SymbolicLaw, problem: Problem,
          model: str, par: dict[str, Any], x_of: Any, Gs: ca.SX, Qe: np.ndarray, th_max: float, pre: str,
          cycles: int, own: tuple[ca.SX, ca.SX]) -> tuple[ca.SX, ca.SX]:
    """Add copy ``pre``'s first ``cycles`` cycles from ``law.s0`` with the integrators at zero, as a Monte-Carlo
    run starts, or, with the parameter ``approach`` a below 1, from ``a`` of the way there from the copy's own
    cycle (``own``: its fixed point and steady integrator state, where the run stays put at a = 0: a homotopy
    whose every step starts near a feasible run; at a = 1 the start is exactly ``law.s0`` and zero). Each
    cycle is on the copy's transcription ``tr``
    (built without sensitivities: nothing here needs the monodromy). ``plate_of`` maps a plate vector to a
    :class:`~optcycle.plates.Plate`, ``x_of(m, z)`` gives the copy's scaled error, ``Gs`` and ``Qe`` are the
    copy's start-up Gramian and weights. Returns the landing angles (rad) and the start-up's summed squared
    errors: the shot cycles' own, then the Gramian's linear tail from the last one,
    ``sum_{k<N} x_k^T Q x_k + x_N^T G x_N`` (for the linear loop exactly ``x_0^T G x_0``)."""
    rest = 1 - par["approach"]
    m, z = law.s0 - rest * (law.s0 - own[0]), rest * own[1]
    thetas, total = [], 0
    for k in range(cycles):
        x = x_of(m, z)
        total = total + ca.mtimes([x.T, Qe, x])
        p_k = law.plate_vector(m, z)
        plate_k = plate_of(p_k)
        w = ca.SX.sym(f"{pre}tr{k}.w", tr.w.numel())           # its own unknowns: one transcription serves all
        V.extend(tr.layout, f"{pre}tr{k}.cycle", {name: w[tr.layout.slice(name)] for name in tr.layout})
        out = tr.function().call({"s": m, "p": p_k, "w": w})
        C.eq(f"{pre}tr{k}.shooting", out["gaps"])
        m_next = V.add(f"{pre}tr{k}.s", ca.SX.sym(f"{pre}tr{k}.s", 3), [-th_max, -ca.inf, -ca.inf],
                       [th_max, ca.inf, ca.inf])
        C.eq(f"{pre}tr{k}.landing", out["s_next"] - m_next)
        out = stage(C, out, plate_k, problem, False, f"{pre}tr{k}.")
        validity(C, out, plate_k, {**par, "mu": par["mu_low"]}, model, f"{pre}tr{k}.")
        z = z + (m - law.s0)[law.err_idx]
        m = m_next
        thetas.append(m[0])
    x = x_of(m, z)
    return ca.vertcat(*thetas), total + ca.mtimes([x.T, Gs, x])


def start_values(sim: Simulator, tr: Transcription, law: FeedbackLaw, s0: np.ndarray, pre: str, cycles: int,
                 z0: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """The shot cycles' start: the run the law makes from ``s0`` (no noise), its integrators from ``z0`` (default
    zero). A cycle that cannot be simulated repeats the last one that could (IPOPT starts from there)."""
    ctl = law.controller(None if z0 is None else np.asarray(z0, float))
    s, values, last = np.asarray(s0, float), {}, None
    for k in range(cycles):
        try:
            rec = sim.cycle_map(s, ctl.plate(s), strict=False)
            last = (tr.initial_w(rec), np.asarray(rec.s1, float))
        except PhaseError:
            if last is None:
                raise
        w, s = last
        values.update({f"{pre}tr{k}.cycle.{n}": v for n, v in tr.layout.unpack(w).items()})
        values[f"{pre}tr{k}.s"] = s
    return values


def law_of(fb_params: tuple[str, ...], errors: tuple[str, ...], K: np.ndarray, Ki: np.ndarray, s0: np.ndarray,
           plate) -> FeedbackLaw:
    """The numeric law of gains ``K``, ``K_i`` about ``(s0, plate)``."""
    return FeedbackLaw(tuple(fb_params), np.asarray(K, float), np.asarray(s0, float), plate,
                       Integral(tuple(errors), np.asarray(Ki, float)))


__all__ = ["SCHEDULE", "SymbolicLaw", "law_of", "shoot", "start_values"]
