"""Spreading a check over processes: whole episodes to one worker each, the mergeable
:class:`~nsguard_ref.oracle.report.Summary` makes the result independent of the split.
"""

from __future__ import annotations

import importlib
import multiprocessing as mp
import os
import queue as queue_mod
import traceback
from collections.abc import Sequence
from typing import Any, Final

from nsguard_ref.errors import NsguardError
from nsguard_ref.oracle.checker import CheckConfig, StreamBroken, episode_of, make_checker, parquet_by_columns
from nsguard_ref.oracle.engines import FastReplayer
from nsguard_ref.oracle.progress import Progress, progress_step
from nsguard_ref.oracle.report import Summary
from nsguard_ref.trace import (
    RawRecord,
    TraceStreamError,
    iter_parquet_batches,
    iter_raw,
)

WORKER_ROW_GROUP_MAX: Final = 65_536
"""Largest Parquet row group a worker reads whole (larger ones are sent as column batches)."""


def _parquet_message(checker: FastReplayer, msg: tuple[Any, ...], files: dict[str, Any]) -> list[Any]:
    columnar = importlib.import_module("nsguard_ref.columnar")
    if msg[0] == "columns":
        _, lines, batch = msg
        return checker.feed_columns(columnar.decode_parquet_batch(batch, lines))
    _, path, group, first, idx = msg
    pf = files.get(path)
    if pf is None:
        pq = importlib.import_module("pyarrow.parquet")
        pf = files[path] = pq.ParquetFile(path, pre_buffer=False)
    pa = importlib.import_module("pyarrow")
    table = pf.read_row_group(group).take(pa.array(idx, type=pa.int64())).combine_chunks()
    out: list[Any] = []
    done = 0
    for batch in table.to_batches():
        lines = [first + i for i in idx[done : done + batch.num_rows]]
        out.extend(checker.feed_columns(columnar.decode_parquet_batch(batch, lines)))
        done += batch.num_rows
    return out


def _worker(config: CheckConfig, inbox: Any, outbox: Any) -> None:
    files: dict[str, Any] = {}
    try:
        checker = make_checker(config)
        summary = Summary(top=config.top)
        while True:
            batch = inbox.get()
            if batch is None:
                break
            if isinstance(batch, tuple):  # Parquet rows: ("columns", rows, batch) or ("row_group", ...)
                if not isinstance(checker, FastReplayer):
                    raise NsguardError("check worker: column batches need the fast engine")
                for r in checker.flush():
                    summary.add(r)
                for r in _parquet_message(checker, batch, files):
                    summary.add(r)
                continue
            for line, raw in batch:
                for r in checker.feed(line, raw):
                    summary.add(r)
        for r in checker.flush():
            summary.add(r)
        summary.episodes = checker.episodes
        outbox.put(("ok", summary, dict(checker.stats)))
    except BaseException:
        outbox.put(("error", traceback.format_exc(), {}))


def check_parallel(
    path: str | os.PathLike[str], config: CheckConfig, jobs: int, progress: Progress, batch_size: int = 256
) -> tuple[Summary, dict[str, int]]:
    """Check a trace with ``jobs`` worker processes, each owning whole episodes.

    Parameters
    ----------
    path
        The trace file (JSON lines, gzip or Parquet).
    config
        What to check against (profile, tolerance, engine).
    jobs
        Number of worker processes.
    progress
        The progress bar to update as records are routed.
    batch_size
        Records sent to a worker per message.

    Returns
    -------
    tuple of (Summary, dict)
        The merged summary of every worker's verdicts, and the summed engine counters.

    Raises
    ------
    StreamBroken
        If the trace's stream broke; it carries the summary of every record before the break.
    """
    ctx = mp.get_context("fork") if "fork" in mp.get_all_start_methods() else mp.get_context("spawn")
    inboxes = [ctx.Queue(maxsize=8) for _ in range(jobs)]
    outbox = ctx.Queue()
    workers = [ctx.Process(target=_worker, args=(config, q, outbox), daemon=True) for q in inboxes]
    for w in workers:
        w.start()
    owner: dict[str | None, int] = {}
    buffers: list[list[tuple[int, RawRecord]]] = [[] for _ in range(jobs)]
    done = records = 0
    broken: TraceStreamError | None = None
    try:
        try:
            if config.engine == "fast" and parquet_by_columns(path):
                records = _route_parquet(path, jobs, inboxes, workers, owner, progress)
            pairs = iter_raw(path) if not records else iter(())
            for line, raw in pairs:
                k = _worker_of(owner, episode_of(raw), jobs)
                buf = buffers[k]
                buf.append((line, raw))
                if len(buf) >= batch_size:
                    _put(inboxes[k], buf, workers)
                    buffers[k] = []
                done += progress_step(raw)
                records += 1
                progress.update(done, records)
        except TraceStreamError as exc:
            broken = exc  # the workers still check every record read before the break
        for k in range(jobs):
            if buffers[k]:
                _put(inboxes[k], buffers[k], workers)
            _put(inboxes[k], None, workers)
        summary = Summary(top=config.top)
        stats: dict[str, int] = {}
        for _ in range(jobs):
            status, payload, worker_stats = _get(outbox, workers)
            if status != "ok":
                raise NsguardError(f"check worker failed:\n{payload}")
            summary.merge(payload)
            for k, v in worker_stats.items():
                stats[k] = stats.get(k, 0) + v
    finally:
        for w in workers:
            w.join(timeout=5)
            if w.is_alive():
                w.terminate()
    summary.finish()
    if broken is not None:
        raise StreamBroken(summary, stats, broken)
    return summary, stats


