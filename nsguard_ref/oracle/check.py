"""Checking a trace file: :func:`check_trace` (the serial path here; many processes in
:mod:`nsguard_ref.oracle.parallel`).
"""

from __future__ import annotations

import importlib
import os
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any, TextIO

from nsguard_ref.constraints import TABLE
from nsguard_ref.errors import NsguardError
from nsguard_ref.oracle.certify import FastCertificate, certify_fast
from nsguard_ref.oracle.checker import CheckConfig, StreamBroken, make_checker, parquet_by_columns
from nsguard_ref.oracle.classify import DEFAULT_TOL, Classifier
from nsguard_ref.oracle.engines import ENGINES, FastReplayer
from nsguard_ref.oracle.parallel import check_parallel
from nsguard_ref.oracle.progress import Progress, progress_step, progress_total
from nsguard_ref.oracle.report import Report, Summary
from nsguard_ref.params import Params
from nsguard_ref.trace import (
    TraceStreamError,
    iter_parquet_batches,
    iter_raw,
)


def _check_serial(
    path: str | os.PathLike[str], config: CheckConfig, progress: Progress
) -> tuple[Summary, dict[str, int]]:
    checker = make_checker(config)
    summary = Summary(top=config.top)
    done = 0
    broken: TraceStreamError | None = None
    if isinstance(checker, FastReplayer) and parquet_by_columns(path):
        columnar = importlib.import_module("nsguard_ref.columnar")
        batches = iter_parquet_batches(path)
        next(batches)  # the schema
        for first, batch in batches:
            for r in checker.flush():
                summary.add(r)
            lines = range(first, first + batch.num_rows)
            for r in checker.feed_columns(columnar.decode_parquet_batch(batch, lines)):
                summary.add(r)
            done = first + batch.num_rows - 1
            progress.update(done, done)
        for r in checker.flush():
            summary.add(r)
        summary.episodes = checker.episodes
        return summary, dict(checker.stats)
    try:
        for line, raw in iter_raw(path):
            for r in checker.feed(line, raw):
                summary.add(r)
            done += progress_step(raw)
            progress.update(done, line)
    except TraceStreamError as exc:
        broken = exc  # keep every verdict reached; the report says where the stream broke
    for r in checker.flush():
        summary.add(r)
    summary.episodes = checker.episodes
    if broken is not None:
        raise StreamBroken(summary, dict(checker.stats), broken)
    return summary, dict(checker.stats)


def check_config(
    *,
    profile: str,
    params: Params | None,
    override: str | Path | Mapping[str, Any] | None,
    tol: float,
    engine: str,
    top: int,
    fast_batch: int,
    audit_every: int,
) -> tuple[CheckConfig, FastCertificate | None]:
    """A check's configuration, its arguments validated and its parameters resolved, and for the
    fast engine the certificate it passed (what :func:`check_trace` and
    :func:`nsguard_ref.archive.check_archive` both start from; their arguments of the same names).

    Raises
    ------
    NsguardError
        On an unknown engine, a bad tolerance or parameters, or a fast engine that is not certified.
    """
    from nsguard_ref.params import load_params

    if engine not in ENGINES:
        raise NsguardError(f"engine: unknown engine {engine!r}; expected one of {', '.join(ENGINES)}")
    Classifier(TABLE, tol)  # validates tol
    resolved = params if params is not None else load_params(profile, override)
    certificate = None
    if engine == "fast":
        certificate = certify_fast(resolved)
        if not certificate.ok:
            raise NsguardError(f"engine fast: not certified, use --engine reference\n{certificate}")
    return CheckConfig(resolved, float(tol), top, engine, fast_batch, audit_every), certificate


def check_trace(
    path: str | os.PathLike[str],
    *,
    profile: str = "paper",
    params: Params | None = None,
    override: str | Path | Mapping[str, Any] | None = None,
    tol: float = DEFAULT_TOL,
    jobs: int = 1,
    engine: str = "reference",
    top: int = 5,
    progress: TextIO | None = None,
    fast_batch: int = 8192,
    audit_every: int = 256,
) -> Report:
    """Check a trace file against the reference; see :mod:`nsguard_ref.oracle` for the classes.

    Parameters
    ----------
    path
        A JSON Lines or Parquet trace (``spec/trace.schema.json``).
    profile, params, override
        The reference's parameters: a profile name, or resolved :class:`Params`, plus an optional
        TOML override (as :func:`nsguard_ref.params.load_params`).
    tol
        Agreement tolerance.
    jobs
        Worker processes; episodes are spread over them whole, so the result is the same for
        every ``jobs``.
    engine
        ``"reference"``: the reference guard for every record. ``"fast"``: the fast guard
        (:class:`FastReplayer`), after :func:`certify_fast` has passed for these parameters;
        fragile verdicts and stretches where the fast guard's projection failed are re-decided
        by the reference, so the classes are those of the reference path.
    top
        Worst cases kept per class.
    progress
        Stream for the progress bar (drawn only if it is a terminal); ``None`` = stderr.
    fast_batch, audit_every
        Fast engine only: records per batch, and records between two audits against the
        reference.

    Returns
    -------
    Report
        Counts, worst cases, timing. :attr:`Report.exit_code` is 1 on any unsafe or invalid record.

    Raises
    ------
    NsguardError
        On a bad argument or an unreadable file format (not on bad records: those are counted).
    OSError
        If the file cannot be read.
    """
    if not isinstance(jobs, int) or jobs < 1:
        raise NsguardError(f"jobs: must be an integer >= 1 (got {jobs!r})")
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
    total, unit = progress_total(path)
    bar = Progress(total, unit, progress)
    broken: TraceStreamError | None = None
    try:
        if jobs == 1:
            summary, stats = _check_serial(path, config, bar)
        else:
            summary, stats = check_parallel(path, config, jobs, bar)
    except StreamBroken as exc:
        summary, stats, broken = exc.summary, exc.stats, exc.error
    finally:
        bar.close()
    summary.finish()
    return Report(
        summary=summary,
        source=os.fspath(path),
        profile=config.params.profile,
        tol=config.tol,
        engine=config.engine,
        jobs=jobs,
        seconds=time.perf_counter() - t0,
        engine_stats=stats,
        certificate=None if certificate is None else certificate.detail,
        stream_error=broken,
    )
