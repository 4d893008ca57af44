"""Robust design for a problem with an uncertainty set (MODEL.md section 8), in three steps:

1. the blind (open-loop) optimum at the target, nominal model: a plate motion nearly stable by itself;
2. the robust plate NLP (:class:`~optcycle.optimize.nlp.CycleNLP` with ``plate_only``): the nominal cycle and
   a copy per scenario of the set (the corners of the relative errors, the models that must hold), sharing
   the plate motion, each with its own orbit and fixed point at the target (its own corrected parameters,
   as the integral action will hold them), the worst copy's open-loop radius minimised (an epigraph), every
   copy valid with the friction margin and within the limits;
3. the gains (:mod:`.gains`): ``K`` and ``K_i`` together on every copy's augmented map, radius below
   ``design.rho_max``, the H2 cost of the declared noise and jitter.

One NLP with the gains inside did not converge (the prototype's finding and ours: IPOPT leaves the shooting
equations and slides the integral gains to zero); the plate NLP with the copies, then the gains on their
exact linear maps, does.
"""

from __future__ import annotations

import math

import numpy as np

from ..feedback import FeedbackLaw, Integral
from ..plates import Plate
from ..simulator import PhaseError, Simulator
from .gains import CopyLin, GainProblem, design as design_gains
from .nlp import CycleNLP, Solution, lqr_gains

FD_STATE = np.array([1e-5, 1e-4, 1e-5])
FD_PARAM = 1e-6
JITTER = ("dt1", "dt2")


def _ratios(rec) -> np.ndarray:
    return np.array([rec.roll_friction_ratio, rec.hop_friction_ratio])


def linearise_copy(sim: Simulator, s: np.ndarray, p: Plate, params: tuple[str, ...], jitter: tuple[str, ...],
                   A: np.ndarray, B: np.ndarray) -> CopyLin:
    """A copy's linear data: ``A``, ``B`` from the NLP; how jitter moves the state and how the friction ratios
    move, by central differences of the simulator at the copy's orbit."""
    def at(ds=None, dp=None):
        pp = p.replace(**dp) if dp else p
        rec = sim.cycle_map(s + (0 if ds is None else ds), pp)
        return rec.s1, _ratios(rec)

    Rs = np.zeros((2, 3))
    for i in range(3):
        e = np.zeros(3)
        e[i] = FD_STATE[i]
        Rs[:, i] = (at(ds=e)[1] - at(ds=-e)[1]) / (2 * FD_STATE[i])

    def param_cols(names):
        Bs, Rr = np.zeros((3, len(names))), np.zeros((2, len(names)))
        for i, k in enumerate(names):
            hi, lo = at(dp={k: p[k] + FD_PARAM}), at(dp={k: p[k] - FD_PARAM})
            Bs[:, i] = (hi[0] - lo[0]) / (2 * FD_PARAM)
            Rr[:, i] = (hi[1] - lo[1]) / (2 * FD_PARAM)
        return Bs, Rr
    _, Rp = param_cols(params)
    B_jit, Rj = param_cols(jitter)
    return CopyLin(A=A, B=B, B_jit=B_jit, Rs=Rs, Rp=Rp, Rj=Rj)


def gains_for(nlp: CycleNLP, sol: Solution) -> tuple[np.ndarray, np.ndarray | None, dict]:
    """``K`` and ``K_i`` for the robust plate of ``sol`` (a solution of the plate NLP)."""
    pb = nlp.problem
    unc = pb.uncertainty
    ev = nlp.outputs.call({"x": sol.x, "par": nlp._par0})
    jitter = tuple(k for k in JITTER if unc is not None and getattr(unc.jitter, k) > 0 and k in sol.plate)
    copies = []
    for j in range(len(nlp.scenarios)):
        s_j = np.asarray(sol.values["s" if j == 0 else f"sc{j}.s"], float)
        A = np.asarray(ev["M" if j == 0 else f"M{j}"])
        B = np.asarray(ev["B" if j == 0 else f"B{j}"])
        copies.append(linearise_copy(Simulator(nlp.cycles[j]), s_j, nlp.copy_plate(sol, j), nlp.fb_params, jitter,
                                     A, B))
    scales = np.array(pb.design.scales.vector())
    gp = GainProblem(copies=copies, sigma_noise=np.array(unc.noise.vector()),
                     sigma_jitter=np.array([getattr(unc.jitter, k) for k in jitter]), err_idx=nlp.err_idx,
                     scales=scales, kmax=pb.feedback.max_correction, rho_max=pb.design.rho_max)
    def lqr(c):
        K, Ki = lqr_gains(pb, nlp.err_idx, c.A, c.B)
        return K, (np.zeros((len(nlp.fb_params), 0)) if Ki is None else Ki)
    K0, Ki0 = lqr(copies[0])
    K, Ki, info = design_gains(gp, K0, Ki0, starts=[lqr(c) for c in copies[1:]])
    return K, (Ki if nlp.err_idx else None), info


def law_of(nlp: CycleNLP, sol: Solution, K: np.ndarray, Ki: np.ndarray | None) -> FeedbackLaw:
    integral = None if Ki is None else Integral(tuple(nlp.integral.errors), Ki)
    return FeedbackLaw(nlp.fb_params, K, np.asarray(sol.values["s"], float), sol.plate, integral)


def gain_text(info: dict) -> str:
    worst = max(info["radii"]) if info["radii"] else math.nan
    sd = max(info["sd_theta_deg"]) if info["sd_theta_deg"] else math.nan
    n = len(info["radii"])
    return (f"gains by H2 on {n} cop{'ies' if n > 1 else 'y'} ({info['status'].replace('_', ' ').lower()}, "
            f"worst closed-loop radius {worst:.3g}, predicted sd(theta) up to {sd:.3g} deg)")


__all__ = ["gain_text", "gains_for", "law_of", "linearise_copy"]
