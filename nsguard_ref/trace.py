"""Traces: a candidate guard's record of what it read and what it did (DESIGN.md §8).

A trace has one record per control step (``spec/trace.schema.json``)::

    {"scene": {... "episode": "e1", "step": 17},
     "output": {"u": -0.31, "s": 0.02},
     "bounds": {"coll": -0.31, "lat": 0.144}}

``scene`` is the scene the candidate read, with its episode id and step index; ``output`` the
command it executed; ``bounds``, optional, any subset of its own bound vector g (paper Eq. 4).

Two storage formats, chosen by the file name:

- JSON Lines (``.jsonl``, ``.ndjson``; ``.gz`` compressed too): one JSON object per line, floats
  written with ``repr`` so that they read back exactly;
- Parquet (``.parquet``, needs the optional ``pyarrow`` dependency, extra ``parquet``): the same
  layout as nested columns, for large traces.

Both are read as a stream: :func:`read_trace` yields ``(line, record_or_error)`` one record at a
time and never holds more than one line (JSON Lines) or one row batch (Parquet), so memory stays
flat in the trace length. A bad record is yielded as a :class:`TraceError` naming the line, the
field and the value; reading continues with the next one. For Parquet, ``line`` is the 1-based
row number.
"""

from __future__ import annotations

import functools
import gzip
import importlib
import json
import math
import numbers
import os
import re
import zlib
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import IO, Any, Final, Literal, cast

from nsguard_ref._resources import spec_path
from nsguard_ref.constraints import BOUND_NAMES
from nsguard_ref.errors import NsguardError, SceneError, short_repr
from nsguard_ref.jsonio import loads
from nsguard_ref.scene import Command, Scene
from nsguard_ref.scene.checks import MISSING
from nsguard_ref.scene_fields import arrow_type

__all__ = [
    "PARQUET_INSTALL_HINT",
    "TRACE_SCHEMA_ID",
    "RawRecord",
    "TraceError",
    "TraceFormat",
    "TraceRecord",
    "TraceStreamError",
    "TraceWriter",
    "arrow_schema",
    "decode_raw",
    "iter_files",
    "iter_parquet_batches",
    "iter_raw",
    "parse_record",
    "raw_episode",
    "read_trace",
    "record_to_dict",
    "trace_format",
    "trace_schema",
    "write_trace",
]

TRACE_SCHEMA_ID: Final = "urn:nsguard-ref:trace:v1"
"""The ``$id`` of ``spec/trace.schema.json``."""

TraceFormat = Literal["jsonl", "parquet"]

PARQUET_INSTALL_HINT: Final = (
    "Parquet traces need pyarrow: pip install 'nsguard-ref[parquet]' (or pip install pyarrow)"
)

RawRecord = bytes | dict[str, Any]
"""One undecoded record: a JSON Lines line (bytes) or a Parquet row (a dict)."""

_Bounds = Mapping[str, float]

_RECORD_KEYS: Final = ("scene", "output")
_OPTIONAL_KEYS: Final = ("bounds",)


class TraceError(SceneError):
    """A trace record that cannot be read: its ``line``, the dotted ``field``, the value, why.

    ``field`` is relative to the record: ``scene.ego.speed_mps``, ``output.u``, ``bounds.coll``,
    or ``$`` for the record as a whole (malformed JSON, not an object).
    """

    def __init__(self, line: int, field: str, value: object, reason: str) -> None:
        super().__init__(field, value, reason)
        self.line = line
        self.args = (f"line {line}: {field}: {reason} (got {short_repr(value)})",)

    def __str__(self) -> str:
        return str(self.args[0])


@dataclass(frozen=True, slots=True)
class TraceRecord:
    """One valid trace record.

    Attributes
    ----------
    line
        1-based line number (JSON Lines) or row number (Parquet).
    scene
        The scene the candidate read; ``scene.episode`` and ``scene.step`` are set.
    output
        The command the candidate executed.
    bounds
        The candidate's reported bounds (a subset of ``coll, speed, red, ped, lat``), or ``None``.
    """

    line: int
    scene: Scene
    output: Command
    bounds: Mapping[str, float] | None = None

    @property
    def episode(self) -> str:
        """``scene.episode``; :class:`TraceError` if the record was built without one."""
        if self.scene.episode is None:
            raise TraceError(self.line, "scene.episode", None, "required in a trace record (a string)")
        return self.scene.episode

    @property
    def step(self) -> int:
        """``scene.step``; :class:`TraceError` if the record was built without one."""
        if self.scene.step is None:
            raise TraceError(self.line, "scene.step", None, "required in a trace record (an integer >= 0)")
        return self.scene.step

    def to_dict(self) -> dict[str, Any]:
        """The record's JSON object."""
        return record_to_dict(self.scene, self.output, self.bounds)


