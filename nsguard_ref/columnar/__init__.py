"""Trace records as columns: JSON Lines and Parquet read straight into a :class:`SceneBatch`.

The reference reader (:func:`nsguard_ref.trace.decode_raw`) builds one validated
:class:`~nsguard_ref.scene.Scene` per record, which costs far more than the fast guard's step.
This module reads a chunk of records into arrays instead, for the fast engine of
:func:`nsguard_ref.oracle.check_trace`:

- JSON Lines are decoded with ``msgspec`` into typed structs (types checked in C), flattened into
  column lists and validated as arrays (the physical ranges of :data:`nsguard_ref.domain.RANGES`,
  the probability, sign and count limits of the scene layout);
- Parquet row batches written with the trace layout are read column by column (no rows as
  Python objects).

Strictness is the reference reader's, by construction: a record the column path cannot decide
exactly goes to the reference reader, alone, and gets its verdict and message. That is any line
``msgspec`` refuses (malformed JSON, a wrong type, an unknown key, a value outside ``float``), a
line with an escape sequence (``\\``), a line whose number of ``:`` differs from the number of
keys decoded (so a repeated key, which ``msgspec`` would silently collapse, is never taken), a
``schema`` other than the scene layout's, a record without ``episode`` or ``step``, and every
record any of whose values fails a range check; for Parquet, a file whose schema is not the
trace layout's (then every row), and a row with a null where the layout needs a value.
"""

from __future__ import annotations

from collections.abc import Sequence

import msgspec
import numpy as np

from nsguard_ref.columnar.columns import Columns, assemble, fallback_into, reference_record, valid_lanes
from nsguard_ref.columnar.parquet import decode_parquet_batch, is_trace_layout
from nsguard_ref.columnar.records import DECODER, RecordBuilder
from nsguard_ref.trace import RawRecord, TraceError, TraceRecord

__all__ = ["Columns", "decode_lines", "decode_parquet_batch", "decode_rows", "is_trace_layout"]


def decode_lines(pairs: Sequence[tuple[int, RawRecord]]) -> Columns:
    """Decode a chunk of ``(line, raw)`` records (JSON lines, or rows as dicts) into columns.

    Records the column path cannot decide exactly are decoded by the reference reader
    (:func:`nsguard_ref.trace.decode_raw`), so the result is the reference's, record by record.
    """
    builder = RecordBuilder()
    decode = DECODER.decode
    slow: list[tuple[int, RawRecord]] = []
    for line, raw in pairs:
        if type(raw) is not bytes or b"\\" in raw:
            slow.append((line, raw))
            continue
        try:
            rec = decode(raw)
        except (msgspec.DecodeError, msgspec.ValidationError):
            slow.append((line, raw))
            continue
        if not builder.add(line, raw, rec):
            slow.append((line, raw))
    arrays = builder.arrays()
    keep = valid_lanes(arrays)
    if not keep.all():
        bad = np.nonzero(~keep)[0].tolist()
        slow.extend((builder.lines[i], builder.raws[i]) for i in bad)
    records: list[TraceRecord] = []
    errors: list[tuple[int, TraceError]] = []
    fallback_into(slow, records, errors)
    return assemble(builder, arrays, keep, records, errors, len(slow), reference_record)


def decode_rows(pairs: Sequence[tuple[int, RawRecord]]) -> Columns:
    """Every record through the reference reader, as :class:`Columns` (the slow, exact path)."""
    records: list[TraceRecord] = []
    errors: list[tuple[int, TraceError]] = []
    fallback_into(pairs, records, errors)
    builder = RecordBuilder()
    arrays = builder.arrays()
    return assemble(builder, arrays, np.zeros(0, dtype=bool), records, errors, len(pairs), reference_record)
