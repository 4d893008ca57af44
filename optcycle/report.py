"""Readable terminal text for analyses, simulations and designs (units always stated)."""

from __future__ import annotations

import math
from typing import Iterable, Sequence

import numpy as np

from .checks import Check
from .plates import LIFTOFF_SEGMENT, Plate, end


def table(rows: Sequence[Sequence[str]], header: Sequence[str] | None = None, indent: str = "  ") -> str:
    """A compact left-aligned text table."""
    allrows = ([list(header)] if header else []) + [list(r) for r in rows]
    if not allrows:
        return ""
    widths = [max(len(r[i]) for r in allrows if i < len(r)) for i in range(max(len(r) for r in allrows))]
    lines = []
    for j, r in enumerate(allrows):
        lines.append(indent + "  ".join(c.ljust(widths[i]) for i, c in enumerate(r)).rstrip())
        if header and j == 0:
            lines.append(indent + "  ".join("-" * w for w in widths))
    return "\n".join(lines)


def plate_line(p: Plate) -> str:
    units = p.family.units()
    parts = [f"{k} {float(v):.5g} {units[k]}" for k, v in p.items()]
    ex, ey = end(p.segment(LIFTOFF_SEGMENT))
    phi = math.degrees(math.atan2(float(ey), float(ex)))
    fam = "" if p.family.name == "quintic" else f"   [family {p.family.name}]"
    return "   ".join(parts) + f"   (phi = {phi:.2f} deg){fam}"


def state_line(s: Sequence[float]) -> str:
    return f"theta {math.degrees(s[0]):.6g} deg   dtheta {math.degrees(s[1]):.6g} deg/s   X {s[2]:.6g} m"


def complex_str(z: complex) -> str:
    z = complex(z)
    if abs(z.imag) < 1e-12 * max(1.0, abs(z.real)):
        return f"{z.real:+.6f}"
    return f"{z.real:+.6f}{z.imag:+.6f}j"


def multiplier_rows(labelled: Sequence[tuple[str, np.ndarray]]) -> str:
    return table([[label] + [f"{complex_str(z)} (|{abs(z):.6f}|)" for z in ev] for label, ev in labelled])


def matrix_rows(M: np.ndarray) -> list[str]:
    return ["[" + " ".join(f"{v:+.8e}" for v in row) + "]" for row in np.asarray(M)]


def side_by_side(A: np.ndarray, B: np.ndarray, names: tuple[str, str] = ("AD", "FD")) -> str:
    la, lb = matrix_rows(A), matrix_rows(B)
    w = max(len(x) for x in la)
    head = f"  {names[0]:<{w}}   {names[1]}"
    return "\n".join([head] + [f"  {a:<{w}}   {b}" for a, b in zip(la, lb)])


def check_rows(checks: Iterable[Check], indent: str = "  ") -> str:
    """Each check's value beside its limit and the problem-file key that sets it."""
    rows = []
    for c in checks:
        unit = f" {c.unit}" if c.unit else ""
        state = "ok" if c.ok else "VIOLATED"
        if c.ok and c.binding():
            state = "at the limit"
        rows.append([c.what, f"{c.value:.4g}{unit}", f"{c.sense} {c.limit:.4g}{unit}", c.key or "physics", state])
    return table(rows, ["check", "value", "limit", "set by", ""], indent)


def events_line(rec) -> str:
    return (f"t_liftoff {rec.t_liftoff:.9f} s   t_flight {rec.t_flight:.9f} s   dt3 {rec.dt3:.9f} s"
            f"   dx3 {rec.dx3:.6g} m")


