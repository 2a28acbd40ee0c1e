"""What each process of a check is handed (:class:`CheckConfig`) and the record checker it
builds for its engine (:func:`make_checker`); how work is split (:func:`episode_of`).
"""

from __future__ import annotations

import importlib
import os
from dataclasses import dataclass

from nsguard_ref.constraints import TABLE
from nsguard_ref.errors import NsguardError
from nsguard_ref.guard import Guard
from nsguard_ref.oracle.classify import Classifier, RecordResult
from nsguard_ref.oracle.engines import ENGINES, FastReplayer, ReferenceEngine
from nsguard_ref.oracle.replay import Replayer
from nsguard_ref.oracle.report import Summary
from nsguard_ref.params import Params
from nsguard_ref.trace import (
    RawRecord,
    TraceRecord,
    TraceStreamError,
    decode_raw,
    raw_episode,
    trace_format,
)


@dataclass(frozen=True)
class CheckConfig:
    """How to check a trace: the profile, the tolerance, how many worst cases to keep, the engine
    (``reference`` or ``fast``) and the fast engine's batch and audit period (what each process of
    :func:`check_trace`, and each task of :mod:`nsguard_ref.archive`, is handed)."""

    params: Params
    tol: float
    top: int
    engine: str
    fast_batch: int = 8192
    audit_every: int = 256


class _ReferenceChecker:
    """Every record through the reference guard, one at a time."""

    def __init__(self, config: CheckConfig) -> None:
        self.replayer = Replayer(ReferenceEngine(Guard(params=config.params)), Classifier(TABLE, config.tol))
        self.stats = {"reference": 0}

    @property
    def episodes(self) -> int:
        """Number of distinct episodes seen so far."""
        return self.replayer.episodes

    def feed(self, line: int, raw: RawRecord) -> list[RecordResult]:
        """Decode and check one raw record (``line``, ``raw`` as in
        :meth:`~nsguard_ref.oracle.engines.FastReplayer.feed`) against the reference guard: its
        verdict, always exactly one (the reference engine does not buffer)."""
        self.stats["reference"] += 1
        return [self.replayer.feed(line, decode_raw(line, raw))]

    def flush(self) -> list[RecordResult]:
        """Verdicts still buffered: none, since :meth:`feed` decides every record at once."""
        return []


def make_checker(config: CheckConfig) -> _ReferenceChecker | FastReplayer:
    """A record checker for ``config``'s engine: ``feed(line, raw)`` records in order, then ``flush()``."""
    if config.engine == "reference":
        return _ReferenceChecker(config)
    if config.engine == "fast":
        return FastReplayer(
            config.params,
            Classifier(TABLE, config.tol),
            batch=config.fast_batch,
            audit_every=config.audit_every,
        )
    raise NsguardError(f"engine: unknown engine {config.engine!r}; expected one of {', '.join(ENGINES)}")


class StreamBroken(Exception):
    """Carries the partial result of a check whose trace stream broke.

    Not a project error: a signal from the check loop (serial or parallel) to
    :func:`~nsguard_ref.oracle.check.check_trace`, which always catches it and reports the break
    with the records before it."""

    def __init__(self, summary: Summary, stats: dict[str, int], error: TraceStreamError) -> None:
        super().__init__(str(error))
        self.summary, self.stats, self.error = summary, stats, error


def episode_of(raw: RawRecord) -> str | None:
    """The episode id of a raw trace record (``None`` when it has none): how work is split."""
    ep = raw_episode(raw)
    if ep is None and isinstance(raw, bytes):
        item = decode_raw(0, raw)  # rare: an unusual spelling of the key; decode it properly
        if isinstance(item, TraceRecord):
            ep = item.episode
    return ep


def parquet_by_columns(path: str | os.PathLike[str]) -> bool:
    """A Parquet trace in the layout :class:`~nsguard_ref.trace.TraceWriter` writes (read by
    columns on the fast engine; any other Parquet file is read row by row)."""
    if trace_format(path) != "parquet":
        return False
    columnar = importlib.import_module("nsguard_ref.columnar")
    pa = importlib.import_module("pyarrow")
    pq = importlib.import_module("pyarrow.parquet")
    try:
        schema = pq.read_schema(os.fspath(path))
    except pa.ArrowException:
        return False  # not readable as Parquet: the row reader reports it as a broken stream
    return bool(columnar.is_trace_layout(schema))
