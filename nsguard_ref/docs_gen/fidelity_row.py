"""One row of the paper-fidelity table: a paper item and where it is implemented and tested
(plain data: the rows are in :mod:`~nsguard_ref.docs_gen.fidelity_data`, the checks and the page
in :mod:`~nsguard_ref.docs_gen.fidelity`)."""

from __future__ import annotations

from dataclasses import dataclass

from nsguard_ref.paper_refs import PaperRef

__all__ = ["FidelityRow"]


@dataclass(frozen=True)
class FidelityRow:
    """One paper item and where it is implemented and tested.

    Attributes
    ----------
    group
        ``"§3 equations"``, ``"Algorithm 1"``, ``"Table 1"`` or ``"R1 steps"``.
    item
        The paper item, e.g. ``"Eq. 7"``, ``"line 3"``, ``"R2"``, ``"emergency cap"``.
    paper
        What the paper says there, in a few words.
    code
        ``module:qualname`` references (each must resolve).
    tests
        ``tests/<file>.py::<function>`` (or ``::<Class>::<method>``) ids (each must exist).
    keys
        The paper items this row is about (``Eq. 7``, ``R1``, ``R1 step 4``, ...): its obligations
        column lists the obligations about any of them
        (:meth:`~nsguard_ref.docs_gen.obligation_links.ObligationIndex.about`); a rule or rule
        part must be one its rule declares in its links.
    """

    group: str
    item: str
    paper: str
    code: tuple[str, ...]
    tests: tuple[str, ...]
    keys: tuple[PaperRef, ...] = ()
