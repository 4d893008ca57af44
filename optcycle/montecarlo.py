"""Monte-Carlo verification: what a robot would see (docs/model.md section 8).

Each run draws the object's parameters within the problem's uncertainty set (``rc``, ``I``, ``r``
uniform within their relative errors, ``mu`` uniform within its range) and simulates cycles from the
designed fixed point with the independent simulator: every cycle the controller measures the section
state with Gaussian sensing noise and computes the next plate parameters from the designed law (the
nominal ``p*``, ``s*``, ``K``, ``K_i``); the stage executes them with Gaussian timing jitter on ``dt1``
and ``dt2``. A run *fails* when a cycle cannot go on (the disk drops: no lift-off, a landing beyond the
collision map, ...); a cycle *slips* when ``|f|/N`` exceeds the run's ``mu`` where ``N >= n_min``.

Runs are seeded by ``(seed, run)``, so the figures do not depend on how the runs are spread over
workers. Work is plain data in and out (:func:`run_one`), so it runs on a Dask cluster unchanged.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable, Iterable, Sequence

import numpy as np

from .problem import ObjectSpec, Problem
from .problem.sections import UNCERTAIN
from .result import Result

MC_RTOL, MC_ATOL = 1e-9, 1e-11
"""The Monte-Carlo's integration tolerances: statistics need less than the fixed-point verification."""
MC_SAMPLES = 121
"""Force samples per contact phase in the Monte-Carlo."""


@dataclass(frozen=True)
class Draw:
    """One run's machine: the object it really has and the friction it really meets."""

    model: str
    obj: ObjectSpec
    mu: float
    rel: dict[str, float]          # the drawn relative errors


def _machine(problem: Problem, model: str, rel: dict[str, float], mu: float) -> Draw:
    obj = problem.object
    values = {**obj.model_dump(), "I": obj.inertia}
    for k in UNCERTAIN:
        values[k] = values[k] * (1 + rel[k])
    values["mu"] = mu
    if values["rc"] >= values["r"]:
        values["rc"] = 0.999 * values["r"]
    return Draw(model, ObjectSpec(**values), mu, rel)


def draw(problem: Problem, model: str, rng: np.random.Generator) -> Draw:
    unc = problem.uncertainty
    obj = problem.object
    rel = {}
    for k in UNCERTAIN:
        e = getattr(unc, k) if unc is not None else 0.0
        rel[k] = float(rng.uniform(-e, e)) if e > 0 else 0.0
    lo, hi = (unc.mu if unc is not None and unc.mu is not None else (obj.mu, obj.mu))
    return _machine(problem, model, rel, float(rng.uniform(lo, hi)) if hi > lo else float(lo))


def corners(problem: Problem) -> list[dict[str, float]]:
    """The set's corners: every sign of each declared relative error (``rc``, ``I``, ``r``), as relative errors
    (none without a set)."""
    unc = problem.uncertainty
    return [] if unc is None else [{k: c.get(k, 0.0) for k in UNCERTAIN} for c in unc.corners()]


def corner_name(rel: dict[str, float]) -> str:
    return ", ".join(f"{k} {100 * v:+.3g} %" for k, v in rel.items() if v)


def _rng(seed: int, run: int, stream: int) -> np.random.Generator:
    return np.random.default_rng([seed, run, stream])


_SIMULATORS: dict[tuple, Any] = {}


def simulator_for(problem: Problem, d: Draw):
    """A simulator of the drawn machine (built once per draw and process)."""
    from .cycle import Cycle
    from .simulator import Simulator

    key = (id(problem), d.model, tuple(sorted(d.obj.model_dump().items())))
    if key not in _SIMULATORS:
        if len(_SIMULATORS) > 64:
            _SIMULATORS.clear()
        cyc = Cycle(problem.with_changes(object=d.obj.model_dump()), d.model)
        _SIMULATORS[key] = Simulator(cyc, rtol=MC_RTOL, atol=MC_ATOL, samples=MC_SAMPLES)
    return _SIMULATORS[key]


def machine(problem: Problem, model: str, seed: int, run: int, corner: dict[str, float] | None = None) -> Draw:
    """Run ``run``'s machine (the draw :func:`run_one` makes), or the set's ``corner`` (relative errors) with the
    friction at its lowest."""
    if corner is None:
        return draw(problem, model, _rng(seed, run, 0))
    unc = problem.uncertainty
    return _machine(problem, model, dict(corner),
                    problem.object.mu if unc is None else unc.lowest_mu(problem.object.mu))


