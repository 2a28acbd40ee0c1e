"""``docs/evaluation.md`` and its figure, generated from recorded closed-loop runs.

``nsguard-ref sim sumo|highway … --record F`` writes a full run record (every episode of both arms,
the benchmark summary, the settings). :func:`compact` keeps what the page shows — per run (one
simulator, driver and perception preset) the settings, the summary of each arm with its 95%
intervals, the per-scenario collision counts, the paired comparison and every guarded episode with
an infraction — and ``nsguard-ref docs --runs F …`` stores it as ``docs/evaluation-record.json``,
the page's source. :func:`render` and :func:`draw` turn that record into the page and
``figures/evaluation.svg``; ``nsguard-ref docs --check`` regenerates both from the checked-in
record, so the drift check needs no simulator.

The package follows the data: :mod:`~nsguard_ref.evaluation_doc.record` (the record compacted,
checked and paired), :mod:`~nsguard_ref.evaluation_doc.tables` (number formats and per-run tables),
:mod:`~nsguard_ref.evaluation_doc.sections` (the R1-variants section and the red-light bullet),
:mod:`~nsguard_ref.evaluation_doc.page` (the page) and :mod:`~nsguard_ref.evaluation_doc.figure`.
"""

from __future__ import annotations

from nsguard_ref.evaluation_doc.figure import draw, picture
from nsguard_ref.evaluation_doc.page import render
from nsguard_ref.evaluation_doc.record import (
    ARM_KEYS,
    FIGURE_NAME,
    FORMAT,
    RECORD_NAME,
    SIM_TITLE,
    EvaluationRecordError,
    compact,
    dump,
    load,
    load_text,
)
from nsguard_ref.evaluation_doc.sections import red_lights, variant_title

__all__ = [
    "ARM_KEYS",
    "FIGURE_NAME",
    "FORMAT",
    "RECORD_NAME",
    "SIM_TITLE",
    "EvaluationRecordError",
    "compact",
    "draw",
    "dump",
    "load",
    "load_text",
    "picture",
    "red_lights",
    "render",
    "variant_title",
]
