"""Physics: CasADi expressions of the two dynamics models. No solver, no I/O."""

from __future__ import annotations

from ..problem import ObjectSpec
from .base import Dynamics
from .paper import PaperDynamics
from .rigid import RigidDynamics

MODELS: dict[str, type[Dynamics]] = {"paper": PaperDynamics, "rigid": RigidDynamics}


def make_dynamics(model: str, obj: ObjectSpec) -> Dynamics:
    """The dynamics model ``model`` ('paper' or 'rigid') for the object ``obj``."""
    try:
        return MODELS[model](obj)
    except KeyError:
        raise ValueError(f"unknown model {model!r}; choose one of {sorted(MODELS)}") from None


__all__ = ["Dynamics", "PaperDynamics", "RigidDynamics", "MODELS", "make_dynamics"]
