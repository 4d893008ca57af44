"""Plate-motion families: the plate law of a cycle's contact phases, as data (docs/model.md sections 2-3).

A family names its parameters (units, physical domain) and gives each contact segment of a
cycle (``roll``, ``hop``) as a polynomial in ``s = t / T`` per axis. Everything else follows
generically from the polynomials: displacement, velocity, acceleration and jerk at any time, the exact
peak speed, acceleration, jerk and stroke (roots of the derivative), and the NLP's limit constraints.
The arithmetic is plain, so the same code evaluates floats, numpy arrays and CasADi symbols.

The plate's return after the hop is not the family's: it is the cycle's flight law (a straight
quintic that arrives at rest at the landing, :func:`return_segment`), common to every family.

Families:

- ``quintic``: the article's motion. Roll ``p(t, dt1, dx1)``; hop ``p(t, dt2, (dx2, dy2))``.
- ``via``: the roll passes through a free via-point ``xv`` at mid-roll, a 7th-order rest-to-rest
  polynomial ``dx1 q5(s) + (xv - dx1/2) 64 s^3 (1 - s)^3`` (the quintic when ``xv = dx1/2``); the
  hop as in ``quintic``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Iterator, Mapping, NamedTuple, Sequence

import numpy as np

Q5 = (0.0, 0.0, 0.0, 10.0, -15.0, 6.0)
"""Coefficients of the unit rest-to-rest quintic ``10 s^3 - 15 s^4 + 6 s^5``."""
BUMP = (0.0, 0.0, 0.0, 64.0, -192.0, 192.0, -64.0)
"""``64 s^3 (1 - s)^3``: zero with its first two derivatives at both ends, 1 at mid-segment."""
PEAK_SPEED = 1.875
"""Peak of the unit quintic's velocity, in units of D/T."""
PEAK_ACCEL = 10.0 / 3.0**0.5
"""Peak of the unit quintic's |acceleration|, in units of D/T^2 (= 5.7735)."""
PEAK_JERK = 60.0
"""Peak of the unit quintic's |jerk| ``|60 - 360 s + 360 s^2|``, in units of D/T^3: at both ends (s = 0, 1), where
it jumps to the next segment's (mid-segment it is -30)."""
SEGMENTS = ("roll", "hop")
"""A plate family's contact segments of a cycle, in order (:meth:`PlateFamily.segment`; the cycle's contact phases
run on them, :data:`optcycle.phases.PHASES`)."""
LIFTOFF_SEGMENT = SEGMENTS[-1]
"""The segment the disk lifts off from (the cycle's lift-off phase runs on it; :mod:`optcycle.phases` checks): its
duration bounds the lift-off, its deceleration lifts the disk off, its direction is the toss's, and the flight law
finishes it."""
STAGE_SEGMENTS = SEGMENTS + ("return",)
"""Every plate motion of a cycle a stage limit applies to: the contact segments and the return after the hop
(:func:`return_segment`, the flight law's)."""
LIMITED = ("speed", "accel", "stroke", "jerk")
"""The plate quantities a ``limits:`` key bounds in every segment, as the keys of :func:`peaks` and the names of
the limit rows; ``jerk`` only where the problem declares ``limits.jerk``."""
SAMPLES = 41
"""Points per segment where a family without closed-form peaks constrains speed and acceleration."""
SAMPLED_MARGIN = 0.01
"""Sampled limit constraints hold with this relative margin, so that the exact peak between two
samples stays inside the limit the verifier checks."""


@dataclass(frozen=True)
class Param:
    """One plate parameter: name, unit, meaning; ``positive`` ones must be > 0 (durations, the rise)."""

    name: str
    unit: str
    description: str
    positive: bool = False


class Segment(NamedTuple):
    """A plate motion ``T`` long. Each axis is a sum of terms ``amplitude * poly(s)``, ``s = t / T``, with
    ``poly`` given by its coefficients (low order first): the amplitudes carry the parameters, the
    polynomials are exact numbers (so a rest-to-rest end is exactly at rest)."""

    T: Any
    cx: tuple
    cy: tuple


def _horner(c: Sequence[Any], s: Any) -> Any:
    out = 0.0 * s + c[-1]
    for ck in reversed(c[:-1]):
        out = out * s + ck
    return out


def _deriv(c: Sequence[Any], order: int = 1) -> tuple:
    for _ in range(order):
        c = tuple(k * c[k] for k in range(1, len(c))) or (0.0,)
    return tuple(c)


def _axis(terms, s: Any, order: int) -> Any:
    return sum(a * _horner(_deriv(c, order), s) for a, c in terms)


