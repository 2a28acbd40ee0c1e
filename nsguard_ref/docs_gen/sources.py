"""What one run of the docs generator reads: :class:`DocSources` (the shipped code by default;
tests swap parts)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from nsguard_ref.constraints import TABLE, RulesTable
from nsguard_ref.derivations import DERIVATIONS, Derivation
from nsguard_ref.docs_gen.common import DocsError, repo_root
from nsguard_ref.docs_gen.fidelity_data import FIDELITY
from nsguard_ref.docs_gen.fidelity_row import FidelityRow
from nsguard_ref.docs_gen.obligation_links import ObligationIndex, obligation_index

__all__ = ["DocSources"]


@dataclass(frozen=True)
class DocSources:
    """What the docs are generated from (the shipped code by default; tests swap parts).

    Attributes
    ----------
    derivations
        The derivations to print (default :data:`~nsguard_ref.derivations.DERIVATIONS`).
    params_override
        Parameter overrides applied to every profile (a mapping or a TOML file), or ``None``.
    scenes_dir
        The example scenes (``examples/scenes`` of the checkout by default).
    table
        The rules table.
    fidelity
        The fidelity rows.
    obligations
        ``"auto"``: read :mod:`nsguard_ref.obligations` if importable; ``None``: leave the column
        out; or an explicit :class:`~nsguard_ref.docs_gen.obligation_links.ObligationIndex`.
    evaluation_record
        The recorded closed-loop runs ``evaluation.md`` is generated from
        (``docs/evaluation-record.json``, written by ``nsguard-ref docs --runs F ...``).
    """

    derivations: Mapping[str, Derivation] = field(default_factory=lambda: dict(DERIVATIONS))
    params_override: Mapping[str, Any] | str | Path | None = None
    scenes_dir: Path = field(default_factory=lambda: repo_root() / "examples" / "scenes")
    table: RulesTable = TABLE
    fidelity: tuple[FidelityRow, ...] = FIDELITY
    obligations: ObligationIndex | str | None = "auto"
    evaluation_record: Path = field(default_factory=lambda: repo_root() / "docs" / "evaluation-record.json")

    def obligation_index(self) -> ObligationIndex | None:
        """The obligations index this run uses (see ``obligations``)."""
        if self.obligations == "auto":
            return obligation_index()
        if isinstance(self.obligations, str):
            raise DocsError(f"obligations: expected 'auto', None or an index, got {self.obligations!r}")
        return self.obligations
