"""What the figures draw: plain arrays and numbers, computed once per result and drawn once.

:mod:`.compute` fills a :class:`Panels` from a result by running every simulation the figures need,
once; :mod:`.figures`, :mod:`.stability` and :mod:`.animation` draw from it and never simulate. A
``Panels`` saves to and loads from an ``.npz`` file (no pickle), so the same figures can be drawn in
a process that imports only numpy and matplotlib (the floor of ``bench/bench_figures.py``).

Units: SI and radians; section states are in world coordinates (X includes the target position).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field, fields, is_dataclass
from pathlib import Path
from typing import Any

import numpy as np


@dataclass
class Run:
    """Section states of a simulated run (from its start)."""

    states: np.ndarray               # (K+1, 3) s_0 .. s_K, world (empty if no cycle completed)
    plate_x0: np.ndarray             # (K+1,) world stage position at each cycle start, m
    stopped: str | None = None       # why the run ended early, if it did

    @property
    def n_cycles(self) -> int:
        return max(len(self.states) - 1, 0)


@dataclass
class Track:
    """Traced cycles of a run joined in world time and world coordinates (m, s, rad)."""

    t: np.ndarray
    k: np.ndarray                    # cycle index of each sample (0-based)
    phase: np.ndarray
    theta: np.ndarray
    dtheta: np.ndarray
    plate_x: np.ndarray              # world stage position, m
    plate_y: np.ndarray              # world plate height, m
    centre_x: np.ndarray
    centre_y: np.ndarray             # world, m
    spans: np.ndarray                # (n, 4) t_start, t_roll_end, t_liftoff, t_end of each cycle
    starts: np.ndarray               # (n+1,) world time of each cycle start (and the last end)

    @property
    def n_cycles(self) -> int:
        return len(self.spans)

    def first(self, n: int) -> "Track":
        """The first ``n`` cycles (exactly what stitching only those would give)."""
        m = self.k < n
        return Track(*(getattr(self, f.name)[m] for f in fields(self)[:9]), spans=self.spans[:n],
                     starts=self.starts[:n + 1])


@dataclass
class Orbit:
    """The designed cycle from s*: its trace, events and contact quantities, and the end of its hop."""

    t: np.ndarray                    # time from the landing, s
    contact: np.ndarray              # bool: the sample is in contact
    theta: np.ndarray
    plate_x: np.ndarray              # plate displacement from the cycle's start, m
    plate_y: np.ndarray              # plate height above y1, m
    normal: np.ndarray
    friction: np.ndarray
    t_roll: float
    t_hop: float                     # the hop segment's duration, s
    t_nmin: float                    # events from the hop's start, s
    t_liftoff: float
    t_flight: float
    dt3: float
    min_normal_force: float
    max_friction_ratio: float
    slip_window_s: float
    zoom_left: np.ndarray            # time left before lift-off, s (log-spaced)
    zoom_normal: np.ndarray          # N and f at those instants of the hop
    zoom_friction: np.ndarray


@dataclass
class PortraitStart:
    """One perturbed start of a phase portrait, in the portrait's plane coordinates."""

    offset: float                    # deg or mm, as labelled
    xy: np.ndarray                   # (n, 2) trace samples of all its cycles
    cycle: np.ndarray                # (n,) cycle index of each sample
    points: np.ndarray               # (K+1, 2) section points s_0 .. s_K (after each landing)
    stopped: bool = False


@dataclass
class Portrait:
    """A phase plane: perturbed starts and the fixed point."""

    starts: list[PortraitStart]
    fixed: np.ndarray                # (2,) the fixed point in the plane


@dataclass
class MapSlice:
    """The Poincare map of one state component around s*, the others held at s*."""

    index: int                       # 0 theta, 2 X
    values: np.ndarray               # s[index] sampled, world
    next: np.ndarray                 # the same component one cycle later (nan where a cycle fails)
    centre: float
    span: float


@dataclass
class HandTuned:
    """The problem's own plate motion, open loop: its fixed point and FD multipliers (or why none)."""

    theta_star: float | None = None  # rad
    z: np.ndarray | None = None      # multipliers, complex
    error: str | None = None


