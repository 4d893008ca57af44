"""The Monte-Carlo's verdict (docs/model.md section 8): each model's figures against the set's goals, the corners
that fall with the largest share of the set that holds, and a missed error goal's floor
(:mod:`optcycle.optimize.floor`) in words."""

from __future__ import annotations

from typing import Any

from .montecarlo import ERRORS, GOALS, HOLD_STEPS, INTERVAL_LEVEL, median_interval
from .problem import Problem
from .problem.sections import UNCERTAIN
from .records import CornerRun, GoalFloor, Robustness, RobustnessStats


def hold_text(unc: Any, share: float) -> str:
    """What a share of the set that holds means in the set's own terms, e.g. 'every corner survives within 69 %
    of the set: rc, I within 6.9 %'."""
    within = ", ".join(f"{k} within {100 * share * getattr(unc, k):.2g} %" for k in UNCERTAIN if getattr(unc, k) > 0)
    if share <= 0:
        return f"no share of the set down to 1/{2 ** HOLD_STEPS} of it has every corner surviving"
    return f"every corner survives within {100 * share:.3g} % of the set: {within}"


def _worst_limits(shares: dict[str, float], n: int = 3) -> str:
    """The limit keys broken most often, worst first, with the share of cycles that break each."""
    worst = sorted(((v, k) for k, v in shares.items() if v > 0), key=lambda t: (-t[0], t[1]))[:n]
    return ", ".join(f"{k} on {100 * v:.3g} %" for v, k in worst) or "no key recorded"


def _checks(goals: Any, st: dict[str, Any]) -> list[tuple[str, Any, float, str, str, str]]:
    """``(what, value, goal, sense, unit, key)`` of every Monte-Carlo goal (:data:`.montecarlo.GOALS`) on one model's
    figures."""
    return [(g.what, st[g.figure], getattr(goals, g.key), g.sense, g.unit, g.key) for g in GOALS]


def _missed(value: Any, goal: float, sense: str) -> bool:
    return value < goal if sense == ">=" else value > goal


def missed_goals(problem: Problem, mc: dict[str, Any], model: str) -> list[str]:
    """The goal keys (``theta_err_deg``, ...) that one model's Monte-Carlo figures miss (not those unmeasured)."""
    unc = problem.uncertainty
    st = mc["models"].get(model)
    if unc is None or st is None:
        return []
    return [key for _, value, goal, sense, _, key in _checks(unc.goals, st)
            if value is not None and _missed(value, goal, sense)]


def measured(problem: Problem, mc: dict[str, Any], model: str, key: str) -> float | None:
    """One model's Monte-Carlo figure that the goal ``key`` (``theta_err_deg``, ...) judges."""
    st = mc["models"].get(model)
    unc = problem.uncertainty
    if unc is None or st is None:
        return None
    return next((value for _, value, _, _, _, k in _checks(unc.goals, st) if k == key), None)


def value_text(value: float, unit: str, beside: float | None = None) -> str:
    """A figure in the unit the texts use: angles in deg, lengths (``m``) in mm, shares in %; to three digits, or
    to as many as tell it from ``beside`` (a goal it is judged against), up to six."""
    for digits in range(3, 7):
        text = {"deg": f"{value:.{digits}g} deg", "m": f"{1e3 * value:.{digits}g} mm",
                "%": f"{100 * value:.{digits}g} %"}[unit]
        if beside is None or value == beside or text != value_text(beside, unit):
            return text
    return text


def measured_text(problem: Problem, mc: dict[str, Any], model: str, keys) -> str:
    """One model's Monte-Carlo figures that the goals ``keys`` judge, in words, e.g. 'median |theta - target|
    0.767 deg, median |X - target| 0.68 mm' (those unmeasured left out)."""
    st = mc["models"].get(model)
    unc = problem.uncertainty
    if unc is None or st is None:
        return ""
    return ", ".join(f"{what} {value_text(value, unit)}" for what, value, _, _, unit, k in _checks(unc.goals, st)
                     if k in keys and value is not None)


def interval_text(interval: Any, unit: str, goal: float) -> str:
    """A measured median's sampling interval (:func:`optcycle.montecarlo.median_interval`) in words, and whether
    the goal lies inside it (then the miss is within what another draw of the runs could give); empty without
    one."""
    if not interval:
        return ""
    lo, hi = interval
    inside = ": the goal inside it, so the miss is within the Monte-Carlo's own sampling spread" if lo <= goal <= hi \
        else ""
    return (f" ({100 * INTERVAL_LEVEL:.0f} % interval {value_text(lo, unit)} to {value_text(hi, unit)} over its runs "
            f"resampled{inside})")


