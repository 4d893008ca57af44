"""Robust design for a problem with an uncertainty set (docs/model.md sections 8, 9), in three steps:

1. the blind (open-loop) optimum at the target, nominal model: a plate motion nearly stable by itself;
2. the robust plate NLP (:class:`~optcycle.optimize.nlp.CycleNLP` with ``plate_only``): the nominal cycle and
   a copy per scenario of the set (the corners of the relative errors, the models that must hold), sharing
   the plate motion, each with its own orbit and fixed point at the target (its own corrected parameters,
   as the integral action will hold them), the worst copy's open-loop radius minimised (an epigraph), every
   copy valid with the friction margin and within the limits;
3. the gains (:mod:`.gains`): ``K`` and ``K_i`` together by the gain NLP on every copy's linear data
   (:func:`gain_problem`), every radius certified below ``design.rho_max``; where the predicted spreads break a
   limit, the plate again with that limit backed off (:func:`backed_off`); where no gain reaches a mode, the
   mode and the parameters that would reach it named (:func:`unreachable`).

The joint NLP (:mod:`.joint`) then chooses plate and gains together, started from these (docs/model.md section 9).
"""

from __future__ import annotations

import math

import numpy as np

from ..checks import CHECKS
from ..plates import Plate
from ..problem import Problem
from ..simulator import Simulator
from .gains import FRICTION_ROWS, SIGMAS, CopyLin, GainProblem, Rows, design as design_gains, selector as gains_selector
from .nlp import CycleNLP, Solution, lqr_gains
from .prediction import broken, predicted
from .scenarios import weights

FD_STATE = np.array([1e-5, 1e-4, 1e-5])
FD_PARAM = 1e-6
JITTER = ("dt1", "dt2")
LQR_SLOWDOWN = (0.98, 0.9, 1.0)
"""The gain search starts from the LQR of the copies' mean map and of every copy's, slowed to these fractions of
``rho_max`` (and the plain LQR): each certifies its own map below ``rho_max``; the best that certifies every copy
is the start (:func:`.gains.design` certifies one first when none does)."""


def limited_quantities(problem: Problem) -> list[tuple[str, str, float]]:
    """``(quantity, key, limit)`` of every check a problem-file limit bounds from above (:data:`CHECKS`; the
    friction ratio as the roll's and the hop's; the segments' jerk where ``limits.jerk`` is set)."""
    out = []
    for spec in CHECKS:
        limit = spec.limit(problem)
        if not spec.key or spec.sense != "<=" or limit is None:
            continue
        names = FRICTION_ROWS if spec.attr == "max_friction_ratio" else (spec.attr,)
        out += [(name, spec.key, float(limit)) for name in names]
    return out


def _param_column(sim: Simulator, s: np.ndarray, p: Plate, k: str, names: list[str]) -> tuple[np.ndarray, np.ndarray]:
    """``d s1 / d p_k`` and the named quantities' ``d q / d p_k`` at ``(s, p)``, by central differences."""
    hi, lo = (sim.cycle_map(s, p.replace(**{k: p[k] + sgn * FD_PARAM})) for sgn in (1.0, -1.0))
    return ((hi.s1 - lo.s1) / (2 * FD_PARAM),
            np.array([hi.quantities[n] - lo.quantities[n] for n in names]) / (2 * FD_PARAM))


def linearise_copy(sim: Simulator, s: np.ndarray, p: Plate, params: tuple[str, ...], jitter: tuple[str, ...],
                   A: np.ndarray, B: np.ndarray, name: str = "") -> CopyLin:
    """A copy's linear data: ``A``, ``B`` from the NLP; how jitter moves the state and how every limited
    quantity moves with the state, the corrections and the jitter, by central differences of the simulator at
    the copy's orbit."""
    rows = limited_quantities(sim.cycle.problem)
    names = [r[0] for r in rows]

    def at(ds=None):
        rec = sim.cycle_map(s + (0 if ds is None else ds), p)
        return rec.s1, np.array([rec.quantities[n] for n in names])

    values = at()[1]
    Rs = np.zeros((len(names), 3))
    for i in range(3):
        e = np.zeros(3)
        e[i] = FD_STATE[i]
        Rs[:, i] = (at(ds=e)[1] - at(ds=-e)[1]) / (2 * FD_STATE[i])

    def param_cols(keys):
        Bs, Rr = np.zeros((3, len(keys))), np.zeros((len(names), len(keys)))
        for i, k in enumerate(keys):
            Bs[:, i], Rr[:, i] = _param_column(sim, s, p, k, names)
        return Bs, Rr
    _, Rp = param_cols(params)
    B_jit, Rj = param_cols(jitter)
    lin = Rows(names=names, keys=[r[1] for r in rows], values=values, limits=np.array([r[2] for r in rows]),
               Rs=Rs, Rp=Rp, Rj=Rj)
    return CopyLin(A=A, B=B, B_jit=B_jit, rows=lin, name=name)