def motion(seg: Segment, t: Any, orders: int = 3) -> tuple[tuple[Any, Any], ...]:
    """Displacement, velocity and acceleration ``((x, y), (vx, vy), (ax, ay))`` of a segment at ``t`` (with
    ``orders=4`` also the jerk ``(jx, jy)``). A segment that is not a polynomial :class:`Segment` (a sampled
    path, :mod:`optcycle.sampled`) brings its own ``motion``, ``end``, ``peaks`` and ``extent``."""
    if not isinstance(seg, Segment):
        return seg.motion(t, orders)
    s = t / seg.T
    return tuple(tuple(_axis(terms, s, k) / seg.T**k for terms in (seg.cx, seg.cy)) for k in range(orders))  # type: ignore


def end(seg: Segment) -> tuple[Any, Any]:
    """Displacement at the segment's end."""
    if not isinstance(seg, Segment):
        return seg.end()
    return tuple(sum(a * sum(c) for a, c in terms) for terms in (seg.cx, seg.cy))  # type: ignore


def _poly(terms) -> np.polynomial.Polynomial:
    out = np.polynomial.Polynomial([0.0])
    for a, c in terms:
        out = out + float(a) * np.polynomial.Polynomial(np.asarray(c, float))
    return out


def _max_on_unit(P: np.polynomial.Polynomial) -> float:
    """Largest value of a polynomial on [0, 1] (ends and real critical points)."""
    pts = [0.0, 1.0]
    for z in P.deriv().roots() if P.degree() > 1 else ():
        if abs(z.imag) < 1e-9 and 0.0 < z.real < 1.0:
            pts.append(float(z.real))
    return float(max(P(np.array(pts))))


def peaks(seg: Segment) -> dict[str, float]:
    """Exact peak speed (m/s), |acceleration| (m/s^2), horizontal stroke (m) and |jerk| (m/s^3, the Cartesian
    norm ``|(jx, jy)|``, end points included) of a numeric segment: closed form for a straight quintic, the roots
    of the derivative polynomials otherwise."""
    if not isinstance(seg, Segment):
        return seg.peaks()
    T = float(seg.T)
    if len(seg.cx) == 1 and len(seg.cy) == 1 and seg.cx[0][1] is Q5 and seg.cy[0][1] is Q5:
        dx, dy = float(seg.cx[0][0]), float(seg.cy[0][0])
        D = math.hypot(dx, dy)
        return {"speed": PEAK_SPEED * D / T, "accel": PEAK_ACCEL * D / T**2, "stroke": abs(dx),
                "jerk": PEAK_JERK * D / T**3}
    px, py = _poly(seg.cx), _poly(seg.cy)
    v2, a2, j2 = (px.deriv(k) ** 2 + py.deriv(k) ** 2 for k in (1, 2, 3))
    stroke = max(_max_on_unit(px), _max_on_unit(-px))
    return {"speed": math.sqrt(max(_max_on_unit(v2), 0.0)) / T,
            "accel": math.sqrt(max(_max_on_unit(a2), 0.0)) / T**2, "stroke": stroke,
            "jerk": math.sqrt(max(_max_on_unit(j2), 0.0)) / T**3}


def straight_quintic(T: Any, dx: Any, dy: Any) -> Segment:
    """The article's primitive along a straight line: ``(dx, dy) (10 s^3 - 15 s^4 + 6 s^5)``."""
    return Segment(T, ((dx, Q5),), ((dy, Q5),))


def extent(seg: Segment) -> tuple[float, float]:
    """Smallest and largest horizontal displacement over a numeric segment, m."""
    if not isinstance(seg, Segment):
        return seg.extent()
    if len(seg.cx) == 1 and seg.cx[0][1] is Q5:
        dx = float(seg.cx[0][0])
        return min(0.0, dx), max(0.0, dx)
    px = _poly(seg.cx)
    return -_max_on_unit(-px), _max_on_unit(px)


def quintic_limits(T: Any, dx: Any, dy: Any, speed: Any, accel: Any, stroke: Any, jerk: Any = None
                   ) -> list[tuple[str, Any]]:
    """Closed-form limits of a straight quintic, squared to stay smooth (each ``<= 0``); the jerk's (its peak at
    the segment's ends) only with a ``jerk`` limit, in m^2 like the stroke's: ``D^2 <= (jerk T^3 / 60)^2`` (as
    ``60^2 D^2 - jerk^2 T^6`` its size would be 3600 times the displacement's, and a point a relative 1e-6 inside
    the limit would not read as at it)."""
    d2 = dx**2 + dy**2
    rows = [("speed", PEAK_SPEED**2 * d2 - speed**2 * T**2),
            ("accel", PEAK_ACCEL**2 * d2 - accel**2 * T**4),
            ("stroke", dx**2 - stroke**2)]
    return rows + ([("jerk", d2 - (jerk * T**3 / PEAK_JERK) ** 2)] if jerk is not None else [])


