"""One cycle as data: the four phases, their plate law, guards and resets (MODEL.md section 3).

A cycle starts just after a landing with the plate at rest at height ``y1``:

1. ``roll``  for ``dt1``: ``Xs = p(t, dt1, dx1)``, ``Ys = y1``;
2. ``hop``   ``Xs, Ys = p(t, dt2, dx2), p(t, dt2, dy2)`` until the normal force vanishes (``t_liftoff``);
3. ``flight`` until the disk's lowest point reaches ``y1``: the plate finishes its hop, then returns
   with a quintic of duration ``dt3 = t_liftoff + t_flight - dt2`` that arrives at rest at the
   landing, moving ``dx3 = vx_liftoff dt3 + alpha`` sideways (the article's Eqs. 34-35, generalised);
4. ``collision``: the model's impact map, back on the section.

Everything here is built from the model's CasADi functions, so the simulator and the NLP share
one set of physics expressions. Times inside a phase are measured from the phase's start.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, NamedTuple

import casadi as ca
import numpy as np

from .physics import Dynamics, make_dynamics
from .physics.plate import PEAK_ACCEL, PEAK_SPEED, quintic
from .problem import PLATE_PARAMS, STATE_NAMES, Problem


class Plate(NamedTuple):
    """Plate parameters of one cycle (s, m, s, m, m, m)."""

    dt1: Any
    dx1: Any
    dt2: Any
    dx2: Any
    dy2: Any
    alpha: Any

    @property
    def phi(self) -> Any:
        """Direction of the hop, derived (``atan2(dy2, dx2)``), rad."""
        return ca.atan2(self.dy2, self.dx2) if isinstance(self.dy2, (ca.SX, ca.MX)) else math.atan2(self.dy2, self.dx2)


def contact_plate(phase: str, t: Any, p: Plate) -> tuple[tuple[Any, Any], tuple[Any, Any], tuple[Any, Any]]:
    """Plate displacement from the cycle's start, velocity and acceleration in a contact phase."""
    if phase == "roll":
        x, v, a = quintic(t, p.dt1, p.dx1)
        return (x, 0.0 * x), (v, 0.0 * v), (a, 0.0 * a)
    if phase == "hop":
        x, vx, ax = quintic(t, p.dt2, p.dx2)
        y, vy, ay = quintic(t, p.dt2, p.dy2)
        return (p.dx1 + x, y), (vx, vy), (ax, ay)
    raise ValueError(f"{phase!r} is not a contact phase")


def flight_plate(t: Any, t_liftoff: float, dt3: float, dx3: float, p: Plate) -> tuple[Any, Any]:
    """Plate displacement from the cycle's start at times ``t`` (numbers or arrays) after lift-off:
    the rest of the hop, then the return quintic."""
    tau = np.asarray(t_liftoff + np.asarray(t, float))
    (xh, yh), _, _ = contact_plate("hop", np.minimum(tau, p.dt2), p)
    sigma = np.maximum(tau - p.dt2, 0.0)
    x3, _, _ = quintic(sigma, dt3, dx3)
    y3, _, _ = quintic(sigma, dt3, p.dy2)
    hop = tau <= p.dt2
    return np.where(hop, xh, p.dx1 + p.dx2 + x3), np.where(hop, yh, p.dy2 - y3)


def plate_peaks(p: Plate, dt3: float | None = None, dx3: float | None = None) -> dict[str, Any]:
    """Peak plate speed (m/s) and acceleration (m/s^2) of the roll, the hop and (given ``dt3``,
    ``dx3``) the return after the hop, closed form: each is a straight-line quintic."""
    hop = (p.dx2**2 + p.dy2**2) ** 0.5
    peaks = {
        "roll_speed": PEAK_SPEED * abs(p.dx1) / p.dt1,
        "roll_accel": PEAK_ACCEL * abs(p.dx1) / p.dt1**2,
        "hop_speed": PEAK_SPEED * hop / p.dt2,
        "hop_accel": PEAK_ACCEL * hop / p.dt2**2,
    }
    if dt3 is not None and dx3 is not None:
        ret = (dx3**2 + p.dy2**2) ** 0.5
        peaks.update(return_speed=PEAK_SPEED * ret / dt3, return_accel=PEAK_ACCEL * ret / dt3**2)
    return peaks


