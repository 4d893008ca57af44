"""The article's and docs/model.md's formulas typed in plain Python: the references the tests compare to.

Nothing here calls optcycle. Functions that return ``(value, scale)`` give with the value the sum of
the absolute values of its terms, the honest scale for a relative rounding tolerance.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq


def p_pos(t, T, D):
    """The plate primitive p(t, T, D) = D (10 s^3 - 15 s^4 + 6 s^5), s = t / T (docs/model.md section 2)."""
    s = t / T
    return D * (10 * s**3 - 15 * s**4 + 6 * s**5)


def p_vel(t, T, D):
    s = t / T
    return D / T * (30 * s**2 - 60 * s**3 + 30 * s**4)


def p_acc(t, T, D):
    s = t / T
    return D / T**2 * (60 * s - 180 * s**2 + 120 * s**3)


def eq7(th, Xdd, m, r, rc, I, g):
    """Article Eq. 7 (roll), with its two terms for the error scale."""
    terms = (-m * g * rc * math.sin(th), (rc * math.cos(th) - r) * m * Xdd)
    return sum(terms) / (I + m * r**2), sum(abs(x) for x in terms) / (I + m * r**2)


def eq18(th, a, phi, m, r, rc, I, g):
    """Article Eq. 18 (hop) with the signed acceleration ``a`` along ``phi``."""
    terms = (-m * g * rc * math.sin(th), m * a * (rc * math.cos(th + phi) - r * math.cos(phi)))
    return sum(terms) / (I + m * r**2), sum(abs(x) for x in terms) / (I + m * r**2)


def rigid_thdd(th, w, Xdd, Ydd, m, r, rc, I, g):
    """Lagrangian of the rolling disk (docs/model.md section 4), solved for theta''."""
    J = I + m * (r**2 + rc**2 - 2 * r * rc * math.cos(th))
    terms = (-m * (g + Ydd) * rc * math.sin(th), m * Xdd * (rc * math.cos(th) - r), -m * r * rc * math.sin(th) * w**2)
    return sum(terms) / J, sum(abs(x) for x in terms) / J


def liftoff_time(g: float, dt2: float, dy2: float) -> float:
    """Paper model: first root after mid-hop of N / m = g + Ys''(t) = 0.

    Ys'' = dy2/dt2^2 (60 s - 180 s^2 + 120 s^3): a cubic in s, rooted by numpy and polished by brentq.
    """
    roots = np.roots([120.0, -180.0, 60.0, g * dt2**2 / dy2])
    s0 = min(z.real for z in roots if abs(z.imag) < 1e-9 and 0.5 < z.real < 1.0)
    return brentq(lambda t: g + p_acc(t, dt2, dy2), (s0 - 1e-6) * dt2, (s0 + 1e-6) * dt2,
                  xtol=1e-15, rtol=4 * np.finfo(float).eps)


def ballistic_landing_time(g: float, t_lo: float, dt2: float, dy2: float) -> float:
    """Paper model: the centre at y1 + r + Ys(t_lo) + vy t - g t^2/2 is back at y1 + r (plate at y1)."""
    h, vy = p_pos(t_lo, dt2, dy2), p_vel(t_lo, dt2, dy2)
    return (vy + math.sqrt(vy**2 + 2 * g * h)) / g


def paper_hop(q0, obj, p):
    """The article's Eqs. 7 and 18 integrated from ``q0 = (theta, dtheta)`` at the roll's start through the roll and
    the hop until lift-off (``obj``: m, r, rc, inertia, g; ``p``: dt1, dx1, dt2, dx2, dy2). Returns the hop's
    dense solution, the lift-off time (from the hop's start) and theta'' of the hop as a function of (t, theta)."""
    m, r, rc, I, g = obj.m, obj.r, obj.rc, obj.inertia, obj.g
    D, phi = math.hypot(p.dx2, p.dy2), math.atan2(p.dy2, p.dx2)

    def hop_thdd(t, th):
        return eq18(th, p_acc(t, p.dt2, D), phi, m, r, rc, I, g)[0]

    roll = solve_ivp(lambda t, q: [q[1], eq7(q[0], p_acc(t, p.dt1, p.dx1), m, r, rc, I, g)[0]], (0, p.dt1),
                     list(q0), method="DOP853", rtol=1e-12, atol=1e-13)
    t_lo = liftoff_time(g, p.dt2, p.dy2)
    hop = solve_ivp(lambda t, q: [q[1], hop_thdd(t, q[0])], (0, t_lo), roll.y[:, -1], method="DOP853",
                    rtol=1e-12, atol=1e-13, dense_output=True)
    return hop, t_lo, hop_thdd


def paper_cycle(s0, obj, p) -> np.ndarray:
    """One cycle of the paper model on the section state (theta, dtheta, X), by hand: roll and hop
    (:func:`paper_hop`), rolling without slip (the contact point moves r dtheta along the plate), the centre's
    ballistic flight (theta'' = 0) from the plate's velocity plus r dtheta until it is back at y1 + r, and the
    article's impact dtheta+ = dtheta- cos^2(theta-); X is where the centre lands."""
    hop, t_lo, _ = paper_hop(s0[:2], obj, p)
    th, w = hop.y[:, -1]
    t_fl = ballistic_landing_time(obj.g, t_lo, p.dt2, p.dy2)
    x_lo = s0[2] + p.dx1 + p_pos(t_lo, p.dt2, p.dx2) + obj.r * (th - s0[0])
    vx = p_vel(t_lo, p.dt2, p.dx2) + obj.r * w
    th = th + w * t_fl
    return np.array([th, w * math.cos(th) ** 2, x_lo + vx * t_fl])


def roll_friction_ratio_upright(m, r, rc, I, g, dt1, dx1) -> float:
    """Peak |f|/N of the paper's roll at theta = 0: f = m Xs'' (1 - r (r - rc) / (I/m + r^2)), N = m g."""
    return (1 - r * (r - rc) / (I / m + r**2)) * (10 / math.sqrt(3)) * abs(dx1) / dt1**2 / g


def meets_goals(goals: dict, stats: dict, corners: list[dict] = ()) -> bool:
    """docs/model.md section 8: one model's Monte-Carlo figures against ``uncertainty.goals`` (survival at least
    its goal; slip, the median errors, the stage's excursion and the share of cycles breaking a limit at most; a
    figure not measured, None, misses its goal); and every corner run of the set survives."""
    if any(stats[k] is None for k in ("theta_err_median_deg", "X_err_median")):
        return False
    if not all(c["survived"] for c in corners):
        return False
    return (stats["survival"] >= goals["survival"] and stats["slip_share"] <= goals["slip"]
            and stats["theta_err_median_deg"] <= goals["theta_err_deg"] and stats["X_err_median"] <= goals["X_err"]
            and stats["stage_excursion"] <= goals["excursion"] and stats["limit_share"] <= goals["limits"])
