"""Event feedback (docs/model.md sections 5, 8): after each landing the section state is measured and the
next cycle's plate parameters are corrected,

    p_k = p* + K (m_k - s*) + K_i z_k,        z_0 = 0,   z_{k+1} = z_k + e_k,

with ``m_k`` the measured section state, ``e_k`` the measured errors of the states named in
``integral.errors`` against the target (``s*`` there), ``K`` in parameter units per (rad, rad/s, m)
and ``K_i`` per rad and per m. Without integral action the law is proportional only. The arithmetic is
:mod:`optcycle.controller`'s (the dependency-free controller a stage runs), so there is one definition of it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import controller
from .plates import Plate
from .problem import STATE_NAMES


@dataclass(frozen=True)
class Integral:
    """Integral action on the errors of the named section states."""

    errors: tuple[str, ...]
    K_i: np.ndarray                       # (len(parameters), len(errors))

    @property
    def index(self) -> list[int]:
        return [STATE_NAMES.index(e) for e in self.errors]


@dataclass(frozen=True)
class FeedbackLaw:
    """Event feedback on the plate parameters named in ``parameters``."""

    parameters: tuple[str, ...]
    K: np.ndarray                         # (len(parameters), 3)
    s_star: np.ndarray                    # (3,)
    p_star: Plate
    integral: Integral | None = None

    @property
    def n_integral(self) -> int:
        return 0 if self.integral is None else len(self.integral.errors)

    def correction(self, m: np.ndarray, z: np.ndarray | None = None) -> np.ndarray:
        return controller.correction(self.K, self.s_star, m, None if self.integral is None else self.integral.K_i, z)

    def plate(self, m: np.ndarray, z: np.ndarray | None = None) -> Plate:
        """The plate parameters for measured state ``m`` (and integrator state ``z``)."""
        corr = self.correction(m, z)
        return self.p_star.replace(**{k: self.p_star[k] + float(c) for k, c in zip(self.parameters, corr)})

    def error(self, m: np.ndarray) -> np.ndarray:
        """The integrated errors ``e`` of a measured state (empty without integral action)."""
        if self.integral is None:
            return np.zeros(0)
        return controller.error(self.integral.index, self.s_star, m)

    def step(self, m: np.ndarray, z: np.ndarray) -> tuple[Plate, np.ndarray]:
        """The pure law: ``(p_k, z_{k+1})`` for measured state ``m`` and integrators ``z``."""
        return self.plate(m, z), np.asarray(z, float) + self.error(m)

    def controller(self, z0: np.ndarray | None = None) -> controller.Running:
        """The running law (:class:`optcycle.controller.Running`): the integrators kept between cycles."""
        return controller.Running(self.step, np.zeros(self.n_integral) if z0 is None else z0)


__all__ = ["FeedbackLaw", "Integral"]
