"""Archives: many trace files checked as one trace, on a Dask cluster (``nsguard-ref check``).

An archive is a list of trace files (given one by one, as a directory, or as a glob), taken in
order; its records are numbered through the files (:func:`nsguard_ref.trace.iter_files`), so the
report is the one :func:`nsguard_ref.oracle.check_trace` gives for the files' records written
one after the other into a single trace: the same classes, per-rule counts, worst cases and
exit code.

Work is split by file and by episode, and an episode never spans two tasks:

1. one *scan* task per file reads its episode ids (a pattern search per line, as the process
   pool of ``check --jobs`` does) and its number of lines;
2. each file's episodes that appear in no other file are spread over ``splits`` *check* tasks
   of that file (by a stable hash of the id; a record whose id cannot be read goes to the first);
   an episode found in several files gets one task over those files, in order;
3. every task checks its records with the oracle's own checker (reference or fast engine) and
   returns a mergeable :class:`~nsguard_ref.oracle.Summary`; the summaries are merged in the
   client.

The scheduler is a ``dask.distributed`` :class:`LocalCluster` on this machine (``"local"``,
one single-threaded worker process per job), or the address of a running scheduler
(``tcp://host:8786``). Paths must be readable by the workers (a shared file system); see
``docs/archives.md``.
"""

from __future__ import annotations

import glob
import importlib
import os
import time
import zlib
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO

from nsguard_ref.errors import NsguardError, UsageError
from nsguard_ref.oracle import (
    DEFAULT_TOL,
    CheckConfig,
    Progress,
    Report,
    Summary,
    check_config,
    episode_of,
    make_checker,
)
from nsguard_ref.params import Params
from nsguard_ref.trace import TraceError, TraceStreamError, iter_raw, trace_format

__all__ = ["DASK_INSTALL_HINT", "archive_files", "check_archive"]

DASK_INSTALL_HINT = "archives on Dask need dask.distributed: pip install 'nsguard-ref[dask]'"


def archive_files(items: Iterable[str | os.PathLike[str]]) -> list[str]:
    """The trace files named by ``items``, in order: a file as it is, a directory's trace files
    (recursively, sorted by path), a glob's matches (sorted).

    Raises
    ------
    NsguardError
        For an item that names no trace file.
    """
    out: list[str] = []
    for item in items:
        text = os.fspath(item)
        path = Path(text)
        if path.is_dir():
            found = sorted(os.fspath(p) for p in path.rglob("*") if p.is_file() and _is_trace(p))
        elif path.is_file():
            found = [text]
        else:
            found = sorted(p for p in glob.glob(text, recursive=True) if Path(p).is_file() and _is_trace(p))
        if not found:
            raise NsguardError(f"trace: {text} names no trace file (.jsonl, .jsonl.gz, .parquet)")
        out.extend(found)
    return out


def _is_trace(path: str | os.PathLike[str]) -> bool:
    try:
        trace_format(path)
    except TraceError:
        return False
    return True


def _bucket(episode: str | None, splits: int) -> int:
    return 0 if episode is None else zlib.crc32(episode.encode("utf-8", "surrogatepass")) % splits


# ---------------------------------------------------------------------------------- tasks


@dataclass(frozen=True)
class _Scan:
    lines: int
    episodes: frozenset[str]
    error: str | None


def _scan(path: str) -> _Scan:
    last = 0
    episodes: set[str] = set()
    try:
        for line, raw in iter_raw(path):
            last = line
            ep = episode_of(raw)
            if ep is not None:
                episodes.add(ep)
    except TraceStreamError as exc:
        return _Scan(exc.lines, frozenset(episodes), str(exc))
    return _Scan(last, frozenset(episodes), None)


@dataclass(frozen=True)
class _Part:
    """One check task: files (with their line offsets) and which episodes it takes from them."""

    files: tuple[tuple[str, int], ...]
    episodes: frozenset[str] | None  # None: this file's own episodes in bucket ``bucket``
    own: frozenset[str]
    bucket: int
    splits: int

    def takes(self, episode: str | None) -> bool:
        if self.episodes is not None:
            return episode in self.episodes
        if episode is None:
            return self.bucket == 0
        return episode in self.own and _bucket(episode, self.splits) == self.bucket


def _check_part(
    config: CheckConfig, part: _Part
) -> tuple[Summary, dict[str, int], tuple[str, int | None, int] | None]:
    checker = make_checker(config)
    summary = Summary(top=config.top)
    broken = None
    for path, offset in part.files:
        try:
            for line, raw in iter_raw(path):
                if part.takes(episode_of(raw)):
                    for r in checker.feed(offset + line, raw):
                        summary.add(r)
        except TraceStreamError as exc:
            broken = (str(exc), exc.offset, offset + exc.lines)
            break
    for r in checker.flush():
        summary.add(r)
    summary.episodes = checker.episodes
    return summary, dict(checker.stats), broken


# ---------------------------------------------------------------------------------- the client


