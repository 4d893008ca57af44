"""What both dynamics models share: symbols, the ballistic flight and compiled functions.

State conventions (radians, SI):

- contact phases: ``q = (theta, dtheta)``; the plate's acceleration ``acc = (Xs'', Ys'')``.
  ``theta`` is the inclination of CG from the downward vertical, positive when the disk has
  rolled towards +X (the contact point moves ``r dtheta``, the article's Eq. 6).
- flight: ``y = (theta, dtheta, x, y, vx, vy)`` where ``(x, y)`` is the point the model treats
  as ballistic (the centre C in ``paper``, the centre of mass G in ``rigid``).
"""

from __future__ import annotations

import casadi as ca

from ..problem import ObjectSpec


class Dynamics:
    """One dynamics model: CasADi expressions for every phase, guard, reset and force.

    Subclasses define the expression builders; this class compiles them once into named
    ``casadi.Function`` objects that the simulator and the NLP both call.
    """

    name: str = ""

    def __init__(self, obj: ObjectSpec) -> None:
        self.m, self.r, self.rc, self.g = obj.m, obj.r, obj.rc, obj.g
        self.I = obj.inertia
        self.mu = obj.mu
        q, acc = ca.SX.sym("q", 2), ca.SX.sym("acc", 2)
        y = ca.SX.sym("y", 6)
        c, v = ca.SX.sym("c", 2), ca.SX.sym("v", 2)
        N, f = self.contact_forces(q, acc)
        self.f_contact = ca.Function("contact", [q, acc], [ca.vertcat(q[1], self.contact_accel(q, acc))],
                                     ["q", "acc"], ["qdot"])
        self.f_forces = ca.Function("forces", [q, acc], [N, f], ["q", "acc"], ["N", "f"])
        self.f_liftoff = ca.Function("liftoff", [q, c, v], [self.liftoff_state(q, c, v)],
                                     ["q", "centre", "plate_vel"], ["y"])
        self.f_flight = ca.Function("flight", [y], [self.flight_rhs(y)], ["y"], ["ydot"])
        self.f_centre = ca.Function("centre", [y], [self.centre(y)], ["y"], ["c"])
        self.f_impact = ca.Function("impact", [y], [self.impact(y)], ["y"], ["q"])

    # --- shared physics -------------------------------------------------------------------
    def flight_rhs(self, y: ca.SX) -> ca.SX:
        """Free flight: the ballistic point falls under gravity, the disk spins at constant rate."""
        return ca.vertcat(y[1], 0, y[4], y[5], 0, -self.g)

    def restoring_torque(self, theta: ca.SX) -> ca.SX:
        """Gravity's torque that returns the disk to upright: ``m g rc sin(theta)``."""
        return self.m * self.g * self.rc * ca.sin(theta)

    def contact_inertia(self, theta: ca.SX) -> ca.SX:
        """Inertia about the contact point ``I + m (r^2 + rc^2 - 2 r rc cos theta)``."""
        return self.I + self.m * (self.r**2 + self.rc**2 - 2 * self.r * self.rc * ca.cos(theta))

    # --- model-specific ---------------------------------------------------------------------
    def contact_accel(self, q: ca.SX, acc: ca.SX) -> ca.SX:  # pragma: no cover - abstract
        raise NotImplementedError

    def contact_forces(self, q: ca.SX, acc: ca.SX) -> tuple[ca.SX, ca.SX]:  # pragma: no cover
        raise NotImplementedError

    def liftoff_state(self, q: ca.SX, centre: ca.SX, plate_vel: ca.SX) -> ca.SX:  # pragma: no cover
        raise NotImplementedError

    def centre(self, y: ca.SX) -> ca.SX:  # pragma: no cover
        raise NotImplementedError

    def impact(self, y: ca.SX) -> ca.SX:  # pragma: no cover
        raise NotImplementedError
