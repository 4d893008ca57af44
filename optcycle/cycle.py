"""One cycle: the phases of :mod:`optcycle.phases` (plain data, re-exported here) with their plate law, vector
field, guard and reset as CasADi functions (docs/model.md section 3). The transcription, the simulator, the checks
and the plots iterate over :data:`PHASES`; nothing else spells the phase sequence out.

A cycle starts just after a landing, the plate at rest at height ``y1``, on the section state
``s = (theta, dtheta, X)``:

==========  =========  ===============  ===========================  =========  ========
phase       kind       plate segment    ends at (event)              friction   grid
==========  =========  ===============  ===========================  =========  ========
``roll``    contact    ``roll``         the segment's end (``dt1``)  checked    ``roll``
``hop``     contact    ``hop``          ``N = n_min`` (``t_nmin``)   checked    ``hop``
``tail``    contact    ``hop``          ``N = 0`` (``t_liftoff``)    released   ``tail``
``flight``  flight     rest of the hop,  lowest point at ``y1``      -          exact
                       then the return  (``t_flight``)
==========  =========  ===============  ===========================  =========  ========

then the model's collision map puts the cycle back on the section. The friction cone is enforced
only where ``N >= n_min`` (docs/model.md section 4): the ``tail`` is where it is released, and the
slip window is measured there. Times in a contact phase are measured from its segment's start.

The flight law (the article's Eqs. 34-35, generalised): the plate finishes its hop, then returns
with a straight quintic of duration ``dt3 = t_liftoff + t_flight - T_hop`` that arrives at rest
at the landing, moving ``dx3 = vx_C(t_liftoff) dt3 + alpha`` sideways.

Everything here is built from the model's CasADi functions, so the simulator and the NLP share
one set of physics expressions.
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from . import plates
from .phases import CONTACT, EVENTS, PHASES, Contact, Flight   # re-exported: the cycle's phases
from .physics import Dynamics, make_dynamics
from .plates import Plate
from .problem import Problem


DT3_MIN = 1e-3
"""Shortest plate return after the hop, s."""


class Cycle:
    """The phases of one cycle for a model and an object, as compiled, named CasADi functions.

    Per plate segment: ``ode[seg](q, t, p)`` (contact vector field) and ``forces[seg](q, t, p)`` (normal
    and friction force), with ``p`` the family's parameter vector. ``guards[name](q, t, p)`` for the
    contact events. ``flight(y)``, ``landing_gap(y)`` (height of the disk's lowest point above
    ``y1``), ``centre_rates(y)`` (the centre's position, velocity and acceleration in flight)."""

    def __init__(self, problem: Problem, model: str | None = None, obj=None,
                 family: plates.PlateFamily | None = None) -> None:
        """``family`` (default: the problem's) may be another plate law, e.g. a sampled path
        (:mod:`optcycle.sampled`)."""
        self.problem = problem
        self.model = model or problem.model
        self.family = family or problem.plate_family
        self.dyn: Dynamics = make_dynamics(self.model, obj or problem.object)
        self.y1 = problem.plate.y1
        self.n_min = problem.limits.n_min * self.dyn.m * self.dyn.g
        dyn, fam = self.dyn, self.family
        q, t = ca.SX.sym("q", 2), ca.SX.sym("t")
        p = ca.SX.sym("p", len(fam.names))
        plate = Plate(fam, ca.vertsplit(p))
        self.ode: dict[str, ca.Function] = {}
        self.forces: dict[str, ca.Function] = {}
        for seg in plates.SEGMENTS:
            _, _, acc = plates.motion(plate.segment(seg), t)
            acc = ca.vertcat(*acc)
            self.ode[seg] = ca.Function(f"ode_{seg}", [q, t, p], [dyn.f_contact(q, acc)], ["q", "t", "p"], ["qdot"])
            N, f = dyn.f_forces(q, acc)
            self.forces[seg] = ca.Function(f"forces_{seg}", [q, t, p], [N, f], ["q", "t", "p"], ["N", "f"])
        N_hop = self.forces[plates.LIFTOFF_SEGMENT](q, t, p)[0]
        self.guards = {"t_nmin": ca.Function("guard_nmin", [q, t, p], [N_hop - self.n_min], ["q", "t", "p"], ["g"]),
                       "t_liftoff": ca.Function("guard_liftoff", [q, t, p], [N_hop], ["q", "t", "p"], ["g"])}
        y = ca.SX.sym("y", 6)
        fy = dyn.f_flight(y)
        c = dyn.f_centre(y)
        cv = ca.jtimes(c, y, fy)
        self.flight = dyn.f_flight
        self.landing_gap = ca.Function("landing_gap", [y], [c[1] - dyn.r - self.y1], ["y"], ["gap"])
        self.centre_rates = ca.Function("centre_rates", [y], [c, cv, ca.jtimes(cv, y, fy)], ["y"], ["c", "cv", "ca"])
        self.impact = dyn.f_impact

    # --- the plate ---------------------------------------------------------------------------
    def plate(self, values: Any) -> Plate:
        """Plate parameters of this cycle's family (a mapping, a sequence or a symbol vector)."""
        if isinstance(values, Plate):
            return values
        if isinstance(values, (ca.SX, ca.MX)):
            values = ca.vertsplit(values)
        return Plate(self.family, values)

    @staticmethod
    def duration(phase: Contact, p: Plate) -> Any:
        return p.segment(phase.segment).T

    def segment_start(self, seg: str, p: Plate) -> tuple[Any, Any]:
        """Plate displacement from the cycle's start at the start of a segment."""
        x = y = 0.0
        for s in plates.SEGMENTS:
            if s == seg:
                return x, y
            ex, ey = plates.end(p.segment(s))
            x, y = x + ex, y + ey
        raise KeyError(seg)

    def plate_state(self, seg: str, t: Any, p: Plate) -> tuple[tuple[Any, Any], tuple[Any, Any], tuple[Any, Any]]:
        """Plate displacement from the cycle's start, velocity and acceleration at time ``t`` of a segment."""
        (x, y), v, a = plates.motion(p.segment(seg), t)
        x0, y0 = self.segment_start(seg, p)
        return (x0 + x, y0 + y), v, a

    def return_motion(self, dt3: Any, dx3: Any, p: Plate) -> plates.Segment:
        return plates.return_segment(dt3, dx3, p.hop_rise)

    def plate_in_flight(self, t: np.ndarray, t_liftoff: float, dt3: float, dx3: float, p: Plate
                        ) -> tuple[np.ndarray, np.ndarray]:
        """Plate displacement from the cycle's start at times ``t`` after lift-off (numbers or arrays):
        the rest of the hop, then the return."""
        tau = np.asarray(t_liftoff + np.asarray(t, float))
        T = float(p.segment(plates.LIFTOFF_SEGMENT).T)
        (xh, yh), _, _ = self.plate_state(plates.LIFTOFF_SEGMENT, np.minimum(tau, T), p)
        (xe, ye), _, _ = self.plate_state(plates.LIFTOFF_SEGMENT, T, p)
        (x3, y3), _, _ = plates.motion(self.return_motion(dt3, dx3, p), np.maximum(tau - T, 0.0))
        hop = tau <= T
        return np.where(hop, xh, xe + x3), np.where(hop, yh, ye + y3)

    # --- junctions ---------------------------------------------------------------------------
    def liftoff_state(self, s0: Any, q_lo: Any, t_lo: Any, p: Plate) -> Any:
        """Flight state at lift-off from the section state ``s0 = (theta, dtheta, X)``: the contact point
        has moved with the plate and rolled ``r (theta - theta0)``."""
        (dx, dy), (vx, vy), _ = self.plate_state(plates.LIFTOFF_SEGMENT, t_lo, p)
        X = s0[2] + dx + self.dyn.r * (q_lo[0] - s0[0])
        centre = ca.vertcat(X, self.y1 + dy + self.dyn.r)
        return self.dyn.f_liftoff(q_lo, centre, ca.vertcat(vx, vy))

    def flight_law(self, y_lo: Any, t_lo: Any, t_fl: Any, p: Plate) -> tuple[Any, Any]:
        """``(dt3, dx3)``: the plate's return duration and sideways travel (docs/model.md section 3)."""
        dt3 = t_lo + t_fl - p.segment(plates.LIFTOFF_SEGMENT).T
        cv = self.centre_rates(y_lo)[1]
        return dt3, cv[0] * dt3 + p["alpha"]

    def liftoff_gap_accel(self, y_lo: Any, t_lo: Any, p: Plate) -> Any:
        """Second derivative of the disk-plate gap just after lift-off (negative: re-contact)."""
        _, _, (_, ay) = self.plate_state(plates.LIFTOFF_SEGMENT, t_lo, p)
        return self.centre_rates(y_lo)[2][1] - ay

    def section_after(self, y_land: Any) -> Any:
        """Section state just after the landing collision: ``(theta+, dtheta+, X)``."""
        qp = self.impact(y_land)
        c = self.dyn.f_centre(y_land)
        return ca.vertcat(qp, c[0])


__all__ = ["CONTACT", "Contact", "Cycle", "DT3_MIN", "EVENTS", "Flight", "PHASES"]
