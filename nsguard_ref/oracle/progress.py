"""A one-line progress bar on a terminal, and how far through a trace file a check is."""

from __future__ import annotations

import importlib
import os
import sys
import time
from typing import TextIO

from nsguard_ref.trace import (
    RawRecord,
)


class Progress:
    """A one-line progress bar on ``stream`` (drawn only when it is a terminal)."""

    def __init__(self, total: int | None, unit: str, stream: TextIO | None = None) -> None:
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = bool(getattr(self.stream, "isatty", lambda: False)())
        self.total = total
        self.unit = unit
        self.t0 = time.perf_counter()
        self._last = 0.0

    def update(self, done: int, records: int, *, force: bool = False) -> None:
        """Redraw the bar (at most every 0.2 s unless ``force``).

        Parameters
        ----------
        done
            Progress in the unit of ``total`` (bytes, rows or records).
        records
            Records checked so far (for the rate).
        force
            Redraw even if the last redraw was under 0.2 s ago.
        """
        if not self.enabled:
            return
        now = time.perf_counter()
        if not force and now - self._last < 0.2:
            return
        self._last = now
        rate = records / max(now - self.t0, 1e-9)
        if self.total:
            frac = min(1.0, done / self.total)
            bar = "#" * int(30 * frac)
            eta = (now - self.t0) * (1 - frac) / frac if frac > 0 else 0.0
            text = (
                f"\rcheck [{bar:<30}] {100 * frac:5.1f}%  {records:,} records  {rate:,.0f}/s  "
                f"ETA {eta:5.0f} s"
            )
        else:
            text = f"\rcheck {records:,} records  {rate:,.0f}/s"
        self.stream.write(text)
        self.stream.flush()

    def close(self) -> None:
        """End the bar's line (when it is drawn at all)."""
        if self.enabled:
            self.stream.write("\n")
            self.stream.flush()


def progress_total(path: str | os.PathLike[str]) -> tuple[int | None, str]:
    """How far a check of ``path`` has to go, and in which unit.

    Returns
    -------
    tuple of (int or None, str)
        The file's size in ``"bytes"``, a Parquet file's ``"rows"``, or ``None`` when unknown in
        advance (a gzip file's ``"records"``, or Parquet metadata that cannot be read).
    """
    name = os.fspath(path).lower()
    if name.endswith(".gz"):
        return None, "records"
    if name.endswith(".parquet"):
        try:
            pq = importlib.import_module("pyarrow.parquet")
            return int(pq.ParquetFile(os.fspath(path)).metadata.num_rows), "rows"
        except Exception:
            return None, "rows"
    return os.path.getsize(path), "bytes"


def progress_step(raw: RawRecord) -> int:
    """How far one raw record advances the bar: its bytes plus the newline, or one row."""
    return len(raw) + 1 if isinstance(raw, bytes) else 1
