"""Setpoints for a motion controller: the plate's cycle sampled at the controller's rate (docs/stage.md).

A cycle of the plate is three segments, each a polynomial of :mod:`optcycle.plates` (nothing here writes
the plate's polynomials again): the family's ``roll`` and ``hop``, then the ``return`` (a straight quintic,
``plates.return_segment``) of duration ``dt3`` that brings the plate down to ``y1`` at rest at the landing
and sideways back to where the cycle started (``dx3 = -(roll's + hop's displacement)``: the stage is
re-centred every cycle, as ``stage.recentre`` asks; the plate's own position does not enter the disk's
motion). Positions are world coordinates: ``Xs = X0 +`` the displacement, ``Ys = y1 +`` the height gained.

The samples are at ``t = i / rate`` from the first cycle's start (a landing), ``i = 0 .. n - 1``, the last at
or after the last cycle's end, where the plate is at rest where it started. Imports numpy and
:mod:`optcycle.plates` only, so the dependency-free :mod:`optcycle.controller` can use it.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from .files import write_text
from .plates import SEGMENTS, Plate, Segment, end, motion, return_segment

COLUMNS: tuple[tuple[str, str, str], ...] = (
    ("t", "s", "time from the first cycle's start (just after a landing)"),
    ("Xs", "m", "plate horizontal position, world"), ("Ys", "m", "plate height, world"),
    ("vXs", "m/s", "horizontal velocity"), ("vYs", "m/s", "vertical velocity"),
    ("aXs", "m/s^2", "horizontal acceleration"), ("aYs", "m/s^2", "vertical acceleration"),
    ("jXs", "m/s^3", "horizontal jerk"), ("jYs", "m/s^3", "vertical jerk"))
"""The setpoint columns: name, unit, meaning."""
FORMATS = ("csv", "json")


def cycle_segments(plate: Plate, dt3: float) -> list[tuple[str, Segment]]:
    """The plate's segments of one cycle: roll, hop and the re-centring return of duration ``dt3`` (s)."""
    return ([(name, plate.segment(name)) for name in SEGMENTS]
            + [("return", return_segment(dt3, -plate.travel(), plate.hop_rise))])


@dataclass(frozen=True)
class Setpoints:
    """Sampled setpoints: ``t`` (s) and per axis ``X``, ``Y`` (n x 4: position m, velocity m/s, acceleration
    m/s^2, jerk m/s^3), with what they were made from (``info``: rate, cycles, plate, return, y1, X0)."""

    t: np.ndarray
    X: np.ndarray
    Y: np.ndarray
    info: dict[str, Any] = field(default_factory=dict)
    COLUMNS: ClassVar[tuple[tuple[str, str, str], ...]] = COLUMNS
    """The columns (name, unit, description) of :meth:`table` and the files."""

    def table(self) -> np.ndarray:
        """The columns of :data:`COLUMNS` side by side (n x 9)."""
        return np.column_stack([self.t] + [a[:, k] for k in range(4) for a in (self.X, self.Y)])

    def to_csv(self) -> str:
        i = self.info
        head = [f"optcycle setpoints: the plate's cycle in world coordinates, from {i.get('source', '?')}",
                f"rate_hz: {i['rate_hz']:g}   cycles: {i['cycles']}   period_s: {i['period_s']!r}   "
                f"samples: {self.t.size}",
                *(["plate: " + ", ".join(f"{k} = {v!r}" for k, v in i["plate"].items()),
                   f"return: dt3 = {i['dt3']!r} s, dx3 = {i['dx3']!r} m (back to the cycle's start)"] if "plate" in i else
                  [f"cycle {k + 1}: " + ", ".join(f"{n} = {v!r}" for n, v in c.items()) for k, c in
                   enumerate(i.get("plates", []))]),
                f"y1 = {i['y1']!r} m   X0 = {i['X0']!r} m",
                "columns: " + ", ".join(f"{n} [{u}] {d}" for n, u, d in COLUMNS)]
        rows = "\n".join(",".join(map(repr, row)) for row in self.table().tolist())
        return "\n".join("# " + h for h in head) + "\n" + ",".join(n for n, _, _ in COLUMNS) + "\n" + rows + "\n"

    def to_json(self) -> dict[str, Any]:
        return {"format": "optcycle setpoints", "version": 1, "frame": "world", **self.info,
                "samples": int(self.t.size),
                "columns": [{"name": n, "unit": u, "description": d} for n, u, d in COLUMNS],
                "data": {n: col.tolist() for (n, _, _), col in zip(COLUMNS, self.table().T)}}

    def write(self, path: str | Path, fmt: str = "csv") -> Path:
        """Write atomically (no half-written file) as ``csv`` or ``json``."""
        text = self.to_csv() if fmt == "csv" else json.dumps(self.to_json(), indent=1) + "\n"
        return write_text(path, text)


