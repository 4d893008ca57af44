"""A plate that follows sampled setpoints: the stage's view of a cycle, for the simulator (docs/stage.md).

A controller running at a fixed rate knows the plate only at its samples. :class:`SampledPath` joins them
with the quintic Hermite polynomial of each interval (position, velocity and acceleration matched at both
samples: a C2 path, exact where the sampled motion is itself one quintic), and :class:`SampledFamily` is a
plate family whose ``roll`` and ``hop`` are windows of such a path. :class:`optcycle.cycle.Cycle` compiles it
like any family (``Cycle(problem, family=...)``), so the simulator integrates the disk on the interpolated
plate with its own adaptive integration and event location. The polynomials are evaluated with
``plates``'s Horner arithmetic, for numbers, arrays and CasADi symbols alike (a symbolic time picks its
interval by a sum of steps; CasADi is imported only then).
"""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from .plates import SEGMENTS, Param, PlateFamily, _deriv, _horner


class SampledPath:
    """The C2 path through samples ``t`` (s) with ``X``, ``Y`` (n x >= 3: position, velocity, acceleration)."""

    def __init__(self, t: np.ndarray, X: np.ndarray, Y: np.ndarray) -> None:
        self.t = np.asarray(t, float)
        self.h = np.diff(self.t)
        self.coeffs = [self._hermite(np.asarray(a, float)[:, :3]) for a in (X, Y)]

    def _hermite(self, x: np.ndarray) -> list[np.ndarray]:
        """Per interval, the coefficients of the quintic in ``u = (t - t_i) / h`` (low order first)."""
        h = self.h
        x0, v0, a0 = x[:-1, 0], x[:-1, 1] * h, x[:-1, 2] * h**2
        A, B, C = x[1:, 0] - x0 - v0 - a0 / 2, x[1:, 1] * h - v0 - a0, x[1:, 2] * h**2 - a0
        return [x0, v0, a0 / 2, 10 * A - 4 * B + C / 2, -15 * A + 7 * B - C, 6 * A - 3 * B + C / 2]

    def window(self, a: float, b: float) -> "SampledPath":
        """The samples that cover ``[a, b]``."""
        i = max(int(np.searchsorted(self.t, a, "right")) - 1, 0)
        j = min(int(np.searchsorted(self.t, b, "left")), self.t.size - 1)
        out = object.__new__(SampledPath)
        out.t, out.h = self.t[i:j + 1], self.h[i:j]
        out.coeffs = [[c[i:j] for c in axis] for axis in self.coeffs]
        return out

    def motion(self, t: Any, orders: int = 3) -> tuple[tuple[Any, Any], ...]:
        """``((x, y), (vx, vy), ...)`` at time ``t`` (a number, an array or a CasADi symbol)."""
        if isinstance(t, (int, float, np.ndarray, np.floating)):
            i = np.clip(np.searchsorted(self.t, t, "right") - 1, 0, self.h.size - 1)
            pick = lambda arr: arr[i]                      # noqa: E731
        else:                                              # a CasADi symbol: a sum of steps picks the interval
            import casadi as ca

            steps = ca.vertcat(*[t >= tk for tk in self.t[1:-1]])

            def pick(arr):
                return float(arr[0]) + ca.dot(ca.DM(np.diff(arr)), steps)
        t0, h = pick(self.t[:-1]), pick(self.h)
        u = (t - t0) / h
        return tuple(tuple(_horner(_deriv([pick(c) for c in axis], k), u) / h**k for axis in self.coeffs)
                     for k in range(orders))


class SampledSegment:
    """The window ``[start, start + T]`` of a sampled path as a plate segment (displacements from its start)."""

    def __init__(self, path: SampledPath, start: float, T: float) -> None:
        self.path, self.start, self.T = path.window(start, start + T), float(start), float(T)
        self._x0 = [float(v) for v in self.path.motion(self.start, 1)[0]]

    def motion(self, t: Any, orders: int = 3) -> tuple[tuple[Any, Any], ...]:
        out = self.path.motion(self.start + t, orders)
        return ((out[0][0] - self._x0[0], out[0][1] - self._x0[1]),) + out[1:]

    def end(self) -> tuple[float, float]:
        return tuple(float(v) for v in self.motion(self.T, 1)[0])  # type: ignore[return-value]

    def _grid(self, orders: int = 3) -> tuple[tuple[np.ndarray, np.ndarray], ...]:
        ts = self.path.t
        return self.motion(np.unique(np.clip(np.r_[0.0, ts - self.start, self.T], 0.0, self.T)), orders)

    def peaks(self) -> dict[str, float]:
        """Speed, |acceleration|, stroke and |jerk| at the samples (and the window's ends)."""
        (x, _), v, a, j = self._grid(4)
        return {"speed": float(np.hypot(*v).max()), "accel": float(np.hypot(*a).max()), "stroke": float(abs(x).max()),
                "jerk": float(np.hypot(*j).max())}

    def extent(self) -> tuple[float, float]:
        x = self._grid()[0][0]
        return float(min(x.min(), 0.0)), float(max(x.max(), 0.0))


class SampledFamily(PlateFamily):
    """A cycle's segments (:data:`optcycle.plates.SEGMENTS`, the roll then the hop), each ``durations[name]`` long,
    one after the other from ``start``, on a sampled path."""

    name = "sampled"
    description = "roll and hop interpolated from a controller's setpoints"
    params = (Param("alpha", "m", "flight-phase offset of the plate under the object (the article's Eq. 35)"),)

    def __init__(self, path: SampledPath, durations: Mapping[str, float], start: float = 0.0) -> None:
        self.segments, t = {}, float(start)
        for name in SEGMENTS:
            self.segments[name] = SampledSegment(path, t, float(durations[name]))
            t += float(durations[name])

    def segment(self, name: str, p: Mapping[str, Any]) -> SampledSegment:  # type: ignore[override]
        return self.segments[name]


__all__ = ["SampledFamily", "SampledPath", "SampledSegment"]