def design_summary(r, wall_s: float | None = None) -> str:
    """The summary ``optcycle solve`` prints: plate, fixed point, multipliers, solver, verdict."""
    v = r.verification
    fb = r.feedback
    mode = "open loop (blind)" if fb is None else "event feedback on " + ", ".join(fb.parameters)
    lines = [
        f"optcycle solve: {r.name} (model {r.model}, {mode}), target theta {math.degrees(r.target['theta']):.4g} deg,"
        f" X {r.target['X']:.4g} m",
        "  plate        " + plate_line(r.plate_params()),
        "  fixed point  " + state_line(r.s_star()),
        f"  events       t_liftoff {r.events['t_liftoff']:.6f} s   t_flight {r.events['t_flight']:.6f} s"
        f"   dt3 {r.events['dt3']:.6f} s",
    ]
    if r.plate_travel is not None:
        lines.append(f"  stage        net travel {r.plate_travel * 1e3:+.4g} mm per cycle at the fixed point")
    if fb is not None:
        rows = [[name] + [f"{k:+.4e}" for k in row] for name, row in zip(fb.parameters, fb.K)]
        law = "p_k = p* + K (m_k - s*)" + (" + K_i z_k,  z_0 = 0,  z_{k+1} = z_k + e_k" if fb.integral else "")
        lines += [f"  gain K       {law}", table(rows, ["", "theta (/rad)", "dtheta (/(rad/s))", "X (/m)"], "    ")]
        if fb.integral:
            units = {"theta": "theta (/rad)", "dtheta": "dtheta (/(rad/s))", "X": "X (/m)"}
            rows = [[name] + [f"{k:+.4e}" for k in row] for name, row in zip(fb.parameters, fb.integral.K_i)]
            lines += [f"  gain K_i     integral action on the errors e of {', '.join(fb.integral.errors)}",
                      table(rows, [""] + [units[e] for e in fb.integral.errors], "    ")]
    rows = [[complex_str(z), f"{abs(z):.6f}"] for z in r.multiplier_array()]
    lines += ["  multipliers", table(rows, ["z", "|z|"], "    ")]
    bound = ""
    if fb is None:
        b = r.bound.get("abs_cos_theta", r.bound["sqrt_abs_det"])
        name = "|cos theta*|" if "abs_cos_theta" in r.bound else "sqrt|det A|"
        bound = f"   (open-loop lower bound {name} = {b:.6f}; the position multiplier is 1: neutral)"
    lines.append(f"  spectral radius {r.spectral_radius:.6f} of the designed modes{bound}")
    sv = r.solver
    took = f", {wall_s:.2f} s" if wall_s is not None else ""
    lines.append(f"  solver       {sv['status']}, {sv['iterations']} iterations{took} ({sv['objective']} objective; "
                 f"start: {sv['start']})")
    lines += limit_lines(r)
    lines += [f"  verification {'PASSED' if v.passed else 'FAILED'}", verification_rows(v, r.object["mu"])]
    lines += [f"    FAILED: {f}" for f in v.failures] + [f"    warning: {w}" for w in v.warnings]
    if r.robustness is not None:
        lines.append(robustness_summary(r, r.robustness))
    return "\n".join(lines)


def limit_lines(r) -> list[str]:
    """The designed cycle's values beside the problem's limits (simulator), and what binds at the optimum."""
    keyed = [c for c in r.verification.checks if c.key]
    lines = []
    if keyed:
        rows = []
        for c in keyed:
            unit = f" {c.unit}" if c.unit else ""
            state = "VIOLATED" if not c.ok else ("ACTIVE" if c.binding else "")
            rows.append([c.what, f"{c.value:.4g}{unit}", f"{c.sense} {c.limit:.4g}{unit}", c.key, state])
        lines += ["  limits       the designed cycle (simulator) beside the problem's limits",
                  table(rows, ["", "value", "limit", "key", ""], "    ")]
    binding = [b for b in r.active if b.key]
    lines.append("  binding      " + ("; ".join(f"{b.what} [{b.key}]" for b in binding) if binding else
                                     "nothing the problem file sets is active at the optimum"))
    return lines


