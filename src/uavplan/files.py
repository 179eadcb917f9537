"""Checks on the files a command reads and the folders it writes, done before any computation."""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

from .errors import OutputPathError, UavplanError


def require_input_file(path: str | os.PathLike[str], what: str, error: type[UavplanError]) -> Path:
    """``path`` as a Path when it is a readable regular file; otherwise ``error`` saying what is wrong."""
    p = Path(path)
    if p.is_dir():
        raise error(f"{what} {p} is a folder, not a file")
    if not p.exists():
        raise error(f"{what} {p} does not exist")
    if not p.is_file():
        raise error(f"{what} {p} is not a regular file")
    if not os.access(p, os.R_OK):
        raise error(f"{what} {p} is not readable")
    return p


def prepare_output_dir(path: str | os.PathLike[str]) -> Path:
    """Create ``path`` (and its parents) and prove it writable, so a long run cannot end on a bad folder."""
    out = Path(path)
    if out.exists() and not out.is_dir():
        raise OutputPathError(f"output folder {out} is an existing file; choose another --out")
    try:
        out.mkdir(parents=True, exist_ok=True)
        # os.access says yes to root on a read-only mount: writing a probe file is the real test.
        with tempfile.NamedTemporaryFile(dir=out, prefix=".uavplan-write-test-"):
            pass
    except OSError as exc:
        reason = exc.strerror or type(exc).__name__
        where = f" ({exc.filename})" if exc.filename and str(exc.filename) != str(out) else ""
        raise OutputPathError(f"cannot write to output folder {out}: {reason}{where}") from None
    return out


def try_write(write: Callable[[], object]) -> str | None:
    """Run one optional writer (a figure); the reason it failed, or None, so the other outputs still get written."""
    try:
        write()
    except Exception as exc:  # a figure must never cost the user the plan it illustrates
        return f"{type(exc).__name__}: {exc}"
    return None


def write_text_atomic(path: str | os.PathLike[str], text: str) -> Path:
    """Write ``text`` to the file ``path`` through a temporary file in its folder, renamed into place.

    A failure (a full disk, an interrupt) leaves no partial file: the old file, if any, stays as it was.
    """
    out = Path(path)
    if out.is_dir():
        raise OutputPathError(f"{out} is a folder; give a file name")
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=out.parent, prefix=f".{out.name}.", suffix=".tmp")
    except OSError as exc:
        raise OutputPathError(f"cannot write {out}: {exc.strerror or exc}") from None
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline="") as fh:
            fh.write(text)
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes the file private; give it the usual permissions
        os.replace(tmp, out)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return out


def readable_json(doc: Any) -> str:
    """``doc`` as JSON text for people and programs: objects indented, each list of numbers on one line.

    A list of points (lists of numbers) gets one point per line. Floats are written as ``repr``, so they
    read back exactly; NaN and infinities raise ValueError, as ``json.dumps(..., allow_nan=False)``.
    Numeric lists go through json's C encoder in one call each (``indent`` makes json use its
    Python encoder for everything: a plan's 16,000-sample flight path took 60 ms that way).
    """
    return _json_value(doc, "") + "\n"


def _json_value(value: Any, pad: str) -> str:
    inner = pad + " "
    if isinstance(value, dict):
        if not value:
            return "{}"
        # json's own spelling of a key (it turns numbers and booleans into strings)
        items = (f"{inner}{json.dumps({k: 0})[1:-4]}: {_json_value(v, inner)}" for k, v in value.items())
        return "{\n" + ",\n".join(items) + "\n" + pad + "}"
    if isinstance(value, list | tuple) and value:
        if all(_is_number(v) for v in value):
            return json.dumps(value, allow_nan=False)
        if all(isinstance(v, list | tuple) and v and all(_is_number(u) for u in v) for v in value):
            rows = json.dumps(value, allow_nan=False)[1:-1]  # "[a, b], [c, d]": no strings, so "], [" splits rows
            return "[\n" + inner + rows.replace("], [", "],\n" + inner + "[") + "\n" + pad + "]"
        return "[\n" + ",\n".join(inner + _json_value(v, inner) for v in value) + "\n" + pad + "]"
    return json.dumps(value, allow_nan=False)


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask
