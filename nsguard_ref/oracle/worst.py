"""Worst cases as replayable scenes (:func:`write_worst_cases`)."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from nsguard_ref.errors import NsguardError
from nsguard_ref.oracle.report import Report
from nsguard_ref.trace import (
    TraceRecord,
    decode_raw,
    iter_files,
    iter_raw,
)


def replay_windows(report: Report) -> dict[int, tuple[str, int, str]]:
    """Where each worst case's replay starts, for the cases that have an episode and a window.

    Returns
    -------
    dict
        Line of the case -> ``(episode, replay_from, file name)``, the file name being
        ``<class>-<rank>-line<line>.json``.
    """
    out: dict[int, tuple[str, int, str]] = {}
    for cls in ("unsafe", "bound_mismatch", "conservative"):
        for rank, r in enumerate(report.summary.worst_cases(cls), start=1):
            if r.episode is None or r.replay_from is None:
                continue
            out[r.line] = (r.episode, r.replay_from, f"{cls}-{rank:02d}-line{r.line}.json")
    return out


def write_worst_cases(report: Report, out_dir: str | os.PathLike[str]) -> dict[int, str]:
    """Write each worst case as a scene file the reference replays: ``nsguard-ref guard FILE``.

    A case whose reference state was empty before it is written as one scene; otherwise as a JSON
    list: the stretch of its episode from the last record with an empty state up to the case
    (the last scene), so replaying the list in order reproduces the reference's state. The
    trace is read a second time, as a stream, for that.

    Returns
    -------
    dict
        Written file path by the case's line; also stored in :attr:`Report.worst_files`.
    """
    windows = replay_windows(report)
    if not windows:
        return {}
    if report.source == "<crosscheck>":
        raise NsguardError("write_worst_cases: a crosscheck report has no trace file to replay from")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    collected: dict[int, list[dict[str, Any]]] = {line: [] for line in windows}
    last_step: dict[int, int] = {}
    first = min(start for _, start, _ in windows.values())
    last = max(windows)
    for line, raw in iter_files(report.files) if report.files else iter_raw(report.source):
        if line < first:
            continue
        if line > last:
            break
        wanted = [case for case, (_, start, _) in windows.items() if start <= line <= case]
        if not wanted:
            continue
        item = decode_raw(line, raw)
        if not isinstance(item, TraceRecord):
            continue
        for case in wanted:
            ep, _, _ = windows[case]
            if item.episode != ep:
                continue
            if case in last_step and item.step <= last_step[case]:
                continue  # out of order: it was invalid in the check and did not advance the state
            last_step[case] = item.step
            collected[case].append(item.scene.to_dict())
    written: dict[int, str] = {}
    for case, (_, _, name) in windows.items():
        scenes = collected[case]
        if not scenes:
            continue
        path = out / name
        payload: Any = scenes[0] if len(scenes) == 1 else scenes
        path.write_text(json.dumps(payload, indent=2, allow_nan=False) + "\n", encoding="utf-8")
        written[case] = os.fspath(path)
    report.worst_files.update(written)
    return written