@dataclass(frozen=True)
class FeedbackLaw:
    """Event feedback ``p_k = p* + K (s_k - s*)`` on the plate parameters named in ``parameters``."""

    parameters: tuple[str, ...]
    K: np.ndarray              # (len(parameters), 3), SI units: parameter units per (rad, rad/s, m)
    s_star: np.ndarray         # (3,)
    p_star: Plate

    def plate(self, s: np.ndarray) -> Plate:
        corr = self.K @ (np.asarray(s, float) - self.s_star)
        values = dict(zip(PLATE_PARAMS, self.p_star))
        for name, c in zip(self.parameters, corr):
            values[name] = values[name] + float(c)
        return Plate(**values)


class Cycle:
    """The phases of one cycle for a given model and object, as compiled CasADi functions.

    ``ode(q, t, pl)`` and ``forces(q, t, pl)`` are the contact vector field and forces with the
    plate law of a contact phase, ``pl = (T, Dx, Dy)`` (the roll has ``Dy = 0``);
    ``flight(y)`` is the flight vector field; ``landing_gap(y)`` is the landing guard (height of
    the disk's lowest point above ``y1``; the plate is back at ``y1`` at landing);
    ``centre_rates(y)`` gives the centre's velocity and acceleration in flight.
    """

    def __init__(self, problem: Problem, model: str | None = None) -> None:
        self.problem = problem
        self.model = model or problem.model
        self.dyn: Dynamics = make_dynamics(self.model, problem.object)
        self.y1 = problem.plate.y1
        self.n_min = problem.limits.n_min * problem.object.m * problem.object.g
        dyn = self.dyn
        q, t, pl = ca.SX.sym("q", 2), ca.SX.sym("t"), ca.SX.sym("pl", 3)
        acc = ca.vertcat(quintic(t, pl[0], pl[1])[2], quintic(t, pl[0], pl[2])[2])
        self.ode = ca.Function("contact_ode", [q, t, pl], [dyn.f_contact(q, acc)], ["q", "t", "pl"], ["qdot"])
        N, f = dyn.f_forces(q, acc)
        self.forces = ca.Function("contact_forces", [q, t, pl], [N, f], ["q", "t", "pl"], ["N", "f"])
        y = ca.SX.sym("y", 6)
        fy = dyn.f_flight(y)
        c = dyn.f_centre(y)
        cv = ca.jtimes(c, y, fy)
        ca_ = ca.jtimes(cv, y, fy)
        self.flight = dyn.f_flight
        self.landing_gap = ca.Function("landing_gap", [y], [c[1] - dyn.r - self.y1], ["y"], ["gap"])
        self.centre_rates = ca.Function("centre_rates", [y], [c, cv, ca_], ["y"], ["c", "cv", "ca"])
        self.liftoff = dyn.f_liftoff
        self.impact = dyn.f_impact

    @staticmethod
    def phase_plate_args(phase: str, p: Plate) -> list[Any]:
        """``pl = (T, Dx, Dy)`` of a contact phase."""
        if phase == "roll":
            return [p.dt1, p.dx1, 0.0 * p.dx1]
        return [p.dt2, p.dx2, p.dy2]

    def liftoff_state(self, s0: Any, q_lo: Any, t_lo: Any, p: Plate) -> Any:
        """Flight state at lift-off from the section state ``s0 = (theta, dtheta, X)``.

        The contact point has moved with the plate and rolled ``r (theta - theta0)``.
        """
        (dx, dy), (vx, vy), _ = contact_plate("hop", t_lo, p)
        X = s0[2] + dx + self.dyn.r * (q_lo[0] - s0[0])
        centre = ca.vertcat(X, self.y1 + dy + self.dyn.r)
        return self.liftoff(q_lo, centre, ca.vertcat(vx, vy))

    def section_after(self, y_land: Any) -> Any:
        """Section state just after the landing collision: ``(theta+, dtheta+, X)``."""
        qp = self.impact(y_land)
        c = self.dyn.f_centre(y_land)
        return ca.vertcat(qp, c[0])


def plate_of(problem: Problem) -> Plate:
    return Plate(*problem.plate.values())


__all__ = ["Cycle", "Plate", "FeedbackLaw", "STATE_NAMES", "contact_plate", "flight_plate",
           "plate_peaks", "plate_of"]