def return_segment(dt3: Any, dx3: Any, dy_hop: Any) -> Segment:
    """The plate's return after the hop: ``dx3`` sideways and down by the hop's rise in ``dt3``."""
    return straight_quintic(dt3, dx3, -dy_hop)


class PlateFamily:
    """A family of plate motions: parameters and the two contact segments of a cycle."""

    name: str = ""
    description: str = ""
    params: tuple[Param, ...] = ()

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.params)

    def units(self) -> dict[str, str]:
        return {p.name: p.unit for p in self.params}

    def segment(self, name: str, p: Mapping[str, Any]) -> Segment:  # pragma: no cover - abstract
        raise NotImplementedError

    def limits(self, name: str, p: Mapping[str, Any], speed: Any, accel: Any, stroke: Any, jerk: Any = None
               ) -> list[tuple[str, Any]]:
        """NLP constraints ``expr <= 0`` that keep a segment inside the stage's limits (the jerk only with a
        ``jerk`` limit).

        The default samples the squared speed, acceleration and jerk (with :data:`SAMPLED_MARGIN`) and the
        stroke at :data:`SAMPLES` points, both ends included; families with closed-form peaks override it."""
        seg = self.segment(name, p)
        f = 1.0 - SAMPLED_MARGIN
        out = []
        for si in np.linspace(0.0, 1.0, SAMPLES):
            v2, a2, j2 = (_axis(seg.cx, si, k) ** 2 + _axis(seg.cy, si, k) ** 2 for k in (1, 2, 3))
            out.append(("speed", v2 - (f * speed) ** 2 * seg.T**2))
            out.append(("accel", a2 - (f * accel) ** 2 * seg.T**4))
            out.append(("stroke", _axis(seg.cx, si, 0) ** 2 - (f * stroke) ** 2))
            if jerk is not None:
                out.append(("jerk", (j2 - (f * jerk) ** 2 * seg.T**6) / PEAK_JERK**2))
        return out

    def accel2(self, name: str, p: Mapping[str, Any]) -> Any:
        """A smooth measure of a segment's squared acceleration, m^2/s^4, for the NLP's effort term: the
        mean over :data:`SAMPLES` points (families with closed-form peaks give the squared peak)."""
        seg = self.segment(name, p)
        s = np.linspace(0.0, 1.0, SAMPLES)
        return sum(_axis(seg.cx, si, 2) ** 2 + _axis(seg.cy, si, 2) ** 2 for si in s) / SAMPLES / seg.T**4

    def domain_errors(self, p: Mapping[str, float]) -> list[str]:
        """Why numeric parameters are outside the family's physical domain (empty when inside)."""
        out = []
        for prm in self.params:
            v = p[prm.name]
            if not math.isfinite(v):
                out.append(f"{prm.name} = {v} is not a finite number")
            elif prm.positive and not v > 0:
                out.append(f"{prm.name} = {v:.6g} {prm.unit} must be > 0")
        return out


_DT1 = Param("dt1", "s", "rolling duration", positive=True)
_DX1 = Param("dx1", "m", "rolling stroke")
_DT2 = Param("dt2", "s", "hop duration", positive=True)
_DX2 = Param("dx2", "m", "hop horizontal stroke")
_DY2 = Param("dy2", "m", "hop vertical stroke (rise)", positive=True)
_ALPHA = Param("alpha", "m", "flight-phase offset of the plate under the object (the article's Eq. 35)")


def _roll(name: str) -> bool:
    """Is the segment ``name`` the roll (else the hop)? Any other name is an error, not the hop."""
    if name not in SEGMENTS:
        raise ValueError(f"no plate segment {name!r}: a cycle's are {', '.join(SEGMENTS)}")
    return name == SEGMENTS[0]


class Quintic(PlateFamily):
    name = "quintic"
    description = "the article's fifth-order rest-to-rest roll and straight hop"
    params = (_DT1, _DX1, _DT2, _DX2, _DY2, _ALPHA)

    def segment(self, name: str, p: Mapping[str, Any]) -> Segment:
        if _roll(name):
            return straight_quintic(p["dt1"], p["dx1"], 0.0 * p["dx1"])
        return straight_quintic(p["dt2"], p["dx2"], p["dy2"])

    def limits(self, name, p, speed, accel, stroke, jerk=None):
        if _roll(name):
            return quintic_limits(p["dt1"], p["dx1"], 0.0, speed, accel, stroke, jerk)
        return quintic_limits(p["dt2"], p["dx2"], p["dy2"], speed, accel, stroke, jerk)

    def accel2(self, name, p):
        T, dx, dy = (p["dt1"], p["dx1"], 0.0) if _roll(name) else (p["dt2"], p["dx2"], p["dy2"])
        return PEAK_ACCEL**2 * (dx**2 + dy**2) / T**4


