"""docs/model.md is what the repository's references point at: every "docs/model.md section N" names a
section the page has, and no file outside the three the lead engineer is editing still points at the team
spec that lives outside the repository."""

from __future__ import annotations

import os
import re
from pathlib import Path

from helpers import ROOT

DOC = ROOT / "docs" / "model.md"
OLD = "MODEL" + ".md"                      # spelled so that this file does not match itself
PENDING: set[str] = set()
"""Files still allowed to say the old name (none now: every reference points at docs/model.md)."""
TEXT = {".py", ".md", ".yaml", ".yml", ".json", ".toml", ".txt", ".cfg", ".ini"}
SKIP = {".git", ".venv", "venv", "build", "dist", "__pycache__", ".pytest_cache", ".mypy_cache", "node_modules"}

NUMS = r"(\d+(?:\s*(?:-|–|,|and|to)\s*\d+)*)"
AFTER = re.compile(r"docs/model\.md`?(?:'s)?\s*[,(:]?\s*(?:§\s*|sections?\s+)" + NUMS, re.I)
"""``docs/model.md section 8``, ``docs/model.md sections 2-3``, ``docs/model.md, section 5``."""
BARE = re.compile(r"docs/model\.md\s+(\d+)(?![\d.])")
"""``(docs/model.md 8)``."""
BEFORE = re.compile(r"sections?\s+" + NUMS + r"\s+(?:of|in)\s+(?:the\s+)?[`\[]*docs/model\.md", re.I)
"""``section 8 of docs/model.md``."""
SELF = re.compile(r"\bsections?\s+" + NUMS, re.I)
"""Inside docs/model.md itself: ``(section 9)``, ``sections 8, 9``."""


def sections(text: str) -> set[int]:
    """The numbers of a page's ``## N. Title`` headings."""
    return {int(n) for n in re.findall(r"^## (\d+)\.", text, re.M)}


def numbers(group: str) -> list[int]:
    """``"2-3"`` -> [2, 3]; ``"5, 8"`` -> [5, 8]; ``"1 to 9"`` -> 1..9."""
    out: list[int] = []
    for part in re.split(r"\s*(?:,|and)\s*", group):
        ends = [int(x) for x in re.split(r"\s*(?:-|–|to)\s*", part) if x]
        out += list(range(ends[0], ends[-1] + 1)) if len(ends) > 1 else ends
    return out


def references(text: str, own: bool = False) -> list[tuple[int, str]]:
    """Every section a text refers to in docs/model.md, with the matched words (``own``: the text is the page
    itself, where a bare "section N" means its own section N)."""
    out = []
    for rx in (SELF,) if own else (AFTER, BARE, BEFORE):
        for m in rx.finditer(text):
            out += [(n, m.group(0)) for n in numbers(m.group(1))]
    return out


def missing(text: str, have: set[int], own: bool = False) -> list[str]:
    return [f"{words!r} -> section {n}" for n, words in references(text, own) if n not in have]


def text_files() -> list[Path]:
    out = []
    for base, dirs, files in os.walk(ROOT):
        dirs[:] = [d for d in dirs if d not in SKIP and not d.endswith(".egg-info")]
        out += [Path(base) / f for f in files if Path(f).suffix in TEXT]
    return out


def _read(p: Path) -> str:
    return p.read_text(encoding="utf-8", errors="replace")


def test_the_page_keeps_the_specs_numbering():
    """Sections 1 to 9, in order, as the team spec numbered them (so "section 8" keeps its meaning)."""
    heads = [int(n) for n in re.findall(r"^## (\d+)\.", _read(DOC), re.M)]
    assert heads == list(range(1, 10))


def test_every_reference_names_a_section_that_exists():
    have = sections(_read(DOC))
    bad, found = [], 0
    for p in text_files():
        if p == Path(__file__).resolve():
            continue                       # its own examples of bad references, below
        text = _read(p)
        if "docs/model.md" not in text and p != DOC:
            continue
        own = p == DOC
        found += len(references(text, own))
        bad += [f"{p.relative_to(ROOT)}: {m}" for m in missing(text, have, own)]
    assert not bad, "references to sections docs/model.md does not have:\n" + "\n".join(bad)
    assert found >= 40, f"only {found} section references found: is the pattern still right?"


def test_nothing_outside_the_pending_files_points_at_the_team_spec():
    stale = sorted(str(p.relative_to(ROOT)) for p in text_files()
                   if p.relative_to(ROOT).as_posix() not in PENDING and OLD in _read(p))
    assert not stale, f"still say {OLD}: " + ", ".join(stale)


def test_the_checker_flags_a_missing_section():
    """The checks above can fail: a reference beyond the page's sections is reported, whatever its form."""
    have = set(range(1, 10))
    for text in ("see docs/model.md section 12", "(docs/model.md sections 8-10)", "docs/model.md, section 0",
                 "(docs/model.md 11)", "section 14 of docs/model.md", "sections 3, 10 in `docs/model.md`"):
        assert missing(text, have), text
    for text in ("docs/model.md section 9", "(docs/model.md sections 2-3)", "docs/model.md sections 5, 8",
                 "docs/model.md: 0.0152 s into the hop", "the equations of docs/model.md section 4 give 1.27-1.30"):
        assert not missing(text, have), text
    assert missing("as section 10 says", have, own=True)
    assert numbers("2-3") == [2, 3] and numbers("5, 8") == [5, 8] and numbers("1 to 9") == list(range(1, 10))
