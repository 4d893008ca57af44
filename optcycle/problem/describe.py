"""One readable line for a pydantic validation error: the key path, the bad value and what is allowed (the
keys a section accepts, a field's whole range and its description). ``root`` is the model validated: a
:class:`~.schema.Problem` (:mod:`.load`), a result file (:mod:`optcycle.result`) or a range map."""

from __future__ import annotations

import difflib
from typing import Any

from pydantic import BaseModel, ValidationError

from ..plates import FAMILIES
from .sections import PLATE_MODELS, KeyPathError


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


def describe(err: dict[str, Any], root: type[BaseModel], family: str | None = None,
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


def describe_validation_error(exc: ValidationError, root: type[BaseModel], family: str | None = None,
                              prefix: tuple[Any, ...] = ()) -> str:
    errs = exc.errors()
    return describe(first_error(exc), root, family, prefix) + _more(errs, _first_raw(errs))


__all__ = ["describe", "describe_validation_error", "first_error"]