def robustness_summary(r, rob) -> str:
    """The Monte-Carlo's figures per model beside its goals."""
    lines = [f"  Monte-Carlo  {rob.runs} runs x {rob.cycles} cycles (seed {rob.seed}; errors after {rob.transient} "
             f"cycles) against the uncertainty set: {'goals MET' if rob.passed else 'goals MISSED'}"]
    rows = []
    for model, st in rob.models.items():
        def pct(x):
            return f"{100 * x:.3g} %"
        rows.append([model, pct(st.survival), pct(st.slip_share),
                     "-" if st.theta_err_median_deg is None else f"{st.theta_err_median_deg:.3g} / {st.theta_err_p95_deg:.3g}",
                     "-" if st.X_err_median is None else f"{1e3 * st.X_err_median:.3g} / {1e3 * st.X_err_p95:.3g}",
                     f"{st.stage_excursion:.3g}", "-" if st.mean_cycles_to_failure is None else f"{st.mean_cycles_to_failure:.4g}",
                     pct(st.limit_share)])
    lines.append(table(rows, ["model", "survive", "cycles slip", "|theta err| deg (median / 95 %)",
                              "|X err| mm (median / 95 %)", "stage m", "cycles to failure", "limits broken"], "    "))
    lines += limit_share_lines(rob)
    if rob.corners:
        fell = [c for c in rob.corners if not c.survived]
        worst = max((c.max_theta_err_deg or 0.0) for c in rob.corners if c.survived) if len(fell) < len(rob.corners) else None
        lines.append(f"    the set's {len(rob.corners)} corners, started on the nominal cycle: "
                     + (f"{len(fell)} fall" if fell else "all survive")
                     + ("" if worst is None else f" (the survivors' largest |theta - target| {worst:.3g} deg)"))
    lines += [f"    MISSED: {f}" for f in rob.failures]
    return "\n".join(lines)


def limit_share_lines(rob) -> list[str]:
    """Which limits the Monte-Carlo's corrected plates broke: per model and key the share of cycles, beside the
    goal on breaking any (none for a file written before the keys were recorded)."""
    keys = sorted({k for st in rob.models.values() for k in st.limit_shares})
    if not keys:
        return []
    goal = rob.goals.get("limits")
    head = ("    limits broken, share of cycles per key" +
            (f" (goal: any limit on <= {100 * goal:.3g} % of cycles, uncertainty.goals.limits)" if goal is not None
             else ""))
    rows = [[model, f"{100 * st.limit_share:.3g} %"] +
            [f"{100 * st.limit_shares[k]:.3g} %" if k in st.limit_shares else "-" for k in keys]
            for model, st in rob.models.items()]
    return [head, table(rows, ["model", "any"] + keys, "    ")]


def verification_rows(v, mu: float) -> str:
    def num(x, fmt):
        return "-" if x is None else format(x, fmt)
    pert = "-"
    if v.perturbation:
        pert = f"+{math.degrees(v.perturbation[0]):.3g} deg" + (f", +{v.perturbation[2] * 1e3:.3g} mm"
                                                              if v.perturbation[2] else "")
    rows = [
        ["fixed-point residual", num(v.fixed_point_residual, ".2e"), "(simulator, max over s)"],
        ["monodromy NLP vs FD", num(v.monodromy_agreement, ".2e"), "(relative, scaled coordinates)"],
        ["perturbed start", pert, f"{'converged' if v.converged else 'did NOT converge'} at "
                                  f"{num(v.observed_rate, '.4g')}/cycle (linearisation: {num(v.predicted_rate, '.4g')}"
                                  " over the same cycles)"],
        ["min normal force", f"{num(v.min_normal_force, '.4g')} N", ""],
        ["max |f|/N", num(v.max_friction_ratio, ".4g"), f"(mu = {mu:g}, where N >= n_min)"],
        ["slip window", f"{num(None if v.slip_window_s is None else v.slip_window_s * 1e6, '.3g')} us",
         "(before lift-off)"],
        ["min flight clearance", f"{num(v.min_clearance, '.3g')} m", ""],
        ["flight apex", f"{num(v.apex, '.4g')} m", ""],
        ["stage", f"{num(None if v.plate_travel is None else 1e3 * v.plate_travel, '+.3g')} mm/cycle",
         f"(net travel at the fixed point; {num(v.stage_excursion, '.4g')} m the farthest from its start over the "
         "perturbed transient)"],
    ]
    if v.initial is not None:
        ini = v.initial
        state = ("converged" if ini.converged else f"FALLS ({ini.stopped})" if ini.stopped else
                 "closing in on the cycle" if ini.reaches else "does NOT reach the cycle")
        end = (f"ends at theta {math.degrees(ini.final_state[0]):.4g} deg, X {ini.final_state[2]:.4g} m"
               if ini.final_state else "")
        rows.append(["from the initial state", f"{ini.cycles} cycles", f"{state}; {end}".rstrip("; ")])
    return table(rows, indent="    ")