def floor_text(floor: dict[str, Any], goal: float, design: float | None = None) -> str:
    """A missed goal's floor (:mod:`optcycle.optimize.floor`) in words: a certificate where the jitter's floor NLP,
    or else the steady floor (the design's own prediction minimised over the plate and the gains), converged above
    the goal, else what they found. ``design``: the design's own figure; where the floor's best measured candidate
    measured exactly that, it is the design, and its figure is not said twice."""
    def fmt(v: float) -> str:
        return value_text(v, floor["unit"], goal)

    what = "theta" if floor["unit"] == "deg" else "X"
    if floor["status"] == "Solve_Succeeded" and floor["median"] > goal:
        at = floor["at_bounds"]
        held = f", with {', '.join(at)} at {'its bound' if len(at) == 1 else 'their bounds'}" if at else ""
        return (f"its floor is above the goal: the timing jitter alone spreads {what} by {fmt(floor['sd'])} (sd) one "
                f"cycle after a landing on every plate motion near this design inside the bounds and limits (the "
                f"floor NLP's local minimum{held}), a predicted median of at least {fmt(floor['median'])} whatever "
                f"the gains")
    jitter = (f"the timing jitter alone, at the floor NLP's plate: a median of {fmt(floor['median'])}"
              if floor["status"] == "Solve_Succeeded" else
              f"the jitter's floor not found ({floor['status']}; {fmt(floor['median'])} the smallest it reached)")
    st = floor.get("steady")
    if st is None:
        return f"its floor is below the goal ({jitter}), so the goal is not shown out of reach" \
            if floor["status"] == "Solve_Succeeded" else f"its floor not found ({jitter})"
    if st["median"] is None or st["status"] != "Solve_Succeeded":
        return f"its steady floor not found (the joint NLP minimising that spread: {st['status']}; {jitter})"
    if st["limits_broken"]:
        return (f"its steady floor breaks a limit ({', '.join(st['limits_broken'][:3])} beyond mean + 3 sd at a "
                f"predicted median of {fmt(st['median'])}; {jitter}), so the goal is not shown out of reach")
    tried = ""
    if st.get("measured_missed") == ["verification"]:
        tried = "; not verified as the design"
    elif st.get("measured_missed") and design is not None and st.get("measured") == design:
        tried = "; this design is the one nearest it that the Monte-Carlo measured least"
    elif st.get("measured_missed"):
        tried = (f"; tried as the design, its own Monte-Carlo measured at best {fmt(st['measured'])}"
                 f"{interval_text(st.get('measured_interval'), floor['unit'], goal)} and missed "
                 f"{', '.join(st['measured_missed'])}")
    if st["median"] > goal:
        binds = f", where {', '.join(st['binding'])} bind" if st["binding"] else ""
        return (f"its floor is above the goal: the smallest median the design's prediction reaches over the plate "
                f"and the gains, every copy's radius below design.rho_max and every limit held at mean + 3 sd, is "
                f"{fmt(st['median'])} (the joint NLP minimising that spread, a local minimum{binds}{tried}; {jitter})")
    return (f"its floor is below the goal (the design's prediction reaches {fmt(st['median'])} over the plate and "
            f"the gains{tried}; {jitter}), so the goal is not shown out of reach")


def verdict(problem: Problem, mc: dict[str, Any]) -> Robustness:
    """The typed robustness block: the figures per model and the goals they miss; a missed error goal with a
    floor above it (``mc["floors"]``, per model and goal, :mod:`optcycle.optimize.floor`) says that no design
    of this target can meet it."""
    unc = problem.uncertainty
    goals = unc.goals if unc is not None else None
    floors = mc.get("floors", {})
    failures = []
    for model, st in mc["models"].items():
        if goals is None:
            break
        tag = f"{model}: " if len(mc["models"]) > 1 else ""
        for what, value, goal, sense, unit, key in _checks(goals, st):
            if value is None:
                failures.append(f"{tag}{what}: not measured (no cycle after the transient)")
                continue
            if _missed(value, goal, sense):
                v, g = value_text(value, unit), value_text(goal, unit)
                if key in ERRORS and mc.get("samples"):
                    runs = [r for r in mc["samples"] if r["model"] == model]
                    v += interval_text(median_interval(runs, key, mc["transient"], mc["seed"]), unit, goal)
                why = f": {_worst_limits(st.get('limit_shares', {}))}" if key == "limits" else ""
                fl = floors.get(model, {}).get(key)
                if fl is not None:
                    why += f"; {floor_text(fl, goal, value)}"
                failures.append(f"{tag}{what} {v}, goal {sense} {g} (uncertainty.goals.{key}){why}")
    holds = mc.get("corners_hold", {})
    for c in mc.get("corners", []):
        if goals is not None and not c["survived"]:
            tag = f"{c['model']}: " if len(mc["models"]) > 1 else ""
            share = holds.get(c["model"])
            held = "" if share is None else f"; {hold_text(unc, share)}"
            failures.append(f"{tag}the set's corner {c['corner']}, started on the nominal cycle, falls in "
                            f"{c['stopped']} (uncertainty.goals.survival){held}")
    return Robustness(runs=mc["runs"], cycles=mc["cycles"], transient=mc["transient"], seed=mc["seed"],
                      models={m: RobustnessStats(**st) for m, st in mc["models"].items()},
                      corners=[CornerRun(**{k: v for k, v in c.items() if k != "rel"}) for c in mc.get("corners", [])],
                      corners_hold=holds,
                      floors={m: {k: GoalFloor(**v) for k, v in f.items()} for m, f in floors.items() if f},
                      passed=not failures, failures=failures,
                      goals={} if goals is None else goals.model_dump())


__all__ = ["floor_text", "hold_text", "interval_text", "measured", "measured_text", "missed_goals", "value_text", "verdict"]
