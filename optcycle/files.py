"""Writing output files so that no half-written file is ever left: every file goes to a temporary name in
its folder and is renamed into place when complete. The temporary names in flight are remembered, so an
interrupt (:func:`discard_partial`) removes them too."""

from __future__ import annotations

import json
import os
import tempfile
import threading
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Iterator

_IN_FLIGHT: set[Path] = set()
_LOCK = threading.Lock()


@contextmanager
def atomic(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success it becomes ``path`` (same folder, one rename)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp_name = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}-", suffix=path.suffix)
    os.close(fd)
    tmp = Path(tmp_name)
    with _LOCK:
        _IN_FLIGHT.add(tmp)
    try:
        yield tmp
        os.chmod(tmp, 0o644)                  # mkstemp makes it private; results are for sharing
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
        with _LOCK:
            _IN_FLIGHT.discard(tmp)


def write_json(path: str | Path, data: Any) -> Path:
    """Write JSON (no NaN or infinities: they are not JSON) atomically."""
    with atomic(path) as tmp:
        with open(tmp, "w") as fh:
            json.dump(data, fh, indent=2, allow_nan=False)
            fh.write("\n")
    return Path(path)


def write_text(path: str | Path, text: str) -> Path:
    with atomic(path) as tmp:
        tmp.write_text(text)
    return Path(path)


def discard_partial() -> None:
    """Remove every temporary file still being written (called on an interrupt)."""
    with _LOCK:
        for tmp in list(_IN_FLIGHT):
            tmp.unlink(missing_ok=True)
        _IN_FLIGHT.clear()


__all__ = ["atomic", "discard_partial", "write_json", "write_text"]
