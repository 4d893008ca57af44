"""The article's equations, exactly (docs/model.md section 4, model ``paper``).

Eq. 7 / 18 (roll and hop; Eq. 18 with ``a cos(phi) = Xs''`` and ``a sin(phi) = Ys''``)::

    theta'' = (-m g rc sin(theta) + m Xs'' (rc cos(theta) - r) - m Ys'' rc sin(theta)) / (I + m r^2)

Normal force ``N = m (g + Ys'')`` (Eq. 16 with ``y_o'' = 0``), friction ``f = m (Xs'' + r theta'')``
(horizontal Newton on the centre with rolling; the article's Eq. 5 sign is inconsistent with its
Eqs. 3, 6 and 7), flight Eqs. 25-27 with the centre ballistic, collision Eq. 37.
"""

from __future__ import annotations

import casadi as ca

from .base import Dynamics


class PaperDynamics(Dynamics):
    name = "paper"

    def contact_accel(self, q: ca.SX, acc: ca.SX) -> ca.SX:
        m, r, rc = self.m, self.r, self.rc
        th = q[0]
        return (-self.restoring_torque(th) + m * acc[0] * (rc * ca.cos(th) - r)
                - m * acc[1] * rc * ca.sin(th)) / (self.I + m * r**2)

    def contact_forces(self, q: ca.SX, acc: ca.SX) -> tuple[ca.SX, ca.SX]:
        N = self.m * (self.g + acc[1])
        f = self.m * (acc[0] + self.r * self.contact_accel(q, acc))
        return N, f

    def liftoff_state(self, q: ca.SX, centre: ca.SX, plate_vel: ca.SX) -> ca.SX:
        # the centre leaves with the plate's velocity plus the rolling velocity r dtheta
        return ca.vertcat(q[0], q[1], centre[0], centre[1], plate_vel[0] + self.r * q[1], plate_vel[1])

    def centre(self, y: ca.SX) -> ca.SX:
        return y[2:4]

    def impact(self, y: ca.SX) -> ca.SX:
        return ca.vertcat(y[0], y[1] * ca.cos(y[0]) ** 2)
