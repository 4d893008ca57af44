"""The results gallery: every shipped problem designed, verified and plotted into ``results/``.

``optcycle gallery`` regenerates ``results/<name>/cycle.json``, the figures and
``results/README.md``; :func:`differences` compares a committed result with a fresh one, so a
test can keep the gallery from going stale.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Callable

import numpy as np

from .problem import Problem, ProblemError, load_problem, problems_dir
from .result import Result

ORDER = ("paper", "paper_nominal", "paper_open_loop", "rigid", "paper_via")
"""Shipped problems in the order shown (the paper's case first); others follow alphabetically."""


def shipped_problems() -> list[Path]:
    files = sorted(problems_dir().glob("*.yaml"), key=lambda p: (ORDER.index(p.stem) if p.stem in ORDER else len(ORDER), p.stem))
    return files


def design(problem: Problem) -> Result:
    """The problem's design as ``optcycle.design(problem)`` makes it (the gallery sits below the API, which
    offers it as :func:`optcycle.api.build_gallery`)."""
    from .optimize.solve import Designer

    return Designer.build(problem).design()


RANGES = {"paper_nominal": (("range", "-60:60:1", "accel=100,200,400", False),
                           ("range_weak_stage", "-30:30:1", "accel=60,70,80", False)),
          "paper": (("range_robust", "0:20:5", None, False),)}
"""Controllable-range maps of the gallery: problem name -> (folder, ``--theta``, ``--limit``, nominal) each,
into ``<name>/<folder>/``. The paper's disk with the nominal model (``paper_nominal``): the issue's map and
weaker stages where the reachable range ends inside the grid; the robust ``paper`` problem: a coarse map of
robust points, each with its Monte-Carlo (about two minutes a point)."""


def build_range(name: str, out: str | Path = "results", say: Callable[[str], None] = print, workers: int = 2,
                which: int = 0):
    """One of the gallery's range maps of a shipped problem into ``out/<name>/<folder>/`` (replacing the old)."""
    import shutil

    from .continuation import range_map
    from .plots.range import write_range_figures

    sub, theta, limit, nominal = RANGES[name][which]
    path = next(p for p in shipped_problems() if load_problem(p).name == name)
    folder = Path(out) / name / sub
    say(f"mapping the controllable range of {name}: --theta {theta} --limit {limit}{' --nominal' if nominal else ''} "
        f"on {workers} worker(s) ...")
    if (folder / "points").is_dir():
        shutil.rmtree(folder / "points")         # points of an older grid must not linger
    rmap = range_map(load_problem(path), theta, limit, workers=workers, out=folder, nominal=nominal)
    write_range_figures(rmap, folder)
    say("  " + ", ".join(f"{rmap.label(r.limit_value)}: "
                         + (f"{r.interval[0]:+g} to {r.interval[1]:+g} deg" if r.interval else "none")
                         for r in rmap.reach) + f" ({rmap.run.wall_s:.0f} s)")
    return rmap


def build(out: str | Path = "results", say: Callable[[str], None] = print,
          only: list[str] | None = None, ranges: bool = True, workers: int = 2) -> list[Result]:
    """Design every shipped problem (or those named in ``only``) into ``out/<name>/`` (result, figures), map
    the controllable range of those in :data:`RANGES` (unless ``ranges`` is false; on ``workers`` local
    processes) and write ``out/README.md`` (from the committed results of the others)."""
    from .plots import write_all
    from .result import load_result

    out = Path(out)
    names = [load_problem(p).name for p in shipped_problems()]
    unknown = sorted(set(only or ()) - set(names))
    if unknown:
        raise ProblemError(f"gallery: no shipped problem named {', '.join(unknown)}; the shipped ones: "
                           f"{', '.join(names)}")
    results = []
    for path in shipped_problems():
        pb = load_problem(path)
        if only and pb.name not in only:
            results.append(load_result(out / pb.name / "cycle.json"))
            continue
        say(f"designing {pb.name} ({path.name}) ...")
        r = design(pb)
        r.save(out / pb.name / "cycle.json")
        files = write_all(r, out / pb.name)
        if pb.uncertainty is not None:
            files += robustness_figures(r, out / pb.name)
        say(f"  spectral radius {r.spectral_radius:.6g}, verification {'passed' if r.verification.passed else 'FAILED'}, "
            f"{len(files)} figures")
        results.append(r)
        if ranges:
            for k in range(len(RANGES.get(pb.name, ()))):
                build_range(pb.name, out, say, workers, k)
    (out / "README.md").write_text(readme(results, out))
    return results


def robustness_figures(result: Result, folder: Path) -> list[Path]:
    """``robustness.png`` and ``basin.png`` of a robust result: its own Monte-Carlo (the problem's set, seed and
    size: the figures of ``cycle.json``'s ``robustness`` block) and the basin grid of ``optcycle robustness``."""
    from .montecarlo import monte_carlo
    from .plots.robustness import write

    return write(result, monte_carlo(result), folder)


def differences(committed: Result, fresh: Result, rtol: float = 1e-5) -> list[str]:
    """What differs between two results of the same problem beyond solver noise."""
    out = []

    def close(a, b, what, atol=1e-9):
        a, b = np.asarray(a, float), np.asarray(b, float)
        if a.shape != b.shape or not np.allclose(a, b, rtol=rtol, atol=atol):
            out.append(f"{what}: committed {a.round(9).tolist()} vs now {b.round(9).tolist()}")

    if committed.plate.get("family") != fresh.plate.get("family"):
        out.append(f"plate family: committed {committed.plate.get('family')} vs now {fresh.plate.get('family')}")
        return out
    close(committed.plate_params().vector(), fresh.plate_params().vector(), "plate")
    close(committed.s_star(), fresh.s_star(), "fixed point")
    close([committed.events[k] for k in sorted(committed.events)], [fresh.events[k] for k in sorted(fresh.events)],
          "events")
    close(committed.spectral_radius, fresh.spectral_radius, "spectral radius", atol=1e-6)
    close(np.sort(np.abs(committed.multiplier_array())), np.sort(np.abs(fresh.multiplier_array())),
          "multiplier moduli", atol=1e-6)
    if (committed.feedback is None) != (fresh.feedback is None):
        out.append("feedback: one result has a gain, the other none")
    elif committed.feedback is not None:
        close(committed.feedback.K, fresh.feedback.K, "gain K", atol=1e-6)
    if committed.verification.passed != fresh.verification.passed:
        out.append(f"verification: committed {committed.verification.passed} vs now {fresh.verification.passed}")
    return out


FIGURE_LINES = {
    "convergence.png": "theta[k] and X[k] from the perturbed start and from the problem's initial state settle on "
                       "the fixed point; the log panel shows the contraction against the predicted rho^k [Figs. 7, 8].",
    "snapshots.png": "the disk (centre of mass in red) and the plate just after each landing: the same inclination "
                     "at the same place once converged [Fig. 9].",
    "plate.png": "the plate's trajectory over several cycles, phases shaded, collapsing onto one cycle [Fig. 10].",
    "cycle.png": "one designed cycle in time: plate motion, theta(t), the normal force and |f|/N against their "
                 "limits, and the last microseconds before lift-off where the friction cone cannot hold.",
    "phase_portrait.png": "(theta, dtheta) and (X, dX/dt) from perturbed starts spiralling into the orbit "
                          "[Figs. 11, 12].",
    "poincare.png": "theta[k+1] against theta[k] (and X) around the fixed point, with the identity and the slope at "
                    "the fixed point [Figs. 13, 14].",
    "multipliers.png": "the Floquet multipliers in the complex plane, designed (NLP and simulator) against the "
                       "article's hand-tuned plate motion (outside the unit circle: unstable).",
    "cycle.gif": "an animation of the plate and the tumbling disk over three cycles from the perturbed start.",
}


def range_section(name: str, out: str | Path = "results") -> list[str]:
    """The README lines of a problem's committed range maps (none if it has none)."""
    from .ranges import RangeError, load_range

    lines: list[str] = []
    for sub, theta, limit, nominal in RANGES.get(name, ()):
        try:
            rmap = load_range(Path(out) / name / sub / "range.json")
        except RangeError:
            continue
        opts = f"--theta {theta}" + (f" --limit {limit}" if limit else "") + (" --nominal" if nominal else "")
        kind = ("robust designs, each with its Monte-Carlo (survival and slipping cycles in `range.csv`)" if rmap.robust
                else "nominal designs, no Monte-Carlo")
        lines += [f"### {name}: the controllable range, `{opts}`", "",
                  f"`optcycle range problems/{name}.yaml {opts}` ({kind}; `results/{name}/{sub}/`: "
                  "`range.json`, `range.csv`, every designed point's `cycle.json` under `points/`). Reachable "
                  f"(verified) target inclinations around the seed {rmap.seed_deg:g} deg, each boundary bracketed to "
                  f"{rmap.resolution_deg:g} deg:", ""]
        for r in rmap.reach:
            counts = ", ".join(f"{n} {s.replace('_', ' ')}" for s, n in r.counts.items())
            span = f"{r.interval[0]:+g} to {r.interval[1]:+g} deg" if r.interval else "none around the seed"
            ends = [f"{side} {b.failed_deg:+g} deg: {b.status.replace('_', ' ')}" for b, side in
                    ((r.lower, "below"), (r.upper, "above")) if b is not None and b.failed_deg is not None]
            lines.append(f"- {rmap.label(r.limit_value)}: **{span}** ({counts})"
                         + (f"; first failures {', '.join(ends)}" if ends else "; the whole grid"))
        lines += ["", f"  ![range.png]({name}/{sub}/range.png)", "", f"  ![range_map.png]({name}/{sub}/range_map.png)",
                  ""]
    return lines


def robustness_section(r: Result, out: str | Path = "results") -> list[str]:
    """The README lines of a robust result: its Monte-Carlo table and figures (none without a set)."""
    from .report import robustness_summary

    if r.robustness is None:
        return []
    unc = r.problem.uncertainty
    lines = [f"Against its uncertainty set (`rc` within {100 * unc.rc:g} %, `I` within {100 * unc.I:g} %, "
             f"noise {unc.noise.theta_deg:g} deg, {unc.noise.dtheta_degps:g} deg/s, {1e3 * unc.noise.X:g} mm, "
             f"jitter {1e3 * unc.jitter.dt1:g} ms on dt1, {1e3 * unc.jitter.dt2:g} ms on dt2; models "
             f"{', '.join(unc.models) or r.model}):", "", "```", robustness_summary(r, r.robustness).strip("\n"), "```", ""]
    for fig, text in (("robustness.png", "theta[k] and X[k] of every Monte-Carlo run (median and bands) and "
                                         "the share of runs still up against the cycle count."),
                      ("basin.png", "starting (theta, dtheta) offsets from the fixed point, nominal model, "
                                    "each run long enough for the designed loop to settle it (1.25 x the cycles "
                                    "its linearisation needs) and coloured by where it goes: converged, converged "
                                    "after slipping, still converging at the designed rate, did not settle, fell.")):
        if (Path(out) / r.name / fig).is_file():
            lines += [f"- `{fig}`: {text}", "", f"  ![{fig}]({r.name}/{fig})", ""]
    return lines


def readme(results: list[Result], out: str | Path = "results") -> str:
    lines = ["# Results gallery", "",
             "Every shipped problem (`problems/*.yaml`) designed, verified by the independent simulator and plotted.",
             "Regenerate all of it with one command from the repository root:", "", "```bash", "optcycle gallery",
             "```", "",
             "`tests/test_gallery.py` re-designs each nominal problem and checks the committed `cycle.json` still "
             "matches what the code produces; the robust ones (two minutes each) it re-verifies from their files, "
             "and the README's quick start reproduces `paper/cycle.json` byte for byte in a fresh clone (its figures to within 0.5 % of their pixels).", ""]
    for r in results:
        v = r.verification
        mode = "open loop (blind)" if r.feedback is None else "event feedback on " + ", ".join(r.feedback.parameters)
        bound = ""
        if r.feedback is None:
            name, value = (("|cos theta*|", r.bound["abs_cos_theta"]) if "abs_cos_theta" in r.bound
                           else ("sqrt|det A|", r.bound["sqrt_abs_det"]))
            bound = f" (open-loop lower bound {name} = {value:.6f}; the position multiplier is exactly 1)"
        lines += [f"## {r.name}", "",
                  f"Model `{r.model}`, {mode}, target theta = {math.degrees(r.target['theta']):.4g} deg, "
                  f"X = {r.target['X']:.4g} m. Spectral radius **{r.spectral_radius:.6f}**{bound}; verification "
                  f"**{'passed' if v.passed else 'FAILED'}**: fixed-point residual {v.fixed_point_residual:.1e}, "
                  f"NLP vs simulator monodromy {v.monodromy_agreement:.1e}, perturbed start converged at "
                  f"{v.observed_rate:.4g} per cycle, max |f|/N {v.max_friction_ratio:.3g} (mu = {r.object['mu']:g}).",
                  ""]
        for fig, text in FIGURE_LINES.items():
            lines += [f"- `{fig}`: {text}", "", f"  ![{fig}]({r.name}/{fig})", ""]
        lines += robustness_section(r, out)
        lines += range_section(r.name, out)
    return "\n".join(lines)
