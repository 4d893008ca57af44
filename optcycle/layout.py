"""Named slices of a flat vector: the decision variables of the NLP and the inner unknowns of the
shooting transcription are addressed by name, never by counted offsets."""

from __future__ import annotations

from typing import Any, Iterator, Mapping

import casadi as ca
import numpy as np


class Layout:
    """An ordered set of named blocks of a flat vector, each with its symbol, bounds and start."""

    def __init__(self) -> None:
        self._blocks: dict[str, tuple[slice, Any, np.ndarray, np.ndarray, np.ndarray]] = {}
        self.size = 0

    def add(self, name: str, sym: Any, lb: Any = -np.inf, ub: Any = np.inf, x0: Any = 0.0) -> Any:
        """Append a block; returns ``sym``. ``lb``, ``ub``, ``x0`` broadcast to its size."""
        if name in self._blocks:
            raise KeyError(f"block {name!r} defined twice")
        n = int(sym.numel())
        sl = slice(self.size, self.size + n)
        self._blocks[name] = (sl, sym, *(np.broadcast_to(np.asarray(v, float), (n,)).copy() for v in (lb, ub, x0)))
        self.size += n
        return sym

    def extend(self, other: "Layout", prefix: str, sym_of: Mapping[str, Any] | None = None) -> None:
        """Append every block of ``other`` under ``prefix.name``."""
        for name, (sl, sym, lb, ub, x0) in other._blocks.items():
            self.add(f"{prefix}.{name}", sym if sym_of is None else sym_of[name], lb, ub, x0)

    def __contains__(self, name: str) -> bool:
        return name in self._blocks

    def __iter__(self) -> Iterator[str]:
        return iter(self._blocks)

    def names(self, prefix: str = "") -> list[str]:
        return [n for n in self._blocks if n.startswith(prefix)]

    def slice(self, name: str) -> slice:
        return self._blocks[name][0]

    def sym(self, name: str) -> Any:
        return self._blocks[name][1]

    @property
    def x(self) -> ca.SX:
        """All symbols stacked."""
        return ca.vertcat(*[b[1] for b in self._blocks.values()]) if self._blocks else ca.SX(0, 1)

    def stacked(self, which: str) -> np.ndarray:
        """``"lb"``, ``"ub"`` or ``"x0"`` of every block, stacked."""
        i = {"lb": 2, "ub": 3, "x0": 4}[which]
        return np.concatenate([b[i] for b in self._blocks.values()]) if self._blocks else np.zeros(0)

    def set(self, which: str, name: str, value: Any) -> None:
        i = {"lb": 2, "ub": 3, "x0": 4}[which]
        b = list(self._blocks[name])
        b[i] = np.broadcast_to(np.asarray(value, float), (b[0].stop - b[0].start,)).copy()
        self._blocks[name] = tuple(b)  # type: ignore[assignment]

    def get(self, x: Any, name: str) -> Any:
        """The block ``name`` of a vector ``x`` (numbers: a 1-D array; symbols: a column)."""
        sl = self._blocks[name][0]
        if isinstance(x, (ca.SX, ca.MX, ca.DM)):
            return x[sl.start:sl.stop]
        return np.asarray(x, float).ravel()[sl]

    def unpack(self, x: Any) -> dict[str, np.ndarray]:
        return {name: self.get(x, name) for name in self._blocks}

    def pack(self, values: Mapping[str, Any], base: np.ndarray | None = None) -> np.ndarray:
        """A vector with the given blocks set (matrices column-major, as CasADi stores them); the
        others from ``base`` (default: each block's start value)."""
        out = self.stacked("x0") if base is None else np.array(base, float)
        for name, v in values.items():
            sl = self._blocks[name][0]
            out[sl] = np.asarray(v, float).reshape(-1, order="F")
        return out


__all__ = ["Layout"]
