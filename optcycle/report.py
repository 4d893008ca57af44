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


def matrix_rows(M: np.ndarray, labels: Sequence[str] = ("theta", "dtheta", "X")) -> list[str]:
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
