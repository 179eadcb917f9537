"""Reading TOML input files and validating them with pydantic, with one-line errors that name the field."""

from __future__ import annotations

import os
import tomllib
from typing import Any, TypeVar

from pydantic import BaseModel, Tag, ValidationError

from .errors import UavplanError
from .files import require_input_file

Model = TypeVar("Model", bound=BaseModel)

#: Tags of discriminated unions: pydantic puts the chosen tag in an error's location, which the user never wrote.
_UNION_TAGS: set[str] = set()


def union_tag(name: str) -> Tag:
    """A pydantic union tag that :func:`format_validation_error` leaves out of the field path it prints."""
    _UNION_TAGS.add(name)
    return Tag(name)


def format_validation_error(err: ValidationError) -> str:
    """All problems of a pydantic validation as ``field.path: what is wrong``, joined on one line."""
    parts = []
    for e in err.errors():
        loc = ""
        for item in e["loc"]:
            if isinstance(item, str) and item in _UNION_TAGS:
                continue
            loc += f"[{item}]" if isinstance(item, int) else (f".{item}" if loc else str(item))
        msg = "unknown key" if e["type"] == "extra_forbidden" else e["msg"].removeprefix("Value error, ")
        parts.append(f"{loc}: {msg}" if loc else msg)
    return "; ".join(parts)


def read_toml(path: str | os.PathLike[str], error: type[UavplanError], what: str) -> dict[str, Any]:
    """The parsed TOML document at ``path``; a missing or malformed file raises ``error``."""
    p = require_input_file(path, f"{what} file", error)
    try:
        return tomllib.loads(p.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise error(f"{p}: not valid TOML: {exc}") from exc


def validate(model: type[Model], raw: dict[str, Any], error: type[UavplanError], source: str) -> Model:
    """``raw`` validated as ``model``; problems raise ``error`` with a one-line message."""
    try:
        return model.model_validate(raw)
    except ValidationError as exc:
        raise error(f"{source}: {format_validation_error(exc)}") from exc
