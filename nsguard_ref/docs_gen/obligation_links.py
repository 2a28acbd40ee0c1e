"""Which obligations of the proof catalogue are about which paper item, and whether the links the
rules, the obligations and the fidelity table declare hold together.

Everything here reads declared data: each obligation's :class:`~nsguard_ref.paper_refs.Covers`
(its paper items), each rule's :class:`~nsguard_ref.rules.base.RuleLinks` (its items, derivations
and obligation prefixes) and the fidelity rows' keys. No text is parsed. The proof catalogue is
optional: without an importable one the docs leave the obligations columns out.
"""

from __future__ import annotations

import functools
import importlib
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import TYPE_CHECKING, Any

from nsguard_ref.docs_gen.common import DocsError
from nsguard_ref.paper_refs import Covers, PaperRef
from nsguard_ref.rules import RULES, Rule

if TYPE_CHECKING:
    from nsguard_ref.docs_gen.fidelity_row import FidelityRow

__all__ = ["ObligationIndex", "composition_derivations", "link_problems", "obligation_index"]


@dataclass(frozen=True)
class ObligationIndex:
    """The obligations by the paper items they are about.

    Attributes
    ----------
    covers
        Obligation name → the paper items its ``covers`` declares.
    owners
        Rule reference (``R1`` …) → the obligations the rule declares as its own (by the name
        prefixes of its :class:`~nsguard_ref.rules.base.RuleLinks`).
    """

    covers: Mapping[str, tuple[PaperRef, ...]]
    owners: Mapping[PaperRef, tuple[str, ...]] = field(default_factory=lambda: MappingProxyType({}))

    def about(self, keys: Iterable[PaperRef]) -> tuple[str, ...]:
        """The obligations about any of ``keys`` (sorted): those covering the item; for a rule
        also those covering one of its parts (``R1 emergency cap`` is about R1) and those the
        rule owns."""
        names: set[str] = set()
        for k in keys:
            for name, items in self.covers.items():
                if k in items or (k.kind == "rule" and any(r.rule == k.key for r in items)):
                    names.add(name)
            names.update(self.owners.get(k, ()))
        return tuple(sorted(names))


def _catalogue() -> Iterable[Any] | None:
    try:
        mod = importlib.import_module("nsguard_ref.obligations")
    except ImportError:
        return None
    cat = getattr(mod, "CATALOGUE", None)
    if cat is None:
        return None
    items: Iterable[Any] = cat() if callable(cat) else cat
    return items


def obligation_index(rules: Sequence[Rule] = RULES) -> ObligationIndex | None:
    """The index of the proof catalogue; ``None`` when no catalogue is importable.

    The contract read here: ``CATALOGUE`` in ``nsguard_ref.obligations`` is an iterable (or a
    function returning one) of obligations, each with a ``name`` and a ``covers``
    (:class:`~nsguard_ref.paper_refs.Covers`).

    Raises
    ------
    DocsError
        If an entry of the catalogue has no str ``name`` or no structured ``covers`` (so the gap
        is seen, not hidden); the message names the entry.
    """
    items = _catalogue()
    if items is None:
        return None
    covers: dict[str, tuple[PaperRef, ...]] = {}
    for ob in items:
        name, cov = getattr(ob, "name", None), getattr(ob, "covers", None)
        if not isinstance(name, str) or not isinstance(cov, Covers):
            raise DocsError(f"obligation {name or ob!r}: expected a str `name` and a `covers` (Covers)")
        covers[name] = cov.items
    owners = {r.links.rule: tuple(n for n in covers if r.links.owns(n)) for r in rules}
    return ObligationIndex(MappingProxyType(covers), MappingProxyType(owners))


