"""The per-cycle controller a stage runs: one measured landing in, the next cycle's plate out (docs/stage.md).

Dependency-free on purpose (numpy and the standard library; neither CasADi nor the rest of optcycle is
imported at import time), so that it runs on a stage's controller beside nothing but ``cycle.json``.

The law is the one ``cycle.json`` states under ``feedback`` (docs/model.md sections 5, 8), in **world
coordinates** (``theta`` rad, ``dtheta`` rad/s, ``X`` m; the file's ``fixed_point`` and ``target`` are
world coordinates too)::

    p_k     = p* + K (m_k - s*) + K_i z_k        (the corrected parameters ``feedback.parameters``)
    z_{k+1} = z_k + e_k,   z_0 = 0,   e_k = m_k[errors] - s*[errors]

with ``m_k`` the state measured just after landing ``k``, ``s*`` = ``fixed_point`` (theta and X there are the
target's), ``K`` = ``feedback.K`` (parameter units per rad, rad/s, m), ``K_i`` = ``feedback.integral.K_i`` and
``errors`` = ``feedback.integral.errors`` (no ``K_i`` term without ``integral``; an open-loop result has no
``feedback`` and gives ``p*`` every cycle). The law is translation invariant, so ``m_k - s*`` is the same in
world coordinates and relative to the target: :class:`optcycle.feedback.FeedbackLaw` (what the simulator
runs, relative to the target) calls :func:`correction` and :func:`error` below, one definition of the law.

Use::

    ctl = Controller.load("results/paper/cycle.json")
    plate = ctl.plate([theta, dtheta, X])        # the next cycle's parameters; the integrators advance
    sp = ctl.setpoints(plate)                    # its 1 kHz setpoints (optcycle.setpoints; imports numpy only)
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np

STATE = ("theta", "dtheta", "X")
"""The section state's components, in the order of ``K``'s columns (rad, rad/s, m)."""


def correction(K: np.ndarray, s_star: np.ndarray, m: Sequence[float], K_i: np.ndarray | None = None,
               z: Sequence[float] | None = None) -> np.ndarray:
    """``K (m - s*) + K_i z``: the correction of the corrected parameters (``K_i z`` only with both given)."""
    corr = np.asarray(K, float) @ (np.asarray(m, float) - np.asarray(s_star, float))
    if K_i is not None and z is not None:
        corr = corr + np.asarray(K_i, float) @ np.asarray(z, float)
    return corr


def error(index: Sequence[int], s_star: np.ndarray, m: Sequence[float]) -> np.ndarray:
    """``e = m[index] - s*[index]``: the integrated errors of a measured state."""
    i = list(index)
    return np.asarray(m, float)[i] - np.asarray(s_star, float)[i]


class Running:
    """A law ``step(m, z) -> (p_k, z_{k+1})`` run cycle after cycle, its integrator state ``z`` kept between them:
    the one stateful loop, for the stage's :class:`Controller` and the simulator's
    :meth:`optcycle.feedback.FeedbackLaw.controller` alike."""

    def __init__(self, step: Callable[[Sequence[float], np.ndarray], tuple[Any, np.ndarray]], z0: Sequence[float]) -> None:
        self.step = step
        self.z = np.asarray(z0, float).copy()

    def plate(self, m: Sequence[float]) -> Any:
        """The next cycle's plate parameters for the landing just measured; the integrators advance."""
        p, self.z = self.step(m, self.z)
        return p

    def reset(self, z: Sequence[float] | None = None) -> None:
        """Start again with the integrators at ``z`` (default zero)."""
        self.z = np.zeros_like(self.z) if z is None else np.asarray(z, float).copy()


class Controller(Running):
    """The law of one ``cycle.json`` (its plain JSON data), with the integrator state ``z`` between cycles."""

    def __init__(self, data: Mapping[str, Any], source: str = "<dict>") -> None:
        try:
            plate = data["plate"]
            self.family: str = str(plate.get("family", "quintic"))
            self.p_star: dict[str, float] = {k: float(v) for k, v in plate.items() if k not in ("family", "y1")}
            self.y1 = float(plate["y1"])
            self.X0 = float(data.get("problem", {}).get("plate", {}).get("X0", 0.0))
            self.s_star = np.array([float(data["fixed_point"][k]) for k in STATE])
            self.dt3 = float(data["events"]["dt3"])
            fb = data.get("feedback")
            self.parameters: tuple[str, ...] = tuple(fb["parameters"]) if fb else ()
            self.K = np.array(fb["K"], float).reshape(len(self.parameters), 3) if fb else np.zeros((0, 3))
            integral = fb.get("integral") if fb else None
            self.errors: tuple[str, ...] = tuple(integral["errors"]) if integral else ()
            self.K_i = np.array(integral["K_i"], float).reshape(len(self.parameters), -1) if integral else None
        except (KeyError, TypeError, ValueError, AttributeError) as exc:
            raise ValueError(f"{source}: not an optcycle result's feedback law ({type(exc).__name__}: {exc})") from None
        self.source = source
        self.index = [STATE.index(e) for e in self.errors]
        super().__init__(self.law, np.zeros(len(self.errors)))

    @classmethod
    def load(cls, path: str | Path) -> "Controller":
        """The controller of a ``cycle.json`` file."""
        return cls(json.loads(Path(path).read_text(encoding="utf-8")), str(path))

    def law(self, m: Sequence[float], z: Sequence[float]) -> tuple[dict[str, float], np.ndarray]:
        """The pure law: ``(p_k, z_{k+1})`` for measured state ``m`` (world: rad, rad/s, m) and integrators ``z``."""
        corr = correction(self.K, self.s_star, m, self.K_i, z)
        p = dict(self.p_star)
        for name, c in zip(self.parameters, corr):
            p[name] += float(c)
        z_next = np.asarray(z, float) + (error(self.index, self.s_star, m) if self.index else 0.0)
        return p, z_next

    def setpoints(self, plate: Mapping[str, float], rate_hz: float = 1000.0) -> Any:
        """One cycle's setpoints (world coordinates, times from the landing) for the parameters :meth:`plate`
        gave: an :class:`optcycle.setpoints.Setpoints`. The return is planned with the designed ``dt3`` (the
        corrected cycle's own landing time is not known before its lift-off) and brings the stage back to
        ``X0``."""
        from .setpoints import cycle_setpoints
        from .plates import Plate

        return cycle_setpoints(Plate(self.family, dict(plate)), self.dt3, self.y1, self.X0, rate_hz)


__all__ = ["Controller", "STATE", "correction", "error"]