__all__ = ["check_rows", "complex_str", "design_summary", "events_line", "matrix_rows", "multiplier_rows",
           "plate_line", "side_by_side", "state_line", "table", "verification_rows"]


# --- range maps ----------------------------------------------------------------------------------------

RANGE_CODES = {"verification_failed": "V", "limit_active": "L", "no_cycle": "N", "unreachable": "U", "error": "E"}
RANGE_LEGEND = ("cells: the verified design's spectral radius; (V) designed, verification failed (its radius); "
                "(L) limit active; (N) no cycle; (U) unreachable; (E) internal error; * a limit at its bound. "
                "Reasons in range.csv")


def range_table(rmap) -> str:
    """One row per target inclination, one column per limit value: the radius or the failure's code."""
    values = rmap.limit_values()
    cells: dict[tuple, str] = {}
    for p in rmap.points:
        if p.verified:
            c = f"{p.spectral_radius:.4f}" + ("*" if p.binding else "")
        else:
            c = (f"{p.spectral_radius:.4f} " if p.spectral_radius is not None else "") + f"({RANGE_CODES[p.status]})"
        if p.survival is not None:
            err = "-" if p.theta_err_deg is None else f"{p.theta_err_deg:.2g} deg"
            c += f" [{100 * p.survival:.3g} %, {err}, {'met' if p.goals_met else 'MISSED'}]"
        cells[(p.limit_value, p.theta_deg)] = c + (" b" if p.kind == "bisection" else "")
    thetas = sorted({p.theta_deg for p in rmap.points})
    unit = f" {rmap.limit.unit}" if rmap.limit else ""
    header = ["theta deg"] + [f"{rmap.limit.name}={v:g}{unit}" if rmap.limit else "radius" for v in values]
    rows = [[f"{t:+.2f}"] + [cells.get((v, t), "") for v in values] for t in thetas]
    robust = ("; [survive, err, goals]: the point's Monte-Carlo: the share of runs that survive, the median "
              "|theta - target| after the transient, its goals met or MISSED (uncertainty.goals)"
              if any(p.survival is not None for p in rmap.points) else "")
    return table(rows, header) + "\n  " + RANGE_LEGEND + ("; b: a bisection point" if any(
        p.kind == "bisection" for p in rmap.points) else "") + robust


def boundary_text(b, side: str) -> str:
    if b is None:
        return ""
    if b.failed_deg is None:
        return f"{side}: the grid's end"
    return f"{side} {b.failed_deg:+g} deg (bracket {b.bracket_deg:g} deg): {b.reason}"


def range_summary(rmap) -> str:
    """The reachable interval per limit value, each boundary with its bracket and the reason beyond it."""
    lines = [f"  reachable inclinations (verified designs; boundaries by bisection to {rmap.resolution_deg:g} deg, "
             f"chains from {rmap.seed_deg:g} deg)"]
    for r in rmap.reach:
        label = rmap.label(r.limit_value)
        counts = ", ".join(f"{n} {s.replace('_', ' ')}" for s, n in r.counts.items())
        if r.interval is None:
            lines.append(f"    {label}: none around the seed {rmap.seed_deg:g} deg ({counts})")
            continue
        lo, hi = r.interval
        others = [iv for iv in r.intervals if iv != list(r.interval)]
        lines.append(f"    {label}: {lo:+g} to {hi:+g} deg ({counts})"
                     + (f"; also verified: {', '.join(f'{a:+g} to {b:+g}' for a, b in others)} deg" if others else ""))
        for b, side in ((r.lower, "below"), (r.upper, "above")):
            lines.append(f"      {boundary_text(b, side)}")
    return "\n".join(lines)
