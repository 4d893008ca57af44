"""Loading problem files: YAML text to a validated :class:`Problem`, or one readable error line.

Every error names the source, the key path, the bad value, what is allowed and the key's line in
the file (:mod:`.describe`, which serves result files too).
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path
from typing import Any, Mapping

import yaml
from pydantic import ValidationError

from .describe import describe, describe_validation_error, first_error
from .schema import Problem, ProblemError


def problems_dir() -> Path:
    """The shipped problem files: ``problems/`` of the source tree this package is imported from, else the
    installed ``optcycle.problems``. The source tree comes first: an editable install of another checkout
    (``optcycle.problems`` mapped to its folder) must not hand this tree another tree's problem files."""
    tree = Path(__file__).resolve().parents[2] / "problems"
    if (tree / "paper.yaml").is_file() and (tree.parent / "optcycle" / "__init__.py").is_file():
        return tree
    try:
        return Path(str(resources.files("optcycle.problems")))
    except ModuleNotFoundError:
        return tree


def default_problem_path() -> Path:
    """The shipped paper problem."""
    return problems_dir() / "paper.yaml"


def _line_of(root: yaml.Node | None, loc: tuple[Any, ...]) -> int | None:
    """1-based line of the deepest node along a key path in a composed YAML tree."""
    node, line = root, None
    for key in loc:
        if isinstance(node, yaml.MappingNode):
            nxt = None
            for k, v in node.value:
                if k.value == str(key):
                    nxt, line = v, k.start_mark.line + 1
                    break
            node = nxt
        elif isinstance(node, yaml.SequenceNode) and isinstance(key, int) and key < len(node.value):
            node = node.value[key]
            line = node.start_mark.line + 1
        else:
            break
    return line


def _family_of(data: Mapping[str, Any]) -> str | None:
    plate = data.get("plate")
    return plate.get("family") if isinstance(plate, Mapping) else None


def problem_from_dict(data: Any, source: str = "<dict>", root_node: yaml.Node | None = None) -> Problem:
    """Validate a problem given as a plain mapping; raise :class:`ProblemError` with one line."""
    if not isinstance(data, Mapping):
        raise ProblemError(f"{source}: expected a mapping of keys (name, model, object, plate, ...), "
                           f"got {type(data).__name__}")
    try:
        return Problem.model_validate(dict(data))
    except ValidationError as exc:
        err = first_error(exc)
        line = _line_of(root_node, tuple(err["loc"]))
        where = f" (line {line})" if line else ""
        raise ProblemError(f"{source}{where}: {describe_validation_error(exc, Problem, family=_family_of(data))}") from None


def parse_problem(text: str, source: str = "<string>") -> Problem:
    """Validate problem-file text; raise :class:`ProblemError` with one readable line."""
    try:
        root = yaml.compose(text)
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" (line {mark.line + 1})" if mark is not None else ""
        raise ProblemError(f"{source}: not valid YAML{where}: {getattr(exc, 'problem', exc)}") from None
    return problem_from_dict(data, source, root)


def load_problem(path: str | Path | Mapping[str, Any] | None = None) -> Problem:
    """Load and validate a problem: a file path, a plain mapping (as in the file), or ``None`` for the
    shipped paper problem."""
    if isinstance(path, Mapping):
        return problem_from_dict(path)
    p = Path(path) if path is not None else default_problem_path()
    if p.is_dir():
        raise ProblemError(f"{p}: is a directory, not a problem file")
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise ProblemError(f"{p}: cannot read the problem file ({exc.strerror})") from None
    except UnicodeDecodeError:
        raise ProblemError(f"{p}: not a UTF-8 text file (a problem file is YAML text)") from None
    return parse_problem(text, str(p))


__all__ = ["default_problem_path", "describe", "describe_validation_error", "first_error", "load_problem",
           "parse_problem", "problem_from_dict", "problems_dir"]
