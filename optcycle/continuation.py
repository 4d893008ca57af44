"""The controllable range by continuation (issue 8): design and verify a cycle at every target of a grid,
for every value of one hardware limit, each point warm-started from its neighbour, the boundary of the
reachable set located by bisection, every failure with its reason.

**Chains.** For each limit value there are two chains, outwards from the seed target (the grid point
nearest the problem's own target): up to the grid's end, and down to its start. A chain designs its
seed cold (the designer's full start machinery: the problem's plate, multistart, homotopy; where it fails, the
next targets cold, up to :data:`COLD_SEEDS` tries, until one solves), then each
next target warm-started from the nearest target the chain has *solved* (IPOPT from that solution and
its multipliers; no cold fallback: when a branch ends, that is the answer). A verification verdict
judges a design, not the NLP's branch, so a solved but unverified neighbour is still a good start.
Both chains design the seed the same way (the down chain does not record it), so every chain depends
on its own inputs only: chains are the parallel tasks, and a parallel map equals the serial one.

**Boundary.** Where the verdict (verified or not) changes between two neighbours of a chain, the
chain bisects between them, each middle target warm-started from the verified end's solution, until
the two sides are :data:`~optcycle.ranges.RESOLUTION_DEG` apart; a target that failed to solve is then
tried once more from the nearest solved point (a continuation step too long, not the end of a branch).
Every middle target is a point of the map (``kind: bisection``) with its own ``cycle.json``.

**Failures** are classified by one small function, :func:`.rangepoint.classify` (a later, richer explanation
of infeasibility replaces it there and nowhere else); one point's design is :func:`.rangepoint.attempt`.
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

from . import parallel
from .problem import Problem, ProblemError, load_problem
from .ranges import (LIMIT_UNITS, RESOLUTION_DEG, LimitSweep, RangeMap, RangePoint, RunInfo, ThetaGrid,
                     reach_of)
from .rangepoint import Attempt, attempt, classify, problem_at, structure_key
from .result import Result

MAX_POINTS = 20000
"""Largest map (grid targets times limit values): a guard against a typo in the step."""


# --- one chain: the Dask task ------------------------------------------------------------------------

def _designer(problem: Problem, limit: str | None, value: float | None, nominal: bool = False):
    """A designer for the problem at this limit value: the worker's cached NLP (built once per problem
    structure), as a fresh variant (a refinement inside one chain never leaks into another). A problem with
    an uncertainty set gets robust points (with their Monte-Carlo) unless ``nominal``."""
    from .optimize.solve import Designer

    key = f"designer:{'nominal:' if nominal else ''}" + structure_key(problem)
    base = parallel.cached(key, lambda: Designer.build(problem, nominal=nominal))
    return base.variant(problem_at(problem, limit, value))


def _bisect(designer, a: Attempt, b: Attempt, emit: Callable[[Attempt], None]) -> list[Attempt]:
    """Between neighbours with different verdicts: middle targets until the sides are RESOLUTION_DEG apart."""
    out: list[Attempt] = []
    lo, hi = a, b                                  # lo: a's verdict, hi: b's
    while abs(hi.theta_deg - lo.theta_deg) > RESOLUTION_DEG + 1e-9:
        mid = round(0.5 * (lo.theta_deg + hi.theta_deg), 9)
        good = lo if lo.verified else hi
        warm = good if good.solved else (lo if lo.solved else hi if hi.solved else None)
        if warm is None:
            break
        m = attempt(designer, mid, warm, "bisection")
        emit(m)
        out.append(m)
        if m.verified == lo.verified:
            lo = m
        else:
            hi = m
    return out


COLD_SEEDS = 4
"""Cold designs a chain tries, its seed included, before it has solved one: a chain whose seed fails goes on
outwards cold, target by target, and continues from the first that solves."""
LIMIT_STEP = 1.25
"""Largest ratio between successive limit values when a seed is continued in the limit."""


def _seed(designer, problem: Problem, limit: str | None, value: float | None, theta_deg: float) -> Attempt:
    """The chain's first design: cold at this limit value; if that fails (a weak stage, far from the problem's
    own plate motion), cold at the problem's own limits and then warm-started steps in the limit's value
    (ratios up to :data:`LIMIT_STEP`, halved in log on failure) to this one."""
    seed = attempt(designer, theta_deg, None)
    own = getattr(problem.limits, limit) if limit is not None else None
    if seed.solved or limit is None or value == own or seed.status == "unreachable":
        return seed
    home = attempt(_designer(problem, None, None, nominal=not designer.monte_carlo), theta_deg, None)
    if not home.solved:
        return seed
    sol, cur, theta = home.solution, own, math.radians(theta_deg)
    ratio = LIMIT_STEP
    while cur != value:
        nxt = value if abs(math.log(value / cur)) <= math.log(ratio) else cur * ratio ** math.copysign(1, value - cur)
        trial = designer.variant(problem_at(problem, limit, nxt)).nlp.solve(sol.x, theta, lam=(sol.lam_x, sol.lam_g))
        if trial.success:
            sol, cur = trial, nxt
        else:
            ratio = math.sqrt(ratio)
            if ratio < 1.01:
                return seed
    warm = Attempt(theta_deg, "grid", "verified", "", solution=sol)
    a = attempt(designer, theta_deg, warm)
    a.start = f"cold at the problem's {limit} = {own:g} {LIMIT_UNITS[limit]}, continued in {limit} to {value:g}"
    return a if a.solved else seed


def run_chain(task: Mapping[str, Any]) -> dict[str, Any]:
    """One continuation chain (plain data in and out, so it runs on any Dask worker).

    ``task``: ``problem`` (the validated problem as its JSON dict), ``limit`` (name or None), ``value``,
    ``seed_deg``, ``thetas`` (the targets in chain order, outwards), ``record_seed``, ``chain`` (index).
    Returns ``points``: dicts of :class:`RangePoint` fields without ``cycle``, each with ``result`` (the
    point's ``cycle.json`` content, or None), and timings."""
    t0, c0 = time.perf_counter(), time.process_time()
    problem = load_problem(dict(task["problem"]))
    limit, value, chain = task["limit"], task["value"], int(task["chain"])
    designer = _designer(problem, limit, value, bool(task.get("nominal", False)))
    t_build = time.perf_counter() - t0
    points: list[Attempt] = []

    def emit(a: Attempt) -> None:
        parallel.emit({"chain": chain, "theta_deg": a.theta_deg, "value": value, "status": a.status})

    seed = _seed(designer, problem, limit, value, float(task["seed_deg"]))
    if task["record_seed"]:
        emit(seed)
        points.append(seed)
    done = [seed]                                   # every attempt of the chain, in order
    prev = seed
    for theta in task["thetas"]:
        solved = [a for a in done if a.solved]
        warm = min(solved, key=lambda a: abs(a.theta_deg - theta)) if solved else None
        if warm is None:                            # no solved design yet: this target is a seed too (cold)
            status, reason = classify(designer.problem, theta)
            colds = sum(1 for a in done if a.start.startswith("cold"))
            if status == "unreachable":
                cur = Attempt(theta, "grid", status, reason)
            elif colds >= COLD_SEEDS:
                cur = Attempt(theta, "grid", "no_cycle", f"no cycle: not attempted, the chain has no solved design to "
                              f"start from ({colds} cold starts failed, the first its seed at {seed.theta_deg:g} "
                              f"deg: {seed.status.replace('_', ' ')})")
            else:
                cur = attempt(designer, theta, None)
                cur.start = f"cold: a seed of the chain (its seed at {seed.theta_deg:g} deg failed)"
        else:
            cur = attempt(designer, theta, warm)
        if cur.verified != prev.verified:
            mids = _bisect(designer, prev, cur, emit)
            points += mids
            done += mids
            if not cur.solved and cur.status != "unreachable":
                near = [a for a in mids + [prev] if a.solved]
                nearest = min(near, key=lambda a: abs(a.theta_deg - theta)) if near else None
                if nearest is not None and nearest is not warm:
                    retry = attempt(designer, theta, nearest)
                    if retry.solved:
                        cur = retry
        emit(cur)
        points.append(cur)
        done.append(cur)
        prev = cur
    return {"chain": chain, "build_s": t_build, "wall_s": time.perf_counter() - t0,
            "cpu_s": time.process_time() - c0, "points": [_point_dict(a, value, chain) for a in points]}


def _point_dict(a: Attempt, value: float | None, chain: int) -> dict[str, Any]:
    r = a.result
    d: dict[str, Any] = {"theta_deg": a.theta_deg, "limit_value": value, "kind": a.kind, "chain": chain,
                         "status": a.status, "reason": a.reason, "start": a.start, "iterations": a.iterations,
                         "spectral_radius": None, "peak_accel": None, "peak_speed": None, "binding": [],
                         "survival": None, "slip_share": None, "theta_err_deg": None, "goals_met": None,
                         "result": None}
    if r is not None:
        checks = r.verification.checks
        acc = [c.value for c in checks if c.name.endswith("_accel") and c.key == "limits.accel"]
        spd = [c.value for c in checks if c.name.endswith("_speed") and c.key == "limits.speed"]
        d.update(spectral_radius=float(r.spectral_radius), peak_accel=max(acc) if acc else None,
                 peak_speed=max(spd) if spd else None,
                 binding=sorted({c.key for c in checks if c.binding and c.key.startswith("limits.")}),
                 result=r.to_dict())
        if r.robustness is not None:
            st = list(r.robustness.models.values())
            err = [x.theta_err_median_deg for x in st if x.theta_err_median_deg is not None]
            d.update(survival=min(x.survival for x in st), slip_share=max(x.slip_share for x in st),
                     theta_err_deg=max(err) if err else None, goals_met=r.robustness.passed)
    return d


# --- the whole map -----------------------------------------------------------------------------------

def seed_of(grid: list[float], target_deg: float) -> float:
    """The grid point nearest the problem's own target (the smaller one on a tie)."""
    return min(grid, key=lambda t: (abs(t - target_deg), t))


def chains(problem: Problem, grid: ThetaGrid, limit: LimitSweep | None, nominal: bool = False) -> list[dict[str, Any]]:
    """The tasks: per limit value, the chain up from the seed (recording it) and the chain down."""
    thetas = grid.values()
    seed = seed_of(thetas, problem.target.theta_deg)
    up = [t for t in thetas if t > seed]
    down = [t for t in reversed(thetas) if t < seed]
    data = problem.model_dump(mode="json")
    tasks = []
    for value in (limit.values if limit is not None else [None]):
        for ts, record in ((up, True), (down, False)):
            if ts or record:
                tasks.append({"problem": data, "limit": limit.name if limit else None, "value": value,
                              "seed_deg": seed, "thetas": ts, "record_seed": record, "chain": len(tasks),
                              "nominal": nominal})
    return tasks


def point_dir(limit: LimitSweep | None, value: float | None, theta_deg: float) -> str:
    """The folder of a point's cycle.json, relative to the map: ``points/accel_100/theta_+5.25``."""
    parts = ["points"] + ([f"{limit.name}_{value:g}"] if limit is not None else []) + [f"theta_{theta_deg:+.2f}"]
    return "/".join(parts)


def parse_theta(text: str) -> ThetaGrid:
    """``START:STOP:STEP`` in degrees, stop included; one line on anything else."""
    parts = str(text).split(":")
    try:
        if len(parts) != 3:
            raise ValueError
        start, stop, step = (float(p) for p in parts)
    except ValueError:
        raise ProblemError(f"--theta = {text!r}: expected START:STOP:STEP in degrees, e.g. -60:60:1") from None
    if not all(math.isfinite(x) for x in (start, stop, step)):
        raise ProblemError(f"--theta = {text!r}: the numbers must be finite")
    if not step > 0:
        raise ProblemError(f"--theta = {text!r}: STEP = {step:g} must be positive (deg)")
    if stop < start:
        raise ProblemError(f"--theta = {text!r}: STOP = {stop:g} is below START = {start:g} (deg)")
    if not (-90 < start and stop < 90):
        raise ProblemError(f"--theta = {text!r}: targets must lie in (-90, 90) deg")
    return ThetaGrid(start=start, stop=stop, step=step)


def parse_limit(text: str | None) -> LimitSweep | None:
    """``NAME=V1,V2,...`` (a limit of ``limits``, values in its unit); one line on anything else."""
    if text is None:
        return None
    name, eq, vals = str(text).partition("=")
    name = name.strip()
    allowed = ", ".join(f"{k} ({u})" for k, u in LIMIT_UNITS.items())
    if not eq or not vals.strip():
        raise ProblemError(f"--limit = {text!r}: expected NAME=V1,V2,... e.g. accel=100,200,400; NAME one of "
                           f"{allowed}")
    if name not in LIMIT_UNITS:
        raise ProblemError(f"--limit = {text!r}: unknown limit {name!r}; sweepable: {allowed}")
    try:
        values = [float(v) for v in vals.split(",")]
    except ValueError:
        raise ProblemError(f"--limit = {text!r}: the values must be numbers in {LIMIT_UNITS[name]}, comma-separated")
    if any(not (math.isfinite(v) and v > 0) for v in values):
        raise ProblemError(f"--limit = {text!r}: every value must be a positive number ({LIMIT_UNITS[name]})")
    if len(set(values)) != len(values):
        raise ProblemError(f"--limit = {text!r}: a value appears twice")
    return LimitSweep(name=name, values=sorted(values))


def range_map(problem: Problem | str | Path | Mapping[str, Any] | None = None, theta: str | ThetaGrid | Sequence[float]
              = (-60.0, 60.0, 1.0), limit: str | LimitSweep | None = None, *, workers: int = 1,
              scheduler: str | None = None, out: str | Path | None = None,
              on_point: Callable[[dict[str, Any]], None] | None = None,
              on_chain: Callable[[int, int], None] | None = None, nominal: bool = False) -> RangeMap:
    """The controllable range of a problem: a cycle designed and verified at every target of ``theta``
    (``"START:STOP:STEP"`` or ``(start, stop, step)``, deg, stop included) for every value of ``limit``
    (``"accel=100,200,400"`` or a :class:`LimitSweep`; None: the problem's own limits).

    Runs on ``workers`` local Dask worker processes (0: in this process) or on the scheduler at
    ``scheduler``. With ``out`` writes ``range.json``, ``range.csv`` and ``points/.../cycle.json`` there (the
    figures are :func:`optcycle.api.range_map`'s: plots sit above the sweep). ``on_point`` receives each point as it is
    designed (``chain``, ``theta_deg``, ``value``, ``status``), ``on_chain(done, total)`` each finished
    chain. Raises :class:`ProblemError` (one line) on bad input, an unreachable scheduler included."""
    from . import __version__

    pb = problem if isinstance(problem, Problem) else load_problem(problem)
    grid = theta if isinstance(theta, ThetaGrid) else parse_theta(theta if isinstance(theta, str)
                                                                  else ":".join(repr(float(x)) for x in theta))
    sweep = limit if isinstance(limit, LimitSweep) or limit is None else parse_limit(limit)
    for v in (sweep.values if sweep else []):
        try:
            problem_at(pb, sweep.name, v)
        except ProblemError as exc:
            raise ProblemError(f"--limit {sweep.name}={v:g}: {exc}") from None
    n = len(grid.values()) * (len(sweep.values) if sweep else 1)
    if n > MAX_POINTS:
        raise ProblemError(f"--theta {grid.text()} with {len(sweep.values) if sweep else 1} limit value(s) asks "
                           f"for {n} points; at most {MAX_POINTS} (a larger step?)")
    if not pb.free_parameters():
        raise ProblemError(f"{pb.name}: no plate parameter has design bounds: add `bounds:` to the problem file")
    tasks = chains(pb, grid, sweep, nominal)
    t0 = time.perf_counter()
    done = [0]

    def chain_done(i: int, res: Any) -> None:
        done[0] += 1
        if on_chain is not None:
            on_chain(done[0], len(tasks))

    outs = parallel.run(run_chain, tasks, workers=workers, scheduler=scheduler, name="optcycle-range",
                        on_done=chain_done, on_event=on_point)
    wall = time.perf_counter() - t0
    raw = [p for o in outs for p in o["points"]]
    results: dict[int, Result] = {}
    points = []
    for i, p in enumerate(raw):
        res = p.pop("result")
        if res is not None:
            p["cycle"] = f"{point_dir(sweep, p['limit_value'], p['theta_deg'])}/cycle.json"
            results[i] = Result.from_dict(res, f"point theta = {p['theta_deg']:g} deg")
        points.append(RangePoint.model_validate(p))
    order = sorted(range(len(points)), key=lambda i: (points[i].limit_value or 0.0, points[i].theta_deg))
    points = [points[i] for i in order]
    results = {k: results[i] for k, i in enumerate(order) if i in results}
    seed = tasks[0]["seed_deg"]
    values = list(sweep.values) if sweep else [None]
    rmap = RangeMap(name=pb.name, problem=pb, theta=grid, limit=sweep, seed_deg=seed, points=points,
                    robust=pb.uncertainty is not None and not nominal,
                    reach=[reach_of(points, v, seed) for v in values],
                    run=RunInfo(workers=None if scheduler else workers, scheduler=scheduler, chains=len(tasks),
                                wall_s=round(wall, 3), chain_wall_s=[round(o["wall_s"], 3) for o in outs],
                                chain_cpu_s=[round(o["cpu_s"], 3) for o in outs], optcycle=__version__))
    if out is not None:
        write(rmap, results, out)
    return rmap


def write(rmap: RangeMap, results: Mapping[int, Result], out: str | Path) -> list[Path]:
    """Write the map into ``out``: each designed point's cycle.json, range.json (read back and validated) and
    range.csv. Returns the files written (points' cycle.json not listed). The ``points/``
    folder of an older map in ``out`` (one with a ``range.json``) is replaced."""
    from .ranges import load_range

    import shutil

    out = Path(out)
    if (out / "range.json").is_file() and (out / "points").is_dir():
        shutil.rmtree(out / "points")                    # an older map's points must not linger beside this one
    for i, r in results.items():
        r.save(out / rmap.points[i].cycle)
    files = [rmap.save(out / "range.json"), rmap.save_csv(out / "range.csv")]
    load_range(out / "range.json")                       # what we wrote reads back, validated
    return files


__all__ = ["chains", "parse_limit", "parse_theta", "point_dir", "range_map", "run_chain", "seed_of", "write"]
