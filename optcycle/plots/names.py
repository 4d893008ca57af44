"""The figures' names and what ``--figures`` accepts: no drawing, no simulating. The package re-exports them;
:mod:`.compute` imports them from here (the package's ``__init__`` imports :mod:`.compute`)."""

from __future__ import annotations

from typing import Iterable

FIGURES = ("convergence", "snapshots", "plate", "cycle", "phase_portrait", "poincare", "multipliers")
"""Stems of the PNG figures of a result, in the order written (then ``cycle.gif``)."""
NAMES = FIGURES + ("animation",)
"""What ``--figures`` accepts: the PNG stems and ``animation`` (``cycle.gif``)."""


def check_names(names: Iterable[str]) -> tuple[str, ...]:
    """Validate figure names (``--figures``); raise ``ValueError`` naming the allowed ones."""
    names = tuple(names)
    bad = [n for n in names if n not in NAMES]
    if bad or not names:
        raise ValueError(f"unknown figure {', '.join(bad) or '(none given)'}; choose from {', '.join(NAMES)}")
    return names


__all__ = ["FIGURES", "NAMES", "check_names"]