# --------------------------------------------------------------------------------------------
# Records <-> JSON objects.


def _bound_value(value: object, field: str) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise SceneError(field, value, f"expected a number, not {type(value).__name__}")
    x = float(value)
    if not math.isfinite(x):
        raise SceneError(field, value, "must be a finite number (NaN and ±inf are not allowed)")
    return x


def _prefixed(exc: SceneError, prefix: str) -> str:
    return prefix if exc.field in ("", "$") else f"{prefix}.{exc.field}"


def parse_record(obj: object, line: int) -> TraceRecord:
    """Validate one decoded record (a JSON object) and return it.

    Parameters
    ----------
    obj
        The decoded JSON value of one line (or one Parquet row).
    line
        Its 1-based line (row) number, for the error message.

    Raises
    ------
    TraceError
        The first problem found: a missing or unknown key, an invalid scene (the scene's own
        :class:`~nsguard_ref.errors.SceneError` with its field prefixed by ``scene.``), a scene
        without ``episode`` or ``step``, an invalid output or bound.
    """
    if not isinstance(obj, Mapping):
        raise TraceError(line, "$", obj, f"expected a JSON object, not {type(obj).__name__}")
    for key in obj:
        if key not in _RECORD_KEYS + _OPTIONAL_KEYS:
            allowed = ", ".join(_RECORD_KEYS + _OPTIONAL_KEYS)
            raise TraceError(line, str(key), obj[key], f"unknown key; allowed keys: {allowed}")
    for key in _RECORD_KEYS:
        if key not in obj:
            raise TraceError(line, key, MISSING, "required field is missing")
    try:
        scene = Scene.from_dict(obj["scene"])
    except SceneError as exc:
        raise TraceError(line, _prefixed(exc, "scene"), exc.value, exc.reason) from None
    if scene.episode is None:
        raw = obj["scene"].get("episode", MISSING)
        raise TraceError(line, "scene.episode", raw, "required in a trace record (a string)")
    if scene.step is None:
        raw = obj["scene"].get("step", MISSING)
        raise TraceError(line, "scene.step", raw, "required in a trace record (an integer >= 0)")
    try:
        output = Command.from_dict(obj["output"])
    except SceneError as exc:
        raise TraceError(line, _prefixed(exc, "output"), exc.value, exc.reason) from None
    bounds: dict[str, float] | None = None
    raw_bounds = obj.get("bounds")
    if raw_bounds is not None:
        if not isinstance(raw_bounds, Mapping):
            raise TraceError(
                line, "bounds", raw_bounds, f"expected an object, not {type(raw_bounds).__name__}"
            )
        bounds = {}
        for key, value in raw_bounds.items():
            if key not in BOUND_NAMES:
                raise TraceError(
                    line, f"bounds.{key}", value, f"unknown bound; expected one of: {', '.join(BOUND_NAMES)}"
                )
            try:
                bounds[key] = _bound_value(value, key)
            except SceneError as exc:
                raise TraceError(line, f"bounds.{key}", exc.value, exc.reason) from None
    return TraceRecord(line, scene, output, bounds)


def record_to_dict(
    scene: Scene, output: Command, bounds: Mapping[str, float] | None = None
) -> dict[str, Any]:
    """The JSON object of one record (``bounds`` omitted when ``None``).

    Raises
    ------
    TraceError
        If the scene has no episode or step (line 0: not yet written).
    """
    if scene.episode is None or scene.step is None:
        missing = "scene.episode" if scene.episode is None else "scene.step"
        raise TraceError(0, missing, None, "a trace record's scene needs an episode id and a step index")
    d: dict[str, Any] = {"scene": scene.to_dict(), "output": output.to_dict()}
    if bounds is not None:
        unknown = sorted(set(bounds) - set(BOUND_NAMES))
        if unknown:
            raise TraceError(0, f"bounds.{unknown[0]}", bounds[unknown[0]], "unknown bound")
        d["bounds"] = {b: float(bounds[b]) for b in BOUND_NAMES if b in bounds}
    return d