def _worker_of(owner: dict[str | None, int], episode: str | None, jobs: int) -> int:
    """The worker of ``episode``: whole episodes, round robin on first sight (``owner`` remembers)."""
    k = owner.get(episode)
    if k is None:
        k = owner[episode] = len(owner) % jobs
    return k


def _rows_by_worker(
    owner: dict[str | None, int], episodes: Sequence[str | None], jobs: int
) -> list[list[int]]:
    """The indices of ``episodes`` (one a row) that go to each of the ``jobs`` workers."""
    per: list[list[int]] = [[] for _ in range(jobs)]
    for i, ep in enumerate(episodes):
        per[_worker_of(owner, ep, jobs)].append(i)
    return per


def _route_parquet(
    path: str | os.PathLike[str],
    jobs: int,
    inboxes: Sequence[Any],
    workers: Sequence[Any],
    owner: dict[str | None, int],
    progress: Progress,
) -> int:
    """Send each Parquet row group's rows to their episodes' workers: the row group's number and
    the rows' indices (the worker reads them itself; this process reads only the episode ids),
    or, for row groups too large to read whole in a worker, the rows as column batches."""
    pq = importlib.import_module("pyarrow.parquet")
    with pq.ParquetFile(os.fspath(path), pre_buffer=False) as pf:
        meta = pf.metadata
        if all(meta.row_group(g).num_rows <= WORKER_ROW_GROUP_MAX for g in range(meta.num_row_groups)):
            first, rows = 1, 0
            for g in range(meta.num_row_groups):
                ids = pf.read_row_group(g, columns=["scene.episode"]).column("scene")
                episodes = ids.combine_chunks().field("episode").to_pylist()
                for k, idx in enumerate(_rows_by_worker(owner, episodes, jobs)):
                    if idx:
                        _put(inboxes[k], ("row_group", os.fspath(path), g, first, idx), workers)
                first += len(episodes)
                rows += len(episodes)
                progress.update(rows, rows)
            return rows
    pa = importlib.import_module("pyarrow")
    batches = iter_parquet_batches(path)
    next(batches)
    rows = 0
    for first, batch in batches:
        episodes = batch.column("scene").field("episode").to_pylist()
        for k, idx in enumerate(_rows_by_worker(owner, episodes, jobs)):
            if idx:
                sub = batch.take(pa.array(idx, type=pa.int64()))
                _put(inboxes[k], ("columns", [first + i for i in idx], sub), workers)
        rows += batch.num_rows
        progress.update(first + batch.num_rows - 1, rows)
    return rows


def _put(q: Any, item: Any, workers: Sequence[Any]) -> None:
    while True:
        try:
            q.put(item, timeout=1.0)
            return
        except queue_mod.Full:
            if not all(w.is_alive() for w in workers):
                raise NsguardError("a check worker exited unexpectedly") from None


def _get(q: Any, workers: Sequence[Any]) -> Any:
    while True:
        try:
            return q.get(timeout=1.0)
        except queue_mod.Empty:
            if not any(w.is_alive() for w in workers):
                try:
                    return q.get(timeout=1.0)
                except queue_mod.Empty:
                    raise NsguardError("check workers exited without a result") from None