def disturbances(problem: Problem, seed: int, run: int) -> tuple[Callable, Callable]:
    """Run ``run``'s sensing noise and timing jitter as the ``measure(k, s)`` and ``execute(k, plate)`` that
    :meth:`~optcycle.simulator.Simulator.run` takes (Gaussian, 1 sigma from ``uncertainty.noise``, ``.jitter``)."""
    unc = problem.uncertainty
    noise = np.array(unc.noise.vector()) if unc is not None else np.zeros(3)
    jitter = {"dt1": unc.jitter.dt1, "dt2": unc.jitter.dt2} if unc is not None else {}
    rn, rj = _rng(seed, run, 1), _rng(seed, run, 2)

    def measure(k: int, s: np.ndarray) -> np.ndarray:
        return s + noise * rn.standard_normal(3)

    def execute(k: int, p):
        changes = {name: p[name] + sigma * rj.standard_normal() for name, sigma in jitter.items()
                   if sigma > 0 and name in p}
        return p.replace(**changes) if changes else p
    return measure, execute


def flags(records: Sequence[Any], d: Draw) -> tuple[list[bool], list[list[str]], list[str]]:
    """Per simulated cycle whether it slips (``|f|/N`` above the run's ``mu``) and the ``limits.*`` keys it
    breaks; and every limit key that was checked."""
    slips = [bool(r.max_friction_ratio > d.mu) for r in records]
    checks = [[c for c in r.checks if c.key.startswith("limits.")] for r in records]
    broken = [sorted({c.key for c in cs if not c.ok}) for cs in checks]
    return slips, broken, sorted({c.key for cs in checks for c in cs})


def run_one(result: Result, run: int, cycles: int, seed: int, model: str,
            corner: dict[str, float] | None = None) -> dict[str, Any]:
    """One Monte-Carlo run (plain data out): the drawn machine (or the set's ``corner``, :func:`machine`),
    per-cycle errors, slips, the stage."""
    pb = result.problem
    d = machine(pb, model, seed, run, corner)
    sim = simulator_for(pb, d)
    measure, execute = disturbances(pb, seed, run)
    run_ = sim.run(result.s_star_rel(), result.plate_params(), cycles, feedback=result.feedback_law(),
                   measure=measure, execute=execute)
    S = run_.states
    target = np.array([result.target["theta"], 0.0, 0.0])
    n_min = pb.limits.n_min * d.obj.m * d.obj.g
    slips, broken, checks = flags(run_.records, d)
    return {"run": run, "model": model, "rel": d.rel, "mu": d.mu, "survived": run_.stopped is None,
            "stopped": run_.stopped, "cycles": len(run_.records),
            "theta": S[:, 0].tolist(), "X": (S[:, 2] + result.origin).tolist(),
            "theta_err": np.abs(S[1:, 0] - target[0]).tolist() if len(S) else [],
            "X_err": np.abs(S[1:, 2] - target[2]).tolist() if len(S) else [],
            "slips": slips, "limits": [bool(b) for b in broken], "limit_keys": broken,
            "limits_checked": checks,
            "excursion": run_.excursion, "n_min": n_min}


_RESULTS: dict[str, Result] = {}
"""The results a process's plain-data runs (:func:`run_plain`) were given, validated once each, by their text."""


def plain_tasks(tasks: Sequence[tuple]) -> list[dict[str, Any]]:
    """:func:`run_one`'s argument tuples as plain data (the result as its JSON text, the rest as it is), the tasks
    :func:`run_plain` takes on a worker."""
    texts: dict[int, str] = {}
    return [{"result": texts.setdefault(id(t[0]), t[0].model_dump_json()), "args": list(t[1:])} for t in tasks]


def run_plain(task: dict[str, Any]) -> dict[str, Any]:
    """:func:`run_one` of a plain-data task (:func:`plain_tasks`): the same run, wherever it runs."""
    text = task["result"]
    if text not in _RESULTS:
        if len(_RESULTS) > 4:
            _RESULTS.clear()
        _RESULTS[text] = Result.model_validate_json(text)
    return run_one(_RESULTS[text], *task["args"])