@dataclass
class Panels:
    """Everything the figures of one result (or of one plain simulation) show."""

    name: str
    model: str
    loop: str                        # "open loop", "event feedback on ...", ...
    neutral: bool                    # open loop: X is neutral
    y1: float
    X0: float
    r: float
    rc: float
    mu: float
    m: float
    g: float
    n_min: float                     # fraction of m g
    scales: np.ndarray               # (theta, dtheta, X) design scales, rad, rad/s, m
    cycles: int                      # length of the shared runs
    initial_theta_deg: float
    initial_X: float
    initial: Run | None = None       # from the problem's initial state (closed loop with feedback)
    perturbed: Run | None = None     # from s* + the verification's perturbation
    track: Track | None = None       # the first traced cycles of the perturbed (else initial) run
    s_star: np.ndarray | None = None
    perturbation: np.ndarray | None = None
    rho: float | None = None
    fixed_point_residual: float | None = None
    monodromy: np.ndarray | None = None
    z_nlp: np.ndarray | None = None
    z_fd: np.ndarray | None = None
    bound: float | None = None       # open-loop lower bound of the radius
    target_theta_deg: float | None = None
    orbit: Orbit | None = None
    portrait_theta: Portrait | None = None
    portrait_x: Portrait | None = None
    portrait_cycles: int = 0
    poincare: list[MapSlice] = field(default_factory=list)
    hand: HandTuned | None = None
    limits: list[str] = field(default_factory=list)    # the stage's peaks beside their limits, "ACTIVE" marked
    binding: list[str] = field(default_factory=list)   # constraints and bounds active at the optimum, by key
    mu_design: float | None = None                     # the friction coefficient the NLP kept the cone with (None:
                                                       # the joint NLP's, mu - 3 predicted sd per copy and phase)
    figures: list[str] = field(default_factory=list)   # the figures these panels were computed for
    simulated: int = 0               # cycles simulated to make these panels (each distinct cycle once)
    reused: int = 0                  # cycles asked for again and served from the first simulation

    @property
    def is_design(self) -> bool:
        return self.s_star is not None

    @property
    def main_run(self) -> Run | None:
        """The run the snapshots, the plate trajectory and the animation show."""
        return self.perturbed if self.perturbed is not None else self.initial

    def save(self, path: str | Path) -> Path:
        """Write an ``.npz``: arrays as arrays, everything else as one JSON string (no pickle)."""
        arrays: dict[str, np.ndarray] = {}
        meta = _encode(self, arrays, "p")
        path = Path(path)
        if path.suffix != ".npz":
            path = path.with_name(path.name + ".npz")        # what np.savez would write
        np.savez(path, __meta__=np.array(json.dumps(meta)), **arrays)
        return path

    @classmethod
    def load(cls, path: str | Path) -> "Panels":
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
        return _decode(json.loads(str(arrays.pop("__meta__"))), arrays)


_TYPES = {c.__name__: c for c in (Run, Track, Orbit, PortraitStart, Portrait, MapSlice, HandTuned, Panels)}


def _encode(obj: Any, arrays: dict[str, np.ndarray], path: str) -> Any:
    if is_dataclass(obj):
        return {"__type__": type(obj).__name__,
                **{f.name: _encode(getattr(obj, f.name), arrays, f"{path}.{f.name}") for f in fields(obj)}}
    if isinstance(obj, np.ndarray):
        arrays[path] = obj
        return {"__array__": path}
    if isinstance(obj, (list, tuple)):
        return [_encode(v, arrays, f"{path}.{i}") for i, v in enumerate(obj)]
    if isinstance(obj, np.generic):
        return obj.item()
    return obj


def _decode(obj: Any, arrays: dict[str, np.ndarray]) -> Any:
    if isinstance(obj, list):
        return [_decode(v, arrays) for v in obj]
    if isinstance(obj, dict):
        if "__array__" in obj:
            return arrays[obj["__array__"]]
        cls = _TYPES[obj["__type__"]]
        return cls(**{k: _decode(v, arrays) for k, v in obj.items() if k != "__type__"})
    return obj


__all__ = ["HandTuned", "MapSlice", "Orbit", "Panels", "Portrait", "PortraitStart", "Run", "Track"]