def sample(plate: Plate, dt3: float, y1: float, X0: float, rate_hz: float = 1000.0, cycles: int = 1) -> Setpoints:
    """``cycles`` cycles of ``plate``, sampled at ``rate_hz`` from ``t = 0`` (s, m; ``X0`` the stage's start)."""
    if not (isinstance(cycles, int) and cycles >= 1):
        raise ValueError(f"cycles = {cycles!r}: must be a whole number >= 1")
    sp = sample_sequence([(plate, dt3)] * cycles, y1, X0, rate_hz)
    info = {**sp.info, "plate": plate.floats(), "dt3": float(dt3), "dx3": -float(plate.travel())}
    del info["plates"]
    return Setpoints(sp.t, sp.X, sp.Y, info)


def sample_sequence(cycles: list[tuple[Plate, float]], y1: float, X0: float, rate_hz: float = 1000.0) -> Setpoints:
    """A sequence of cycles, one ``(plate, dt3)`` each (a transition's plan), sampled at ``rate_hz`` from
    ``t = 0``; every return re-centres the stage, so each cycle starts where the first did."""
    if not (isinstance(rate_hz, (int, float)) and math.isfinite(rate_hz) and rate_hz > 0):
        raise ValueError(f"rate = {rate_hz!r} Hz: must be a positive number")
    if not cycles:
        raise ValueError("cycles: at least one cycle is needed")
    for _, dt3 in cycles:
        if not (math.isfinite(dt3) and dt3 > 0):
            raise ValueError(f"dt3 = {dt3!r} s: the return needs a positive duration")
    chain = [cycle_segments(plate, dt3) for plate, dt3 in cycles]
    period = sum(float(s.T) for segments in chain for _, s in segments)
    t = np.arange(int(math.ceil(period * rate_hz * (1 - 1e-12))) + 1) / rate_hz
    X, Y = np.zeros((t.size, 4)), np.zeros((t.size, 4))
    x0, y0, start = float(X0), float(y1), 0.0
    for segments in chain:
        for _, seg in segments:
            T = float(seg.T)
            m = (t >= start) & (t < start + T)
            for k, (a, b) in enumerate(motion(seg, t[m] - start, 4)):
                X[m, k], Y[m, k] = a, b
            X[m, 0] += x0
            Y[m, 0] += y0
            ex, ey = end(seg)
            x0, y0, start = x0 + float(ex), y0 + float(ey), start + T
    X[t >= start, 0], Y[t >= start, 0] = x0, y0            # at rest after the last cycle
    info = {"rate_hz": float(rate_hz), "cycles": len(cycles), "period_s": period,
            "plates": [{**plate.floats(), "dt3": float(dt3), "dx3": -float(plate.travel())} for plate, dt3 in cycles],
            "y1": float(y1), "X0": float(X0)}
    return Setpoints(t, X, Y, info)


def cycle_setpoints(plate: Plate, dt3: float, y1: float, X0: float, rate_hz: float = 1000.0) -> Setpoints:
    """One cycle of ``plate`` (the controller's next cycle), times from its landing."""
    return sample(plate, dt3, y1, X0, rate_hz, 1)


def read(path: str | Path) -> Setpoints:
    """Read a file :meth:`Setpoints.write` wrote (CSV or JSON, by its first character)."""
    text = Path(path).read_text(encoding="utf-8")
    if text.lstrip().startswith("{"):
        d = json.loads(text)
        cols = np.array([d["data"][n] for n, _, _ in COLUMNS]).T
        info = {k: v for k, v in d.items() if k not in ("data", "columns")}
    else:
        lines = [ln for ln in text.splitlines() if ln and not ln.startswith("#")]
        cols = np.loadtxt(lines[1:], delimiter=",", ndmin=2)
        info = {"header": [ln[2:] for ln in text.splitlines() if ln.startswith("#")]}
    return Setpoints(cols[:, 0], cols[:, 1::2], cols[:, 2::2], info)


__all__ = ["COLUMNS", "FORMATS", "Setpoints", "cycle_segments", "cycle_setpoints", "read", "sample", "sample_sequence"]
