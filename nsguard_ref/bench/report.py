"""The bench's figures and its report: each figure with its unit, target, baseline and ratio,
as text and as JSON, and the timing helpers every measurement shares."""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from typing import Any, Final

NOT_MEASURED_MODULE: Final = "not measured (module missing)"

# ----------------------------------------------------------------------------- figures


@dataclass(frozen=True)
class Figure:
    """One measured figure with its baseline.

    Attributes
    ----------
    key, label
        Machine and human names (``reference_step``, "reference guard step").
    value
        The measurement in ``unit``; ``None`` when not measured (``note`` says why).
    unit
        ``"µs"``, ``"steps/s"``, ``"records/s"``, ``"s"`` …
    detail
        How it was measured (sample size, workload).
    baseline, ratio
        The figure it is compared with, and ``value / baseline.value`` in the same run.
    target
        The target (DESIGN.md §10, tightened), for the reader (never asserted).
    met
        Whether this run's value meets the target (``None``: no target, or not measured).
    extra
        Further numbers (e.g. peak memory, obligation counts).
    note
        ``"unavailable: …"`` / ``"not measured …"`` when ``value`` is ``None``.
    """

    key: str
    label: str
    value: float | None
    unit: str
    detail: str = ""
    baseline: str | None = None
    ratio: float | None = None
    target: str | None = None
    extra: dict[str, Any] = field(default_factory=dict)
    note: str | None = None
    met: bool | None = None


def judge(fig: Figure, *, at_most: float | None = None, at_least: float | None = None) -> Figure:
    """``fig`` with :attr:`Figure.met` set: its value (or, for a ``ratio`` target, ratio) against
    the limit. A figure not measured stays ``met = None``."""
    if fig.value is None:
        return fig
    ok = (at_most is None or fig.value <= at_most) and (at_least is None or fig.value >= at_least)
    return replace(fig, met=ok)


@dataclass
class BenchReport:
    """Every figure of one run, with the machine they were measured on."""

    figures: list[Figure]
    environment: dict[str, Any]

    def figure(self, key: str) -> Figure:
        for f in self.figures:
            if f.key == key:
                return f
        raise KeyError(key)

    def to_dict(self) -> dict[str, Any]:
        judged = [f for f in self.figures if f.met is not None]
        return {
            "environment": self.environment,
            "figures": [asdict(f) for f in self.figures],
            "targets": {
                "met": [f.key for f in judged if f.met],
                "not_met": [f.key for f in judged if not f.met],
            },
        }

    def to_text(self) -> str:
        rows = [("figure", "value", "baseline", "ratio", "target", "met")]
        for f in self.figures:
            value = _fmt(f.value, f.unit) if f.value is not None else (f.note or "not measured")
            base = "" if f.baseline is None else f.baseline
            ratio = "" if f.ratio is None else f"{f.ratio:.3g}"
            met = "" if f.met is None else ("yes" if f.met else "NO")
            rows.append((f.label, value, base, ratio, f.target or "", met))
        widths = [max(len(r[i]) for r in rows) for i in range(6)]
        lines = ["  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip() for r in rows]
        lines.insert(1, "  ".join("-" * w for w in widths))
        lines.append("")
        for f in self.figures:
            bits = [f.detail] if f.detail else []
            bits += [f"{k} = {_fmt_extra(v)}" for k, v in f.extra.items()]
            if bits:
                lines.append(f"{f.label}: " + "; ".join(bits))
        judged = [f for f in self.figures if f.met is not None]
        if judged:
            hit = [f.key for f in judged if f.met]
            missed = [f.key for f in judged if not f.met]
            lines.append(
                f"targets met: {len(hit)} of {len(judged)}"
                + (f" (not met: {', '.join(missed)})" if missed else "")
            )
        env = self.environment
        lines.append(
            f"machine: {env['cpus']} CPUs, load average {env['load_start']} at start, "
            f"{env['load_end']} at end; python {env['python']}, numpy {env['numpy']}"
        )
        return "\n".join(lines)


def _fmt(value: float, unit: str) -> str:
    if unit in ("steps/s", "records/s", "scenes/s"):
        return f"{value:,.0f} {unit}"
    if unit == "µs":
        return f"{value:.1f} µs"
    return f"{value:.3g} {unit}"


def _fmt_extra(value: Any) -> str:
    return f"{value:.4g}" if isinstance(value, float) else str(value)


def ratio_or_none(a: float | None, b: float | None) -> float | None:
    return None if a is None or b is None or b == 0.0 else a / b


def load_report() -> str:
    try:
        return " ".join(f"{v:.2f}" for v in os.getloadavg())
    except OSError:  # pragma: no cover - not on every platform
        return "n/a"


def best_of(fn: Callable[[], Any], repeats: int) -> float:
    best = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best