def gain_problem(nlp: CycleNLP, sol: Solution, maps: list[tuple[np.ndarray, np.ndarray]] | None = None
                 ) -> GainProblem:
    """The gain NLP's data for the robust plate of ``sol`` (a solution of the plate NLP; or of the joint NLP,
    :mod:`.joint`, whose copies' ``(A_j, B_j)`` are ``maps``)."""
    pb = nlp.problem
    unc = pb.uncertainty
    if maps is None:
        ev = nlp.outputs.call({"x": sol.x, "par": nlp._par0})
        maps = [(np.asarray(ev["M" if j == 0 else f"M{j}"]), np.asarray(ev["B" if j == 0 else f"B{j}"]))
                for j in range(len(nlp.scenarios))]
    jitter = tuple(k for k in JITTER if unc is not None and getattr(unc.jitter, k) > 0 and k in sol.plate)
    copies = []
    s0 = np.asarray(sol.values["s"], float)
    q0 = np.array([sol.plate[k] for k in nlp.fb_params])
    for j, sc in enumerate(nlp.scenarios):
        s_j = np.asarray(sol.values["s" if j == 0 else f"sc{j}.s"], float)
        A, B = maps[j]
        p_j = nlp.copy_plate(sol, j)
        lin = linearise_copy(Simulator(nlp.cycles[j]), s_j, p_j, nlp.fb_params, jitter, A, B,
                             "nominal" if j == 0 else f"sc{j}")
        lin.ds0, lin.dq = s0 - s_j, np.array([p_j[k] for k in nlp.fb_params]) - q0
        copies.append(lin)
    return GainProblem(copies=copies, sigma_noise=np.array(unc.noise.vector()),
                       sigma_jitter=np.array([getattr(unc.jitter, k) for k in jitter]), err_idx=nlp.err_idx,
                       scales=np.array(pb.design.scales.vector()), kmax=pb.feedback.max_correction,
                       rho_max=pb.design.rho_max, transient=unc.monte_carlo.transient, cycles=unc.monte_carlo.cycles,
                       weights=weights(nlp.scenarios))


def gains_for(nlp: CycleNLP, sol: Solution) -> tuple[np.ndarray, np.ndarray | None, dict]:
    """``K`` and ``K_i`` for the robust plate of ``sol`` (a solution of the plate NLP)."""
    gp = gain_problem(nlp, sol)
    K, Ki, info = gains_of(gp, nlp.problem, nlp.err_idx)
    if not max(info["radii"]) < gp.rho_max:
        info["unreachable"] = unreachable(nlp, sol, gp)
    return K, (Ki if nlp.err_idx else None), info


def gains_of(gp: GainProblem, problem: Problem, err_idx: list[int]) -> tuple[np.ndarray, np.ndarray, dict]:
    """The gain NLP on the copies' linear data ``gp``, from LQR starts (:data:`LQR_SLOWDOWN`), and what the linear
    model predicts at its gains (:func:`.prediction.predicted`)."""
    starts = []
    mean = CopyLin(A=np.mean([c.A for c in gp.copies], axis=0), B=np.mean([c.B for c in gp.copies], axis=0),
                   B_jit=gp.copies[0].B_jit, rows=gp.copies[0].rows)
    for c in [mean, *gp.copies]:
        for f in LQR_SLOWDOWN:
            K, Ki = lqr_gains(problem, err_idx, c.A, c.B, rho=f * gp.rho_max if f < 1 else 1.0)
            starts.append((K, np.zeros((gp.nfb, 0)) if Ki is None else Ki))
    K, Ki, info = design_gains(gp, starts)
    return K, Ki, {**info, **predicted(gp, K, Ki)}


PBH_TOL = 1e-6
"""A mode is out of the corrected parameters' reach when ``[z I - A, B]`` (scaled coordinates, the input scaled
by its largest column) loses rank: its smallest singular value below this (the Popov-Belevitch-Hautus test; a rank test, so
that repeated multipliers, as the neutral position and the integrators at 1, are judged right)."""


def _rank_deficient(Aa: np.ndarray, Ba: np.ndarray, lam: complex) -> bool:
    cols = Ba / max(float(np.max(np.linalg.norm(Ba, axis=0))), 1e-300)      # one scale: a null column stays null
    M = np.hstack([lam * np.eye(Aa.shape[0]) - Aa, cols])
    return bool(np.linalg.svd(M, compute_uv=False)[-1] < PBH_TOL)