@dataclass(frozen=True)
class Goal:
    """One Monte-Carlo goal: its key in ``uncertainty.goals``, in words, the figure of :func:`summarise` it judges,
    the sense that meets it and the figure's unit as the texts give it; an error goal also names the per-cycle
    error of a run's record whose pooled median the figure is, that median's 95th-percentile companion, and the
    goal's unit from SI."""

    key: str
    what: str
    figure: str
    sense: str
    unit: str
    errors: str | None = None
    p95: str | None = None
    from_si: Callable[[float], float] = float


GOALS = (
    Goal("survival", "runs surviving every cycle", "survival", ">=", "%"),
    Goal("slip", "cycles that slip", "slip_share", "<=", "%"),
    Goal("theta_err_deg", "median |theta - target|", "theta_err_median_deg", "<=", "deg", "theta_err",
         "theta_err_p95_deg", math.degrees),
    Goal("X_err", "median |X - target|", "X_err_median", "<=", "m", "X_err", "X_err_p95"),
    Goal("excursion", "the stage's largest excursion", "stage_excursion", "<=", "m"),
    Goal("limits", "cycles that break a limit", "limit_share", "<=", "%"),
)
"""The goals of ``uncertainty.goals``, in the order the verdict gives them: the one table the figures
(:func:`summarise`), their sampling intervals (:func:`median_interval`) and the verdict (:mod:`optcycle.verdict`)
read."""
ERRORS = {g.key: g for g in GOALS if g.errors}
"""The error goals (a median over the runs' pooled cycles), by key."""


def summarise(runs: Sequence[dict[str, Any]], cycles: int, transient: int) -> dict[str, Any]:
    """The figures of a set of runs: survival, slipping cycles, errors after the transient (each error goal's
    median and 95th percentile, :data:`GOALS`), the stage."""
    n = len(runs)
    survived = sum(r["survived"] for r in runs)
    all_cycles = sum(r["cycles"] for r in runs)
    failed = [r for r in runs if not r["survived"]]

    def q(a: np.ndarray, p: float) -> float | None:
        return float(np.percentile(a, p)) if a.size else None

    errors = {}
    for g in ERRORS.values():
        pooled = np.concatenate([np.asarray(r[g.errors][transient:]) for r in runs]) if runs else np.zeros(0)
        for name, p in ((g.figure, 50), (g.p95, 95)):
            v = q(pooled, p)
            errors[name] = None if v is None else g.from_si(v)

    by_key = dict.fromkeys(sorted({k for r in runs for k in r.get("limits_checked", ())}), 0)
    for r in runs:
        for keys in r.get("limit_keys", ()):
            for k in keys:
                by_key[k] = by_key.get(k, 0) + 1
    reasons: dict[str, int] = {}
    for r in failed:
        why = (r["stopped"] or "").split(": ", 1)[-1].split(":", 1)[0]
        reasons[why] = reasons.get(why, 0) + 1
    return {
        "runs": n, "survival": survived / n if n else 0.0,
        "slip_share": sum(sum(r["slips"]) for r in runs) / all_cycles if all_cycles else 0.0,
        "limit_share": sum(sum(r["limits"]) for r in runs) / all_cycles if all_cycles else 0.0,
        "limit_shares": {k: n / all_cycles if all_cycles else 0.0 for k, n in sorted(by_key.items())},
        **errors,
        "stage_excursion": max((r["excursion"] for r in runs), default=0.0),
        "mean_cycles_to_failure": (float(np.mean([r["cycles"] + (0 if r["survived"] else 1) for r in runs]))
                                   if runs else None),
        "failures": reasons,
    }


INTERVAL_LEVEL, INTERVAL_RESAMPLES = 0.9, 1000
"""The sampling interval of a Monte-Carlo median (:func:`median_interval`): its level and the resamples drawn."""


def median_interval(runs: Sequence[dict[str, Any]], goal: str, transient: int, seed: int = 0
                    ) -> tuple[float, float] | None:
    """How far the pooled median of an error (``goal``: ``theta_err_deg`` or ``X_err``, in its unit) moves with
    the runs drawn: its :data:`INTERVAL_LEVEL` interval over :data:`INTERVAL_RESAMPLES` resamples of the runs with
    replacement (a bootstrap over runs, each run's cycles kept together, since a run's errors are correlated from
    cycle to cycle). Seeded, so the same runs give the same interval. ``None`` with fewer than two runs measured."""
    g = ERRORS[goal]
    per_run = [np.asarray(r[g.errors][transient:], float) for r in runs]
    per_run = [e for e in per_run if e.size]
    if len(per_run) < 2:
        return None
    rng = np.random.default_rng([seed, 7])
    picks = rng.integers(0, len(per_run), size=(INTERVAL_RESAMPLES, len(per_run)))
    medians = [np.median(np.concatenate([per_run[i] for i in pick])) for pick in picks]
    lo, hi = np.percentile(medians, [50 * (1 - INTERVAL_LEVEL), 50 * (1 + INTERVAL_LEVEL)])
    return g.from_si(float(lo)), g.from_si(float(hi))