# --------------------------------------------------------------------------------------------
# Formats.


def trace_format(path: str | os.PathLike[str]) -> TraceFormat:
    """The storage format implied by the file name.

    ``.parquet`` is Parquet; ``.jsonl``, ``.ndjson``, ``.json`` (each optionally ``.gz``) are
    JSON Lines.

    Raises
    ------
    TraceError
        For any other suffix (line 0, field ``$``).
    """
    name = os.fspath(path).lower()
    if name.endswith(".parquet"):
        return "parquet"
    base = name[:-3] if name.endswith(".gz") else name
    if base.endswith((".jsonl", ".ndjson", ".json")):
        return "jsonl"
    raise TraceError(
        0, "$", os.fspath(path), "unknown trace format; use a .jsonl (.jsonl.gz) or .parquet file name"
    )


def _pyarrow() -> tuple[Any, Any]:
    try:
        # Imported by name: pyarrow ships no type information, and it is an optional extra.
        pa = importlib.import_module("pyarrow")
        pq = importlib.import_module("pyarrow.parquet")
    except ImportError as exc:
        raise ImportError(PARQUET_INSTALL_HINT) from exc
    return pa, pq


def _open_text(path: str | os.PathLike[str], mode: Literal["rb", "wb"]) -> IO[bytes]:
    if os.fspath(path).lower().endswith(".gz"):
        return cast(IO[bytes], gzip.open(path, mode))
    return open(path, mode)


_EPISODE_RE: Final = re.compile(rb'"episode"\s*:\s*"((?:[^"\\]|\\.)*)"')


def decode_raw(line: int, raw: RawRecord) -> TraceRecord | TraceError:
    """Decode and validate one raw record; a bad one is returned (not raised) as a TraceError."""
    try:
        if isinstance(raw, bytes):
            if not raw.strip():
                return TraceError(line, "$", raw, "empty line (every line must hold one record)")
            try:
                obj = loads(raw)
            except SceneError as exc:  # the one JSON reader's verdict (nsguard_ref.jsonio)
                return TraceError(line, exc.field, exc.value, exc.reason)
        else:
            obj = _drop_nulls(raw)
        return parse_record(obj, line)
    except TraceError as exc:
        return exc


def raw_episode(raw: RawRecord) -> str | None:
    """The episode id of a raw record without decoding it fully (for routing to workers).

    For a JSON line this is a pattern search; it can only find the scene's ``episode`` key
    (no other key of the layout has that name and a string value cannot contain an unescaped
    quote). ``None`` when not found; the record is then decoded (and reported) wherever it lands.
    """
    if isinstance(raw, bytes):
        m = _EPISODE_RE.search(raw)
        if m is None:
            return None
        try:
            value = json.loads(b'"' + m.group(1) + b'"')
        except ValueError:
            return None
        return value if isinstance(value, str) else None
    scene = raw.get("scene")
    if isinstance(scene, Mapping):
        ep = scene.get("episode")
        return ep if isinstance(ep, str) else None
    return None


def iter_raw(path: str | os.PathLike[str], *, batch_rows: int = 4096) -> Iterator[tuple[int, RawRecord]]:
    """Yield ``(line, raw_record)`` lazily: bytes per JSON line, or a dict per Parquet row.

    Parameters
    ----------
    path
        A trace file (see :func:`trace_format`).
    batch_rows
        Parquet rows decoded at a time (bounds the memory for Parquet).
    """
    fmt = trace_format(path)
    if fmt == "jsonl":
        yield from _iter_lines(path)
        return
    _, pq = _pyarrow()
    number = 0
    # pre_buffer would keep every column chunk read so far: memory would grow with the file.
    with pq.ParquetFile(os.fspath(path), pre_buffer=False) as pf:
        for batch in pf.iter_batches(batch_size=batch_rows):
            for row in batch.to_pylist():
                number += 1
                yield number, row


def iter_files(paths: Iterable[str | os.PathLike[str]]) -> Iterator[tuple[int, RawRecord]]:
    """:func:`iter_raw` over several trace files in order, lines numbered through all of them.

    File ``k``'s line ``n`` is numbered ``n`` plus the last line number of the files before it
    (so trailing blank lines, which are no records, are not counted): the numbering of the files'
    records written one after the other into one trace.
    """
    offset = 0
    for path in paths:
        last = 0
        for line, raw in iter_raw(path):
            last = line
            yield offset + line, raw
        offset += last


def arrow_schema() -> Any:
    """The Arrow schema of a Parquet trace as :class:`TraceWriter` writes it (needs pyarrow)."""
    return _arrow_schema()


def iter_parquet_batches(
    path: str | os.PathLike[str], *, batch_rows: int = 4096
) -> Iterator[tuple[int, Any]]:
    """Yield ``(first_row, record_batch)`` of a Parquet trace, rows numbered from 1.

    The first item is ``(0, schema)``: the file's Arrow schema, before any row is read.
    """
    _, pq = _pyarrow()
    number = 1
    # pre_buffer would keep every column chunk read so far: memory would grow with the file.
    with pq.ParquetFile(os.fspath(path), pre_buffer=False) as pf:
        yield 0, pf.schema_arrow
        for batch in pf.iter_batches(batch_size=batch_rows):
            yield number, batch
            number += batch.num_rows


class TraceStreamError(NsguardError):
    """The trace's byte stream broke (a truncated, corrupted or CRC-failing compressed file).

    Attributes
    ----------
    path
        The trace file.
    offset
        Uncompressed bytes read successfully before the break.
    lines
        Lines read completely before it (every one was yielded).
    """

    def __init__(self, path: str, offset: int, lines: int, cause: BaseException) -> None:
        self.path = path
        self.offset = offset
        self.lines = lines
        super().__init__(
            f"{path}: the stream is damaged after byte {offset} (line {lines + 1}): "
            f"{type(cause).__name__}: {cause}"
        )


def _iter_lines(path: str | os.PathLike[str]) -> Iterator[tuple[int, bytes]]:
    """JSON Lines, one ``(number, line)`` at a time; blank lines at the end of the file are not
    records (a trailing newline or two), blank lines before a record are yielded (and invalid).

    A broken compressed stream raises :class:`TraceStreamError` after every complete line before
    the break has been yielded.
    """
    number = offset = 0
    blanks: list[tuple[int, bytes]] = []
    with _open_text(path, "rb") as fh:
        while True:
            try:
                line = fh.readline()
            except (EOFError, OSError, zlib.error) as exc:
                raise TraceStreamError(os.fspath(path), offset, number, exc) from None
            if not line:
                return
            if not line.endswith(b"\n"):
                # A last line without a newline is complete only if the stream ends cleanly there.
                try:
                    rest = fh.read(1)
                except (EOFError, OSError, zlib.error) as exc:
                    raise TraceStreamError(os.fspath(path), offset, number, exc) from None
                line += rest
            number += 1
            offset += len(line)
            body = line.rstrip(b"\r\n")
            if not body.strip():
                blanks.append((number, body))
                continue
            yield from blanks
            blanks.clear()
            yield number, body


def read_trace(path: str | os.PathLike[str]) -> Iterator[tuple[int, TraceRecord | TraceError]]:
    """Stream a trace: ``(line, record)`` per valid record, ``(line, TraceError)`` per bad one.

    Memory stays flat in the trace length: one line (or one Parquet row batch) is held at a time.

    Examples
    --------
    >>> for line, item in read_trace("examples/traces/reference.jsonl"):  # doctest: +SKIP
    ...     if isinstance(item, TraceError):
    ...         print(item)
    """
    for number, raw in iter_raw(path):
        yield number, decode_raw(number, raw)


def _drop_nulls(value: Any) -> Any:
    # Parquet stores absent optional fields as nulls; the JSON layout leaves them out.
    if isinstance(value, dict):
        return {k: _drop_nulls(v) for k, v in value.items() if v is not None}
    if isinstance(value, list):
        return [_drop_nulls(v) for v in value]
    return value


# --------------------------------------------------------------------------------------------
# Writing.


@functools.cache
def _arrow_schema() -> Any:
    pa, _ = _pyarrow()
    f64 = pa.float64()
    # the scene and the command as the table of scene fields lays them out
    scene, command = arrow_type(pa, "scene"), arrow_type(pa, "command")
    bounds = pa.struct([(b, f64) for b in BOUND_NAMES])
    return pa.schema([("scene", scene), ("output", command), ("bounds", bounds)])


class TraceWriter:
    """Write a trace record by record (JSON Lines or Parquet, by the file name).

    Use as a context manager::

        with TraceWriter("run.jsonl") as w:
            w.write(scene, command, {"coll": g_coll})

    Parameters
    ----------
    path
        Output file; the format follows :func:`trace_format`.
    row_group_rows
        Parquet only: rows buffered per row group (bounds the writer's memory).

    Raises
    ------
    ImportError
        For a ``.parquet`` path when pyarrow is not installed (the message says what to install).
    """

    def __init__(self, path: str | os.PathLike[str], *, row_group_rows: int = 8192) -> None:
        self.path = Path(path)
        self.format: TraceFormat = trace_format(path)
        self.count = 0
        self._rows: list[dict[str, Any]] = []
        self._row_group_rows = row_group_rows
        self._fh: IO[bytes] | None = None
        self._pq_writer: Any = None
        if self.format == "parquet":
            _, pq = _pyarrow()
            self._pq_writer = pq.ParquetWriter(os.fspath(path), _arrow_schema())
        else:
            self._fh = _open_text(path, "wb")

    def write(self, scene: Scene, output: Command, bounds: Mapping[str, float] | None = None) -> None:
        """Append one record (the scene must carry ``episode`` and ``step``)."""
        self.write_dict(record_to_dict(scene, output, bounds))

    def write_dict(self, record: Mapping[str, Any]) -> None:
        """Append one record given as its JSON object (written as is, not validated)."""
        self.count += 1
        if self._fh is not None:
            self._fh.write(json.dumps(record, allow_nan=False, separators=(",", ":")).encode("utf-8"))
            self._fh.write(b"\n")
            return
        row = dict(record)
        scene = dict(row["scene"])
        scene.pop("schema", None)  # a constant; the Parquet schema fixes the layout
        row["scene"] = scene
        self._rows.append(row)
        if len(self._rows) >= self._row_group_rows:
            self._flush()

    def _flush(self) -> None:
        if not self._rows:
            return
        pa, _ = _pyarrow()
        self._pq_writer.write_table(pa.Table.from_pylist(self._rows, schema=_arrow_schema()))
        self._rows = []

    def close(self) -> None:
        """Flush and close the file (idempotent)."""
        if self._fh is not None:
            self._fh.close()
            self._fh = None
        if self._pq_writer is not None:
            self._flush()
            self._pq_writer.close()
            self._pq_writer = None

    def __enter__(self) -> TraceWriter:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()


def write_trace(
    path: str | os.PathLike[str],
    records: Iterable[TraceRecord | tuple[Scene, Command] | tuple[Scene, Command, _Bounds | None]],
) -> int:
    """Write ``records`` to ``path``; return how many were written.

    Each item is a :class:`TraceRecord` or a ``(scene, output[, bounds])`` tuple.
    """
    with TraceWriter(path) as w:
        for rec in records:
            if isinstance(rec, TraceRecord):
                w.write(rec.scene, rec.output, rec.bounds)
            elif len(rec) == 2:
                w.write(rec[0], rec[1])
            else:
                w.write(rec[0], rec[1], rec[2])
        return w.count


@functools.cache
def _schema_text() -> str:
    return spec_path("trace.schema.json").read_text(encoding="utf-8")


def trace_schema() -> dict[str, Any]:
    """Return the JSON Schema of one trace record, ``spec/trace.schema.json`` (a fresh dict).

    It refers to the scene layout as ``scene.schema.json``; resolve that reference to
    :func:`nsguard_ref.scene.scene_schema`.
    """
    schema = json.loads(_schema_text())
    if not isinstance(schema, dict):
        raise ValueError("spec/trace.schema.json does not hold a JSON object")
    return schema