def _unreachable_text(lam: complex, params: tuple[str, ...], reach: list[str]) -> str:
    z = f"{lam.real:+.4g}" + (f"{lam.imag:+.3g}j" if abs(lam.imag) > 1e-9 else "")
    return (f"the multiplier {z} (|z| = {abs(lam):.4g}) is out of reach of feedback on {', '.join(params)} "
            "(feedback.parameters)" + (f"; feedback on {', '.join(reach)} would reach it" if reach else
                                       "; no other plate parameter with bounds reaches it either"))


def unreachable(nlp: CycleNLP, sol: Solution, gp: GainProblem) -> list[str]:
    """The slow modes (``|z| >= rho_max``) of each copy's augmented map that no gain on the declared feedback
    parameters can move (PBH rank test), and which other plate parameters with design bounds would reach them
    (their ``dP/dp`` by central differences of the simulator)."""
    out = []
    ne = len(nlp.err_idx)
    sc = np.concatenate([gp.scales, np.asarray(gp.scales)[nlp.err_idx]])
    for j, c in enumerate(gp.copies):
        Aa = np.block([[c.A, np.zeros((3, ne))], [gains_selector(nlp.err_idx), np.eye(ne)]]) * sc[None, :] / sc[:, None]
        Ba = np.vstack([c.B, np.zeros((ne, c.B.shape[1]))]) / sc[:, None]
        seen: list[complex] = []
        for lam in np.linalg.eigvals(Aa):
            if abs(lam) < gp.rho_max or any(abs(lam - z) < 1e-6 for z in seen) or not _rank_deficient(Aa, Ba, lam):
                continue
            seen.append(lam)
            sim, p_j = Simulator(nlp.cycles[j]), nlp.copy_plate(sol, j)
            s_j = np.asarray(sol.values["s" if j == 0 else f"sc{j}.s"], float)
            reach = []
            for k in nlp.problem.free_parameters():
                if k in nlp.fb_params:
                    continue
                b, _ = _param_column(sim, s_j, p_j, k, [])
                if not _rank_deficient(Aa, np.hstack([Ba, np.concatenate([b, np.zeros(ne)])[:, None] / sc[:, None]]), lam):
                    reach.append(k)
            out.append((c.name or str(j), _unreachable_text(lam, nlp.fb_params, reach)))
    grouped: dict[str, list[str]] = {}
    for name, what in out:
        grouped.setdefault(what, []).append(name)
    return [f"cop{'ies' if len(names) > 1 else 'y'} {', '.join(names)}: {what}" for what, names in grouped.items()]


BACKOFF_ROUNDS = 2
"""Plate NLP re-solves with limits backed off by the predicted spreads, at most."""


def backed_off(problem: Problem, info: dict) -> Problem | None:
    """The problem whose limits leave room for the spreads the gains predict (the back-off of robust MPC): each
    ``limits.*`` key the chance constraints break lowered by the largest ``value + 3 sd - limit`` among its
    rows, the friction margin raised likewise; ``None`` when no row is broken. The NLP applies one limit per key
    to every segment, so the back-off is the worst row's."""
    rows = broken(info)
    if not rows:
        return None
    lim, design = problem.limits.model_dump(), problem.design.model_dump()
    for r in rows:
        excess = r["value"] + SIGMAS * r["sd"] - r["limit"]
        if r["key"] == "object.mu":
            mu = problem.object.mu
            design["friction_margin"] = min(0.9, max(design["friction_margin"], 1 - (r["value"] - excess) / mu))
        elif r["key"].startswith("limits."):
            k = r["key"].split(".", 1)[1]
            base = getattr(problem.limits, k)
            if base - 1.05 * excess > 0:                # a limit the spread alone exceeds is left as it is
                lim[k] = min(lim[k], base - 1.05 * excess)
    return problem.with_changes(limits=lim, design=design)


def gain_text(info: dict) -> str:
    worst = max(info["radii"]) if info["radii"] else math.nan
    sd = max(info["sd_theta_deg"]) if info["sd_theta_deg"] else math.nan
    n = len(info["radii"])
    held = broken(info)
    chance = ("every limit held at mean + 3 sd" if not held else
              "mean + 3 sd beyond " + ", ".join(f"{r['key']} ({r['quantity']}, copy {r['copy']})" for r in held[:3]))
    if not info["status"].startswith("Solve"):
        chance = info.get("note") or "no prediction"
    text = (f"gains by the H2 NLP on {n} cop{'ies' if n > 1 else 'y'} ({info['status']}, {info['iterations']} "
            f"iterations; worst closed-loop radius {worst:.3g}, predicted sd(theta) up to {sd:.3g} deg; {chance})")
    return text + "".join(f"; {u}" for u in info.get("unreachable", []))


__all__ = ["BACKOFF_ROUNDS", "PBH_TOL", "backed_off", "gain_problem", "gain_text", "gains_for", "gains_of", "limited_quantities",
           "linearise_copy", "unreachable"]