class Via(Quintic):
    name = "via"
    description = "a roll through a free via-point at mid-roll (7th-order rest-to-rest), the article's hop"
    params = (_DT1, _DX1, Param("xv", "m", "roll displacement at mid-roll (dx1/2 gives the quintic)"),
              _DT2, _DX2, _DY2, _ALPHA)

    def segment(self, name: str, p: Mapping[str, Any]) -> Segment:
        if not _roll(name):
            return super().segment(name, p)
        return Segment(p["dt1"], ((p["dx1"], Q5), (p["xv"] - 0.5 * p["dx1"], BUMP)), ((0.0, Q5),))

    def limits(self, name, p, speed, accel, stroke, jerk=None):
        if not _roll(name):
            return super().limits(name, p, speed, accel, stroke, jerk)
        return PlateFamily.limits(self, name, p, speed, accel, stroke, jerk)

    def accel2(self, name, p):
        return super().accel2(name, p) if not _roll(name) else PlateFamily.accel2(self, name, p)


FAMILIES: dict[str, PlateFamily] = {f.name: f for f in (Quintic(), Via())}
"""Every plate family, by the name a problem file gives in ``plate.family``."""


def family(name: str) -> PlateFamily:
    try:
        return FAMILIES[name]
    except KeyError:
        raise ValueError(f"unknown plate family {name!r}; choose one of {', '.join(FAMILIES)}") from None


class Plate(Mapping[str, Any]):
    """Plate parameters of one cycle: a read-only mapping in the family's order, with attribute access.

    Values may be floats or CasADi symbols (inside the NLP)."""

    __slots__ = ("family", "_v")

    def __init__(self, fam: PlateFamily | str, values: Mapping[str, Any] | Sequence[Any]) -> None:
        fam = family(fam) if isinstance(fam, str) else fam
        if isinstance(values, Mapping):
            missing = [n for n in fam.names if n not in values]
            if missing:
                raise ValueError(f"plate family {fam.name!r} needs {', '.join(missing)}")
            vals = tuple(values[n] for n in fam.names)
        else:
            vals = tuple(values)
            if len(vals) != len(fam.names):
                raise ValueError(f"plate family {fam.name!r} has {len(fam.names)} parameters, got {len(vals)}")
        object.__setattr__(self, "family", fam)
        object.__setattr__(self, "_v", dict(zip(fam.names, vals)))

    def __getitem__(self, k: str) -> Any:
        return self._v[k]

    def __iter__(self) -> Iterator[str]:
        return iter(self._v)

    def __len__(self) -> int:
        return len(self._v)

    def __getattr__(self, k: str) -> Any:
        try:
            return self._v[k]
        except KeyError:
            raise AttributeError(k) from None

    def __setattr__(self, k, v):  # pragma: no cover - immutable
        raise AttributeError("Plate is immutable: use replace()")

    def __repr__(self) -> str:
        return f"Plate({self.family.name}, {self._v})"

    def replace(self, **changes: Any) -> "Plate":
        unknown = set(changes) - set(self._v)
        if unknown:
            raise KeyError(f"not a parameter of plate family {self.family.name!r}: {', '.join(sorted(unknown))}")
        return Plate(self.family, {**self._v, **changes})

    def vector(self) -> np.ndarray:
        return np.array([float(v) for v in self._v.values()])

    def floats(self) -> dict[str, float]:
        return {k: float(v) for k, v in self._v.items()}

    def segment(self, name: str) -> Segment:
        return self.family.segment(name, self)

    @property
    def hop_rise(self) -> Any:
        """Height the hop lifts the plate by (the return brings it back down)."""
        return end(self.segment("hop"))[1]

    def travel(self) -> Any:
        """Horizontal displacement of the roll and the hop together."""
        return end(self.segment("roll"))[0] + end(self.segment("hop"))[0]


__all__ = ["FAMILIES", "LIMITED", "PEAK_ACCEL", "PEAK_JERK", "PEAK_SPEED", "Param", "Plate", "PlateFamily", "Segment", "end", "family",
           "extent", "motion", "peaks", "quintic_limits", "return_segment", "straight_quintic"]
