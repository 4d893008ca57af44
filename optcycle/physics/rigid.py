"""The exact planar rigid-body counterpart of the article's model (docs/model.md section 4, ``rigid``).

Rolling without slip on a plate that accelerates in both axes, from the Lagrangian with the
inertia about the contact point ``J(theta) = I + m (r^2 + rc^2 - 2 r rc cos theta)``::

    J theta'' + m r rc sin(theta) theta'^2 = -m (g + Ys'') rc sin(theta) + m Xs'' (rc cos(theta) - r)

Contact forces from Newton's law on G; flight with G ballistic and constant spin; an inelastic,
no-slip, no-bounce impact that conserves angular momentum about the contact point.
"""

from __future__ import annotations

import casadi as ca

from .base import Dynamics


class RigidDynamics(Dynamics):
    name = "rigid"

    def contact_accel(self, q: ca.SX, acc: ca.SX) -> ca.SX:
        m, r, rc = self.m, self.r, self.rc
        th, w = q[0], q[1]
        rhs = (-m * (self.g + acc[1]) * rc * ca.sin(th) + m * acc[0] * (rc * ca.cos(th) - r)
               - m * r * rc * ca.sin(th) * w**2)
        return rhs / self.contact_inertia(th)

    def contact_forces(self, q: ca.SX, acc: ca.SX) -> tuple[ca.SX, ca.SX]:
        # G relative to the plate: x = r theta - rc sin theta, y = r - rc cos theta (+ constants)
        m, r, rc = self.m, self.r, self.rc
        th, w = q[0], q[1]
        a = self.contact_accel(q, acc)
        f = m * (acc[0] + (r - rc * ca.cos(th)) * a + rc * ca.sin(th) * w**2)
        N = m * (self.g + acc[1] + rc * (ca.sin(th) * a + ca.cos(th) * w**2))
        return N, f

    def liftoff_state(self, q: ca.SX, centre: ca.SX, plate_vel: ca.SX) -> ca.SX:
        r, rc = self.r, self.rc
        th, w = q[0], q[1]
        G = centre + rc * ca.vertcat(-ca.sin(th), -ca.cos(th))
        vG = plate_vel + ca.vertcat((r - rc * ca.cos(th)) * w, rc * ca.sin(th) * w)
        return ca.vertcat(th, w, G, vG)

    def centre(self, y: ca.SX) -> ca.SX:
        return y[2:4] + self.rc * ca.vertcat(ca.sin(y[0]), ca.cos(y[0]))

    def angular_momentum_contact(self, y: ca.SX) -> ca.SX:
        """Angular momentum about the contact point, counted positive with theta (clockwise)."""
        th, w, vx, vy = y[0], y[1], y[4], y[5]
        dx, dy = -self.rc * ca.sin(th), self.r - self.rc * ca.cos(th)   # G - P
        return self.I * w - self.m * (dx * vy - dy * vx)

    def impact(self, y: ca.SX) -> ca.SX:
        return ca.vertcat(y[0], self.angular_momentum_contact(y) / self.contact_inertia(y[0]))
