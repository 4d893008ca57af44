"""The plate's motion primitive and the plate law of one cycle (MODEL.md sections 2-3).

Plain arithmetic only, so every function works on floats, numpy arrays and CasADi symbols.
"""

from __future__ import annotations

from typing import Any

PEAK_SPEED = 1.875
"""Peak of p'(t) in units of D/T."""
PEAK_ACCEL = 10.0 / 3.0**0.5
"""Peak of |p''(t)| in units of D/T^2 (= 5.7735)."""


def quintic(t: Any, T: Any, D: Any) -> tuple[Any, Any, Any]:
    """Position, velocity and acceleration of ``p(t, T, D) = D (10 s^3 - 15 s^4 + 6 s^5)``, ``s = t/T``.

    Valid for ``0 <= t <= T``; it moves a distance ``D`` in time ``T`` from rest to rest with
    zero acceleration at both ends.
    """
    s = t / T
    s2 = s * s
    pos = D * s2 * s * (10.0 - 15.0 * s + 6.0 * s2)
    vel = D / T * s2 * (30.0 - 60.0 * s + 30.0 * s2)
    acc = D / T**2 * s * (60.0 - 180.0 * s + 120.0 * s2)
    return pos, vel, acc


def quintic_jerk(t: Any, T: Any, D: Any) -> Any:
    """Third derivative of the quintic (used by event-time sensitivities of the lift-off guard)."""
    s = t / T
    return D / T**3 * (60.0 - 360.0 * s + 360.0 * s * s)
