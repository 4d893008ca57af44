"""The phases of one cycle as plain data (docs/model.md section 3): each phase's name, plate segment, start and end
event, friction flag, grid and label, in order. :mod:`optcycle.cycle` builds their CasADi functions; the
transcription, the simulator, the checks and the plots iterate over :data:`PHASES`. Light (no CasADi), so that a
figure drawn from saved panels needs only this."""

from __future__ import annotations

from dataclasses import dataclass

from . import plates


@dataclass(frozen=True)
class Contact:
    """A contact phase: the disk rolls without slip on the plate's ``segment``.

    It starts at the event ``start`` (``None``: the segment's start) and ends at the event ``end``:
    ``"segment_end"`` or the name of a guard of :attr:`Cycle.guards` (a zero crossing, downwards)."""

    name: str
    segment: str
    start: str | None
    end: str
    friction: bool
    grid: str
    label: str

    kind = "contact"


@dataclass(frozen=True)
class Flight:
    """The free flight until the landing guard, then the reset (the collision map)."""

    name: str
    end: str
    label: str

    kind = "flight"


PHASES: tuple[Contact | Flight, ...] = (
    Contact("roll", "roll", None, "segment_end", True, "roll", "roll"),
    Contact("hop", "hop", None, "t_nmin", True, "hop", "hop (contact)"),
    Contact("tail", "hop", "t_nmin", "t_liftoff", False, "tail", "hop (contact)"),
    Flight("flight", "t_flight", "flight"),
)
CONTACT: tuple[Contact, ...] = tuple(p for p in PHASES if isinstance(p, Contact))
EVENTS: tuple[str, ...] = tuple(p.end for p in PHASES if p.end != "segment_end")
"""The event times a cycle locates, in order: ``t_nmin``, ``t_liftoff`` (hop start to lift-off),
``t_flight`` (lift-off to landing)."""
if tuple(dict.fromkeys(p.segment for p in CONTACT)) != plates.SEGMENTS:     # pragma: no cover - a code change
    raise ImportError(f"the contact phases run on {[p.segment for p in CONTACT]}, but a plate's segments are "
                      f"{plates.SEGMENTS} (optcycle.plates.SEGMENTS): one of the two was changed alone")
if next(p.segment for p in CONTACT if p.end == "t_liftoff") != plates.LIFTOFF_SEGMENT:   # pragma: no cover
    raise ImportError(f"the lift-off phase runs on another segment than {plates.LIFTOFF_SEGMENT!r} "
                      "(optcycle.plates.LIFTOFF_SEGMENT): one of the two was changed alone")
SPAN_LABELS: tuple[str, ...] = tuple(dict.fromkeys(p.label for p in PHASES))
"""The spans a figure shades, in order: the phases' labels, each once (the hop's tail is part of the hop's span)."""

__all__ = ["CONTACT", "Contact", "EVENTS", "Flight", "PHASES", "SPAN_LABELS"]