@functools.cache
def composition_derivations(rule: str) -> frozenset[str]:
    """The derivations whose results the composition of ``rule`` reads, with every option off and
    with every option on (an option adds stages; none removes a derivation's result), measured by
    building it with a recording result lookup."""
    from nsguard_ref.derivations.compositions import BUILDERS, Choices, derivation_result

    used: set[str] = set()

    def recording(key: str) -> Any:
        used.add(key.split(".", 1)[0])
        return derivation_result(key)

    every = Choices(sampled=True, r1_distance="rss", dilemma_zone=True, r1_throttle_block="stopping_distance")
    for choices in (Choices(), every):
        BUILDERS[rule](choices, recording)
    return frozenset(used)


def link_problems(
    rules: Sequence[Rule],
    index: ObligationIndex | None,
    fidelity: Sequence[FidelityRow],
    derivations: Iterable[str],
    known: Iterable[PaperRef] = (),
    uses: Callable[[str], frozenset[str]] | None = None,
) -> list[str]:
    """Every declared link that does not hold, one line each (empty when all hold).

    Checked: a rule names a derivation that does not exist (or, given ``uses``, one its
    composition does not use, or misses one it does); a rule's obligation prefix matches no
    obligation, or an obligation it owns covers none of its items, or two rules own one
    obligation; an obligation covers a rule or a part of a rule that the rule does not declare,
    or an item nobody declares (no rule, no fidelity row, not in ``known``); a fidelity row names
    a rule or rule part that its rule does not declare.

    Parameters
    ----------
    rules
        The rules (:data:`~nsguard_ref.rules.RULES`).
    index
        The obligations (``None``: the obligation checks are skipped).
    fidelity
        The fidelity rows.
    derivations
        The names of the derivations that exist.
    known
        Further items obligations may cover (the paper's equations, the derivations' DESIGN
        sections).
    uses
        Rule name → the derivations its composition uses, if it can be measured.
    """
    out: list[str] = []
    existing = set(derivations)
    declared: dict[str, set[PaperRef]] = {r.name: set(r.links.paper) for r in rules}
    everything = {ref for refs in declared.values() for ref in refs} | set(known)
    everything |= {k for row in fidelity for k in row.keys}
    for r in rules:
        where = f"rule {r.name} links"
        if r.links.rule.key != r.name:
            out.append(f"{where}: the first paper item is {r.links.rule}, not the rule {r.name}")
        out.extend(
            f"{where}: derivation {d!r} does not exist" for d in r.links.derivations if d not in existing
        )
        if uses is not None:
            used, named = uses(r.name), set(r.links.derivations)
            out.extend(
                f"{where}: its composition uses derivation {d!r}, not named" for d in sorted(used - named)
            )
            out.extend(
                f"{where}: derivation {d!r} is named but its composition does not use it"
                for d in sorted(named - used)
            )
    for row in fidelity:
        for k in row.keys:
            if k.rule is not None and k.rule in declared and k not in declared[k.rule]:
                out.append(f"fidelity row {row.group} / {row.item}: {k} is not declared by rule {k.rule}")
    if index is None:
        return out
    owner: dict[str, str] = {}
    for r in rules:
        where = f"rule {r.name} links"
        for prefix in r.links.obligations:
            if not any(n.startswith(prefix) for n in index.covers):
                out.append(f"{where}: obligation prefix {prefix!r} matches no obligation")
        for name, items in index.covers.items():
            if not r.links.owns(name):
                continue
            if name in owner:
                out.append(f"obligation {name}: owned by both {owner[name]} and {r.name}")
            owner[name] = r.name
            if not set(items) & declared[r.name]:
                out.append(f"obligation {name}: owned by {r.name} but covers none of its items")
    for name, items in index.covers.items():
        for ref in items:
            if ref.rule is not None and ref.rule in declared and ref not in declared[ref.rule]:
                out.append(f"obligation {name}: covers {ref}, which rule {ref.rule} does not declare")
            elif ref not in everything:
                out.append(f"obligation {name}: covers {ref}, which no rule, fidelity row or page declares")
    return out