def _client(scheduler: str, workers: int, processes: bool) -> tuple[Any, Any]:
    try:
        distributed = importlib.import_module("dask.distributed")
    except ImportError as exc:
        raise NsguardError(DASK_INSTALL_HINT) from exc
    if scheduler == "local":
        cluster = distributed.LocalCluster(
            n_workers=workers, threads_per_worker=1, processes=processes, dashboard_address=None
        )
        return distributed.Client(cluster), cluster
    try:
        return distributed.Client(scheduler), None
    except ValueError as exc:  # dask cannot read the address
        raise UsageError(
            f"scheduler: {exc}; expected 'local' or a scheduler's address such as tcp://host:8786"
        ) from None


def check_archive(
    items: Sequence[str | os.PathLike[str]],
    *,
    scheduler: str = "local",
    workers: int = 2,
    processes: bool = True,
    splits: int | None = None,
    profile: str = "paper",
    params: Params | None = None,
    override: str | Path | Mapping[str, Any] | None = None,
    tol: float = DEFAULT_TOL,
    engine: str = "reference",
    top: int = 5,
    progress: TextIO | None = None,
    fast_batch: int = 8192,
    audit_every: int = 256,
) -> Report:
    """Check an archive of trace files as one trace, on a Dask cluster (see the module docstring).

    Parameters
    ----------
    items
        Trace files, directories and globs (:func:`archive_files`).
    scheduler
        ``"local"``: a :class:`dask.distributed.LocalCluster` of ``workers`` single-threaded
        workers (``processes=False`` runs them as threads of this process); else the address of
        a running scheduler.
    splits
        Check tasks per file (default: ``workers``).
    profile, params, override, tol, engine, top, fast_batch, audit_every
        As :func:`nsguard_ref.oracle.check_trace`.
    progress
        Stream for the progress bar (drawn only if it is a terminal; one step per task).

    Returns
    -------
    Report
        The report of the files' records as one trace; :attr:`Report.files` lists the files.
    """
    if not isinstance(workers, int) or workers < 1:
        raise NsguardError(f"workers: must be an integer >= 1 (got {workers!r})")
    files = archive_files(items)
    per_file = splits if splits is not None else workers
    t0 = time.perf_counter()
    config, certificate = check_config(
        profile=profile,
        params=params,
        override=override,
        tol=tol,
        engine=engine,
        top=top,
        fast_batch=fast_batch,
        audit_every=audit_every,
    )
    client, cluster = _client(scheduler, workers, processes)
    try:
        scans: list[_Scan] = client.gather(client.map(_scan, files, pure=False))
        parts = _plan(files, scans, per_file)
        bar = Progress(len(parts), "tasks", progress)
        futures = [client.submit(_check_part, config, part, pure=False) for part in parts]
        summary = Summary(top=top)
        stats: dict[str, int] = {}
        broken: list[tuple[str, int | None, int]] = []
        distributed = importlib.import_module("dask.distributed")
        for done, future in enumerate(distributed.as_completed(futures), start=1):
            part_summary, part_stats, part_broken = future.result()
            summary.merge(part_summary)
            for k, v in part_stats.items():
                stats[k] = stats.get(k, 0) + v
            if part_broken is not None:
                broken.append(part_broken)
            bar.update(done, summary.records)
        bar.close()
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    summary.finish()
    stream_error = None
    if broken:
        message, offset, lines = min(broken, key=lambda b: b[2])
        stream_error = TraceStreamError(message.split(":", 1)[0], offset, lines, RuntimeError(message))
    return Report(
        summary=summary,
        source=files[0] if len(files) == 1 else f"{files[0]} … ({len(files)} files)",
        profile=config.params.profile,
        tol=config.tol,
        engine=config.engine,
        jobs=workers,
        seconds=time.perf_counter() - t0,
        engine_stats=stats,
        certificate=None if certificate is None else certificate.detail,
        stream_error=stream_error,
        files=tuple(files),
    )


def _plan(files: Sequence[str], scans: Sequence[_Scan], splits: int) -> list[_Part]:
    """Check tasks: per file, its own episodes in ``splits`` buckets; per shared episode, one
    task over the files it appears in."""
    offsets: list[int] = []
    total = 0
    for sc in scans:
        offsets.append(total)
        total += sc.lines
    seen: dict[str, list[int]] = {}
    for k, sc in enumerate(scans):
        for ep in sc.episodes:
            seen.setdefault(ep, []).append(k)
    parts: list[_Part] = []
    for k, path in enumerate(files):
        own = frozenset(ep for ep in scans[k].episodes if len(seen[ep]) == 1)
        for b in range(splits):
            parts.append(_Part(((path, offsets[k]),), None, own, b, splits))
    shared: dict[tuple[int, ...], set[str]] = {}
    for ep, ks in seen.items():
        if len(ks) > 1:
            shared.setdefault(tuple(ks), set()).add(ep)
    for group, eps in sorted(shared.items()):
        parts.append(_Part(tuple((files[k], offsets[k]) for k in group), frozenset(eps), frozenset(), 0, 1))
    return parts