def monte_carlo(result: Result, runs: int | None = None, cycles: int | None = None, seed: int | None = None,
                transient: int | None = None, models: Iterable[str] | None = None,
                mapper: Callable[[Callable, list], list] | None = None,
                progress: Callable[[int, int], None] | None = None) -> dict[str, Any]:
    """The Monte-Carlo of a result against its problem's uncertainty set (or none: noise-free, nominal).

    ``mapper(fn, argument_tuples)`` runs the runs (default: one after another here); every model that must
    hold gets its own runs. Returns plain data: the settings and per model the figures and the runs."""
    pb = result.problem
    unc = pb.uncertainty
    mc = unc.monte_carlo if unc is not None else None
    runs = runs if runs is not None else (mc.runs if mc else 10)
    cycles = cycles if cycles is not None else (mc.cycles if mc else 60)
    seed = seed if seed is not None else (mc.seed if mc else 0)
    transient = transient if transient is not None else (mc.transient if mc else min(30, cycles // 2))
    transient = min(transient, cycles - 1)
    models = list(models) if models is not None else (list(unc.models) if unc and unc.models else [result.model])
    tasks = [(result, k, cycles, seed, m) for m in models for k in range(runs)]
    # every corner of the set too, started on the nominal cycle like every run (its own noise streams)
    tasks += [(result, runs + c, cycles, seed, m, rel) for m in models for c, rel in enumerate(corners(pb))]
    if mapper is None:
        out = []
        for i, t in enumerate(tasks, 1):
            out.append(run_one(*t))
            if progress is not None:
                progress(i, len(tasks))
    else:
        out = mapper(run_one, tasks)
    drawn, at_corners = out[:runs * len(models)], out[runs * len(models):]
    per_model = {m: summarise([r for r in drawn if r["model"] == m], cycles, transient) for m in models}
    holds = {m: _largest_share(result, runs, cycles, seed, m, mapper)
             for m in models if any(not r["survived"] for r in at_corners if r["model"] == m)}
    return {"runs": runs, "cycles": cycles, "transient": transient, "seed": seed, "models": per_model,
            "set": None if unc is None else unc.model_dump(mode="json"), "samples": drawn,
            "corners": [_corner_summary(r) for r in at_corners], "corners_hold": holds}


HOLD_STEPS = 5
"""Bisection steps for the largest share of the set whose corners all survive (resolution 1/32 of the set)."""


def _largest_share(result: Result, runs: int, cycles: int, seed: int, model: str,
                   mapper: Callable[[Callable, list], list] | None) -> float:
    """The largest share ``f`` of the declared set (found by bisection, :data:`HOLD_STEPS` steps) at which
    every corner, scaled to ``f`` times its relative errors, survives when run as the corner runs are (the same
    noise streams, the friction at its lowest). 0.0 when none tried does."""
    rels = corners(result.problem)
    lo, hi = 0.0, 1.0
    for _ in range(HOLD_STEPS):
        f = (lo + hi) / 2
        tasks = [(result, runs + c, cycles, seed, model, {k: f * v for k, v in rel.items()})
                 for c, rel in enumerate(rels)]
        out = [run_one(*t) for t in tasks] if mapper is None else mapper(run_one, tasks)
        lo, hi = (f, hi) if all(r["survived"] for r in out) else (lo, f)
    return lo


def _corner_summary(r: dict[str, Any]) -> dict[str, Any]:
    err = np.asarray(r["theta_err"], float)
    return {"model": r["model"], "corner": corner_name(r["rel"]), "rel": r["rel"], "survived": r["survived"],
            "stopped": r["stopped"], "cycles": r["cycles"],
            "max_theta_err_deg": math.degrees(float(err.max())) if err.size else None}


__all__ = ["Draw", "ERRORS", "GOALS", "Goal", "corners", "disturbances", "draw", "flags", "machine", "median_interval", "monte_carlo",
           "plain_tasks", "run_plain", "run_one", "simulator_for", "summarise"]
