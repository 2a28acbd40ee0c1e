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

from nsguard_ref.trace.files import (
    PARQUET_INSTALL_HINT,
    TRACE_SCHEMA_ID,
    RawRecord,
    TraceFormat,
    TraceStreamError,
    TraceWriter,
    arrow_schema,
    decode_raw,
    iter_files,
    iter_parquet_batches,
    iter_raw,
    raw_episode,
    read_trace,
    trace_format,
    trace_schema,
    write_trace,
)
from nsguard_ref.trace.record import (
    TraceError,
    TraceRecord,
    parse_record,
    record_to_dict,
)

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
