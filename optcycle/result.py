"""The result of a design: a typed object with a stable JSON form (``cycle.json``).

SI units and radians throughout. Plots and reports read this object or its file, never the NLP.
The file also carries the whole validated problem (key ``problem``), so a result can be
re-simulated and reproduced from the file alone.
"""

from __future__ import annotations

import json
import os
import tempfile
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .cycle import FeedbackLaw, Plate
from .problem import PLATE_PARAMS, STATE_NAMES, Problem

SCHEMA_VERSION = 1


@dataclass
class Verification:
    """The simulator's verdict on a design (MODEL.md section 6, "verified")."""

    passed: bool
    fixed_point_residual: float            # max |P(s*) - s*| over the designed components
    fd_multipliers: list[dict[str, float]]
    fd_monodromy: list[list[float]]
    monodromy_agreement: float             # |M_NLP - M_FD| / |M_FD| in scaled coordinates
    converged: bool                        # the perturbed start converged at the predicted rate
    observed_rate: float                   # contraction per cycle of the perturbed start (log-linear fit)
    perturbation: list[float]              # the perturbed start's offset from s* (rad, rad/s, m)
    min_normal_force: float                # N
    max_friction_ratio: float              # |f|/N where N >= n_min m g
    slip_window_s: float
    min_clearance: float                   # m
    apex: float                            # m
    liftoff_gap_accel: float               # m/s^2
    drift: float                           # m per cycle of the orbit itself (zero for a cycle)
    failures: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)       # e.g. slip during the perturbed transient
    predicted_rate: float = float("nan")   # the same fit of the linearisation M^k delta over the same cycles


@dataclass
class Result:
    name: str
    model: str
    object: dict[str, float]
    plate: dict[str, float]
    feedback: dict[str, Any] | None
    fixed_point: dict[str, float]
    target: dict[str, float]
    events: dict[str, float]
    multipliers: list[dict[str, float]]
    spectral_radius: float
    monodromy: list[list[float]]
    solver: dict[str, Any]
    verification: Verification
    objective: str
    bound: dict[str, float]                # the structural lower bound beside the radius
    problem: dict[str, Any]
    schema_version: int = SCHEMA_VERSION

    # --- accessors -------------------------------------------------------------------------
    def plate_params(self) -> Plate:
        return Plate(*(self.plate[k] for k in PLATE_PARAMS))

    def s_star(self) -> np.ndarray:
        return np.array([self.fixed_point[k] for k in STATE_NAMES])

    def feedback_law(self) -> FeedbackLaw | None:
        if self.feedback is None:
            return None
        return FeedbackLaw(tuple(self.feedback["parameters"]), np.array(self.feedback["K"], float),
                           self.s_star(), self.plate_params())

    def problem_spec(self) -> Problem:
        return Problem.model_validate(self.problem)

    def multiplier_array(self) -> np.ndarray:
        return np.array([complex(z["re"], z["im"]) for z in self.multipliers])

    # --- JSON -------------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        return _plain(asdict(self))

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "Result":
        d = dict(data)
        d["verification"] = Verification(**d["verification"])
        return cls(**d)

    def save(self, path: str | Path) -> Path:
        """Write atomically: a half-written ``cycle.json`` never exists."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".cycle-", suffix=".json")
        try:
            with os.fdopen(fd, "w") as fh:
                json.dump(self.to_dict(), fh, indent=2)
                fh.write("\n")
            os.chmod(tmp, 0o644)                  # mkstemp makes it private; a result is for sharing
            os.replace(tmp, path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
        return path


def load_result(path: str | Path) -> Result:
    with open(path) as fh:
        return Result.from_dict(json.load(fh))


def complex_list(z: np.ndarray) -> list[dict[str, float]]:
    return [{"re": float(np.real(v)), "im": float(np.imag(v))} for v in np.asarray(z)]


def _plain(x: Any) -> Any:
    if isinstance(x, dict):
        return {k: _plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_plain(v) for v in x]
    if isinstance(x, np.ndarray):
        return _plain(x.tolist())
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    if isinstance(x, np.bool_):
        return bool(x)
    return x
