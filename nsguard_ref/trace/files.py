"""Trace files: JSON Lines (``.jsonl``, ``.ndjson``, ``.gz``) and Parquet (``.parquet``, optional
``pyarrow``), read as a stream (:func:`read_trace`, :func:`iter_raw`, :func:`iter_parquet_batches`)
and written (:class:`TraceWriter`, :func:`write_trace`); the schema (:func:`trace_schema`).
"""

from __future__ import annotations

import functools
import gzip
import importlib
import json
import os
import re
import zlib
from collections.abc import Iterable, Iterator, Mapping
from pathlib import Path
from types import TracebackType
from typing import IO, Any, Final, Literal, cast

from nsguard_ref._resources import spec_path
from nsguard_ref.constraints import BOUND_NAMES
from nsguard_ref.errors import NsguardError, SceneError
from nsguard_ref.jsonio import loads
from nsguard_ref.scene import Command, Scene
from nsguard_ref.scene_fields import arrow_type
from nsguard_ref.trace.record import TraceError, TraceRecord, parse_record, record_to_dict

TRACE_SCHEMA_ID: Final = "urn:nsguard-ref:trace:v1"
"""The ``$id`` of ``spec/trace.schema.json``."""


TraceFormat = Literal["jsonl", "parquet"]


PARQUET_INSTALL_HINT: Final = (
    "Parquet traces need pyarrow: pip install 'nsguard-ref[parquet]' (or pip install pyarrow)"
)


RawRecord = bytes | dict[str, Any]
"""One undecoded record: a JSON Lines line (bytes) or a Parquet row (a dict)."""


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
    for first, batch in iter_parquet_batches(path, batch_rows=batch_rows):
        if first == 0:
            continue
        yield from enumerate(batch.to_pylist(), start=first)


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
    A file pyarrow cannot read (not Parquet, a damaged footer or column chunk) raises
    :class:`TraceStreamError` after every batch before the damage has been yielded.
    """
    pa, pq = _pyarrow()
    number = 1
    name = os.fspath(path)
    try:
        # pre_buffer would keep every column chunk read so far: memory would grow with the file.
        pf = pq.ParquetFile(name, pre_buffer=False)
    except pa.ArrowException as exc:
        raise TraceStreamError(name, None, 0, exc) from None
    with pf:
        yield 0, pf.schema_arrow
        batches = pf.iter_batches(batch_size=batch_rows)
        while True:
            try:
                batch = next(batches)
            except StopIteration:
                return
            except pa.ArrowException as exc:
                raise TraceStreamError(name, None, number - 1, exc) from None
            yield number, batch
            number += batch.num_rows


class TraceStreamError(NsguardError):
    """The trace's byte stream broke (a truncated, corrupted or CRC-failing compressed file).

    Attributes
    ----------
    path
        The trace file.
    offset
        Uncompressed bytes read successfully before the break; ``None`` for a Parquet file
        (read by row groups, not bytes).
    lines
        Lines (Parquet: rows) read completely before it (every one was yielded).
    """

    def __init__(self, path: str, offset: int | None, lines: int, cause: BaseException) -> None:
        self.path = path
        self.offset = offset
        self.lines = lines
        in_bytes = f"after byte {offset} (line {lines + 1})"
        where = f"at row {lines + 1}" if offset is None else in_bytes
        super().__init__(f"{path}: the stream is damaged {where}: {type(cause).__name__}: {cause}")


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
    records: Iterable[
        TraceRecord | tuple[Scene, Command] | tuple[Scene, Command, Mapping[str, float] | None]
    ],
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
