"""The one JSON reader and writer of the package (scenes, traces, vectors, the CLI and the API).

Reading is strict in the same way everywhere, and every failure is a
:class:`~nsguard_ref.errors.SceneError` (field ``$``) whose message says what is wrong, never a raw
``json``, ``UnicodeDecodeError``, ``RecursionError`` or int-limit ``ValueError``:

- bytes must be UTF-8; one leading byte-order mark is ignored (RFC 8259 §8.1 allows it);
- a key repeated in one object is refused (``json`` would silently keep the last one);
- ``NaN``, ``Infinity`` and ``-Infinity`` (not JSON, but common in the wild) and overflowing
  literals such as ``1e400`` are read as non-finite floats, which every field of the scene and
  trace layouts refuses *by name* (``ego.speed_mps: must be a finite number``);
- an integer of more than :data:`MAX_INT_DIGITS` digits is refused (no field's range needs one,
  and Python refuses to convert beyond 4,300 digits with a message that names nothing);
- nesting too deep for the reader's recursion (about 1,000 levels; the scene layout needs 4) is
  refused;
- empty input (only whitespace) is refused.

Writing (:func:`dumps`) is strict JSON: a non-finite float inside a value is written as ``null``
(NaN) or the string ``"inf"`` / ``"-inf"``, so a document is always complete and parseable.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping
from typing import Any, Final

from nsguard_ref.errors import SceneError

__all__ = ["MAX_INT_DIGITS", "dumps", "jsonable", "loads", "read_json_file"]

MAX_INT_DIGITS: Final = 32
"""Most digits an integer literal may have."""

_BOM: Final = "\ufeff"


def _no_duplicates(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    d: dict[str, Any] = {}
    for key, value in pairs:
        if key in d:
            raise SceneError("$", key, "duplicate key in a JSON object")
        d[key] = value
    return d


def _parse_int(text: str) -> int:
    digits = len(text.lstrip("-"))
    if digits > MAX_INT_DIGITS:
        raise SceneError("$", f"{text[:20]}...", f"an integer of {digits} digits (at most {MAX_INT_DIGITS})")
    return int(text)


_DECODER: Final = json.JSONDecoder(object_pairs_hook=_no_duplicates, parse_int=_parse_int)


def loads(data: str | bytes | bytearray) -> Any:
    """Parse one JSON document strictly (see the module docstring).

    Raises
    ------
    SceneError
        Field ``$``; the message says what is wrong and where (line and column, or byte offset).
    """
    if isinstance(data, (bytes, bytearray)):
        try:
            text = bytes(data).decode("utf-8")
        except UnicodeDecodeError as exc:
            excerpt = bytes(data[max(0, exc.start - 10) : exc.end + 10])
            raise SceneError("$", excerpt, f"not valid UTF-8 at byte {exc.start}") from None
    else:
        text = data
    if text.startswith(_BOM):
        text = text[1:]
    if not text.strip():
        raise SceneError("$", text[:20], "empty document (no JSON value)")
    try:
        return _DECODER.decode(text)
    except json.JSONDecodeError as exc:
        around = exc.doc[max(0, exc.pos - 20) : exc.pos + 20]
        raise SceneError(
            "$", around, f"invalid JSON at line {exc.lineno} column {exc.colno}: {exc.msg}"
        ) from None
    except RecursionError:
        raise SceneError("$", text[:20], "JSON nested too deeply for the reader") from None


def read_json_file(path: str | os.PathLike[str]) -> Any:
    """Read and parse a JSON file; a problem with its content names the file in a note.

    Raises
    ------
    SceneError
        Unreadable content (see :func:`loads`); the exception carries a note ``in FILE``.
    OSError
        The file cannot be opened or read.
    """
    with open(path, "rb") as fh:
        data = fh.read()
    try:
        return loads(data)
    except SceneError as exc:
        exc.add_note(f"in {os.fspath(path)}")
        raise


def jsonable(value: Any) -> Any:
    """``value`` with every non-finite float replaced: NaN by ``None``, ±inf by ``"inf"`` / ``"-inf"``.

    Mappings and sequences are copied (tuples become lists); other values are returned as they are.
    """
    if isinstance(value, float):
        if math.isfinite(value):
            return value
        return None if math.isnan(value) else ("inf" if value > 0 else "-inf")
    if isinstance(value, Mapping):
        return {k: jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    return value


def dumps(obj: Any, *, indent: int | None = None) -> str:
    """Strict JSON text of ``obj`` (:func:`jsonable` first, so it never fails half way)."""
    return json.dumps(jsonable(obj), indent=indent, allow_nan=False, ensure_ascii=False)
