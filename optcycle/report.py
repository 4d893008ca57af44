"""Readable terminal text for analyses, simulations and designs (units always stated)."""

from __future__ import annotations

import math
from typing import Iterable, Sequence

import numpy as np

from .problem import PLATE_PARAMS

UNITS = {"dt1": "s", "dx1": "m", "dt2": "s", "dx2": "m", "dy2": "m", "alpha": "m"}


def table(rows: Sequence[Sequence[str]], header: Sequence[str] | None = None, indent: str = "  ") -> str:
    """A compact left-aligned text table."""
    allrows = ([list(header)] if header else []) + [list(r) for r in rows]
    widths = [max(len(r[i]) for r in allrows if i < len(r)) for i in range(max(len(r) for r in allrows))]
    lines = []
    for j, r in enumerate(allrows):
        lines.append(indent + "  ".join(c.ljust(widths[i]) for i, c in enumerate(r)).rstrip())
        if header and j == 0:
            lines.append(indent + "  ".join("-" * w for w in widths))
    return "\n".join(lines)


def plate_line(p: Iterable[float]) -> str:
    vals = dict(zip(PLATE_PARAMS, p))
    parts = [f"{k} {vals[k]:.5g} {UNITS[k]}" for k in PLATE_PARAMS]
    phi = math.degrees(math.atan2(vals["dy2"], vals["dx2"]))
    return "   ".join(parts) + f"   (phi = {phi:.2f} deg)"


def state_line(s: Sequence[float]) -> str:
    return f"theta {math.degrees(s[0]):.6g} deg   dtheta {math.degrees(s[1]):.6g} deg/s   X {s[2]:.6g} m"


def complex_str(z: complex) -> str:
    z = complex(z)
    if abs(z.imag) < 1e-12 * max(1.0, abs(z.real)):
        return f"{z.real:+.6f}"
    return f"{z.real:+.6f}{z.imag:+.6f}j"


def multiplier_rows(labelled: Sequence[tuple[str, np.ndarray]]) -> str:
    rows = []
    for label, ev in labelled:
        rows.append([label] + [f"{complex_str(z)} (|{abs(z):.6f}|)" for z in ev])
    return table(rows)


def matrix_rows(M: np.ndarray) -> list[str]:
    return ["[" + " ".join(f"{v:+.8e}" for v in row) + "]" for row in np.asarray(M)]


def side_by_side(A: np.ndarray, B: np.ndarray, names: tuple[str, str] = ("AD", "FD")) -> str:
    la, lb = matrix_rows(A), matrix_rows(B)
    w = max(len(x) for x in la)
    head = f"  {names[0]:<{w}}   {names[1]}"
    return "\n".join([head] + [f"  {a:<{w}}   {b}" for a, b in zip(la, lb)])


def physics_rows(rec, mu: float, n_min_frac: float) -> str:
    """The physics checks of one simulated cycle, as a table."""
    rows = [
        ["normal force", f"min {rec.min_normal_force:.4g} N", "ok" if rec.min_normal_force >= 0 else "NEGATIVE"],
        ["friction (roll)", f"needs mu >= {rec.roll_friction_ratio:.4g}",
         "ok" if rec.roll_friction_ratio <= mu else f"slips at mu = {mu:g}"],
        [f"friction (N >= {n_min_frac:g} m g)", f"|f|/N up to {rec.max_friction_ratio:.4g}",
         "ok" if rec.max_friction_ratio <= mu else f"slips at mu = {mu:g}"],
        ["slip window", f"{rec.slip_window_s * 1e6:.3g} us before lift-off", "reported (N -> 0 while f stays finite)"],
        ["lift-off gap accel", f"{rec.liftoff_gap_accel:+.4g} m/s^2", "ok" if rec.liftoff_gap_accel >= -1e-9 else "re-contact"],
        ["flight clearance", f"min {rec.min_clearance:.4g} m", "ok" if rec.min_clearance >= -1e-9 else "HITS PLATE"],
        ["flight apex", f"{rec.apex:.4g} m above y1", ""],
    ]
    return table(rows)


def events_line(rec) -> str:
    return (f"t_liftoff {rec.t_liftoff:.9f} s   t_flight {rec.t_flight:.9f} s   dt3 {rec.dt3:.9f} s"
            f"   dx3 {rec.dx3:.6g} m")


def design_summary(r) -> str:
    """The summary ``optcycle solve`` prints: plate, fixed point, multipliers, solver, verdict."""
    v = r.verification
    fb = r.feedback
    mode = "open loop (blind)" if fb is None else "event feedback on " + ", ".join(fb["parameters"])
    s = [r.fixed_point[k] for k in ("theta", "dtheta", "X")]
    lines = [
        f"optcycle solve: {r.name} (model {r.model}, {mode}), target theta {math.degrees(r.target['theta']):.4g} deg,"
        f" X {r.target['X']:.4g} m",
        "  plate        " + plate_line([r.plate[k] for k in PLATE_PARAMS]),
        "  fixed point  " + state_line(s),
        f"  events       t_liftoff {r.events['t_liftoff']:.6f} s   t_flight {r.events['t_flight']:.6f} s"
        f"   dt3 {r.events['dt3']:.6f} s",
    ]
    if fb is not None:
        rows = [[name] + [f"{k:+.4e}" for k in row] for name, row in zip(fb["parameters"], fb["K"])]
        lines += ["  gain K       p_k = p* + K (s_k - s*)", table(rows, ["", "theta (/rad)", "dtheta (/(rad/s))", "X (/m)"], "    ")]
    ev = [complex(z["re"], z["im"]) for z in r.multipliers]
    rows = [[complex_str(z), f"{abs(z):.6f}"] for z in ev]
    lines += ["  multipliers", table(rows, ["z", "|z|"], "    ")]
    bound = ""
    if fb is None:
        b = r.bound.get("abs_cos_theta", r.bound["sqrt_abs_det"])
        name = "|cos theta*|" if "abs_cos_theta" in r.bound else "sqrt|det A|"
        bound = f"   (open-loop lower bound {name} = {b:.6f}; the position multiplier is 1: neutral)"
    lines.append(f"  spectral radius {r.spectral_radius:.6f} of the designed modes{bound}")
    sv = r.solver
    lines.append(f"  solver       {sv['status']}, {sv['iterations']} iterations, {sv['wall_s']:.2f} s "
                 f"({sv['objective']} objective; start: {sv['start']})")
    verdict = "PASSED" if v.passed else "FAILED"
    pert = f"+{math.degrees(v.perturbation[0]):.3g} deg" + (f", +{v.perturbation[2] * 1e3:.3g} mm" if len(v.perturbation) > 2 and v.perturbation[2] else "") if v.perturbation else "-"
    rows = [
        ["fixed-point residual", f"{v.fixed_point_residual:.2e}", "(simulator, max over s)"],
        ["monodromy NLP vs FD", f"{v.monodromy_agreement:.2e}", "(relative, scaled coordinates)"],
        ["perturbed start", pert, f"{'converged' if v.converged else 'did NOT converge'} at {v.observed_rate:.4g}/cycle"
                                  f" (linearisation: {v.predicted_rate:.4g} over the same cycles)"],
        ["min normal force", f"{v.min_normal_force:.4g} N", ""],
        ["max |f|/N", f"{v.max_friction_ratio:.4g}", f"(mu = {r.object['mu']:g}, where N >= n_min)"],
        ["slip window", f"{v.slip_window_s * 1e6:.3g} us", "(before lift-off)"],
        ["min flight clearance", f"{v.min_clearance:.3g} m", ""],
        ["flight apex", f"{v.apex:.4g} m", ""],
    ]
    lines += [f"  verification {verdict}", table(rows, indent="    ")]
    lines += [f"    FAILED: {f}" for f in v.failures] + [f"    warning: {w}" for w in v.warnings]
    return "\n".join(lines)
