"""Loading problem files: YAML text to a validated :class:`Problem`, or one readable error line.

Every error names the source, the key path, the bad value, what is allowed and the key's line in
the file. The same description serves result files (:mod:`optcycle.result`).
"""

from __future__ import annotations

import difflib
from importlib import resources
from pathlib import Path
from typing import Any, Mapping

import yaml
from pydantic import BaseModel, ValidationError

from ..plates import FAMILIES
from .schema import KeyPathError, Problem, ProblemError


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


def _model_at(root: type[BaseModel], parent: tuple[Any, ...]) -> type[BaseModel] | None:
    model: Any = root
    for key in parent:
        field = getattr(model, "model_fields", {}).get(str(key))
        if field is None:
            return None
        ann = field.annotation
        model = next((a for a in getattr(ann, "__args__", (ann,)) if isinstance(a, type) and issubclass(a, BaseModel)),
                     None)
        if model is None:
            return None
    return model


def _allowed_keys(root: type[BaseModel], parent: tuple[Any, ...], family: str | None) -> list[str]:
    """The keys a mapping at key path ``parent`` accepts (the plate section: those of its family)."""
    if parent == ("plate",):
        from .schema import PLATE_MODELS
        return list(PLATE_MODELS.get(family or "quintic", PLATE_MODELS["quintic"]).model_fields)
    model = _model_at(root, parent)
    return list(model.model_fields) if model is not None else []


def _clean_loc(loc: tuple[Any, ...]) -> tuple[Any, ...]:
    """Drop pydantic's internal steps (validator names, the plate family's union tag)."""
    out = []
    for i, x in enumerate(loc):
        if isinstance(x, str) and (x.startswith("function-") or (x in FAMILIES and i > 0 and loc[i - 1] == "plate")):
            continue
        out.append(x)
    return tuple(out)


RANGE_WORDS = (("gt", "greater than"), ("ge", "greater than or equal to"), ("lt", "less than"),
               ("le", "less than or equal to"))
"""A numeric bound's words, in the order they are said (lower bound first)."""


def _field_at(root: type[BaseModel], loc: tuple[Any, ...]) -> Any:
    """The pydantic field at a key path, or None (a list item, a dict entry)."""
    model = _model_at(root, loc[:-1]) if loc else None
    return None if model is None else model.model_fields.get(str(loc[-1]))


def _range_text(err: dict[str, Any], root: type[BaseModel], path: str) -> str:
    """``key = value: must be greater than A and less than B (what it is, unit)``: the whole allowed range of the
    field (its declared bounds), not only the one broken, and the field's description."""
    field = _field_at(root, err["loc"])
    bounds = dict(err.get("ctx") or {})
    for meta in getattr(field, "metadata", ()):
        for k, _ in RANGE_WORDS:
            if getattr(meta, k, None) is not None:
                bounds[k] = getattr(meta, k)
    said = " and ".join(f"{words} {bounds[k]:g}" for k, words in RANGE_WORDS if k in bounds)
    what = f" ({field.description})" if field is not None and field.description else ""
    return f"{path} = {err.get('input')!r}: must be {said}{what}"


def _more(errs: list[dict[str, Any]], first: dict[str, Any]) -> str:
    """How many other errors the file has; a key missing beside a misspelt one is the same mistake, not counted."""
    misspelt = {_clean_loc(tuple(e["loc"]))[:-1] for e in errs if e["type"] == "extra_forbidden"}
    others = [e for e in errs if e is not first and not (e["type"] == "missing" and
                                                         _clean_loc(tuple(e["loc"]))[:-1] in misspelt)]
    n = len(others)
    return f"; the file has {n} more error{'s' if n > 1 else ''}" if n else ""


def _first_raw(errs: list[dict[str, Any]]) -> dict[str, Any]:
    return next((e for e in errs if e["type"] == "extra_forbidden"), errs[0])


def first_error(exc: ValidationError) -> dict[str, Any]:
    """The error to report: an unknown key first (a misspelt key also shows up as a missing one)."""
    err = _first_raw(exc.errors())
    cause = (err.get("ctx") or {}).get("error")
    loc = _clean_loc(tuple(err["loc"]))
    if isinstance(cause, KeyPathError):
        loc = loc + cause.path
    return {**err, "loc": loc}


def describe(err: dict[str, Any], root: type[BaseModel] = Problem, family: str | None = None,
             prefix: tuple[Any, ...] = ()) -> str:
    """One line for one validation error: key path, value, what is allowed."""
    loc = err["loc"]
    path = ".".join(str(x) for x in prefix + loc) or "(top level)"
    kind, msg = err["type"], err["msg"]
    cause = (err.get("ctx") or {}).get("error")
    if isinstance(cause, KeyPathError):
        return str(cause)
    if kind == "extra_forbidden":
        allowed = _allowed_keys(root, loc[:-1], family)
        close = difflib.get_close_matches(str(loc[-1]), allowed, n=1)
        return (f"unknown key '{path}'" + (f" (did you mean '{close[0]}'?)" if close else "") +
                (f"; allowed here: {', '.join(allowed)}" if allowed else ""))
    if kind == "missing":
        return f"missing key '{path}'"
    if kind == "union_tag_invalid":
        return f"{path}.family = {err.get('input', {}).get('family')!r}: unknown plate family; choose one of " \
               f"{', '.join(FAMILIES)}" if isinstance(err.get("input"), dict) else f"{path}: {msg}"
    if kind in ("greater_than", "greater_than_equal", "less_than", "less_than_equal"):
        return _range_text(err, root, path)
    value = err.get("input")
    msg = msg.removeprefix("Value error, ")
    return f"{path} = {value!r}: {msg}"


def describe_validation_error(exc: ValidationError, root: type[BaseModel] = Problem, family: str | None = None,
                              prefix: tuple[Any, ...] = ()) -> str:
    errs = exc.errors()
    return describe(first_error(exc), root, family, prefix) + _more(errs, _first_raw(errs))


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
        raise ProblemError(f"{source}{where}: {describe_validation_error(exc, family=_family_of(data))}") from None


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
