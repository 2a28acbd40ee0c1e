"""Which obligations of the proof catalogue are about which paper item (optional: without an
importable catalogue the docs leave the obligations columns out)."""

from __future__ import annotations

import importlib
import re
from collections.abc import Iterable, Mapping
from typing import Any

from nsguard_ref.docs_gen.common import DocsError

__all__ = ["cover_tokens", "obligation_index", "obligations_for"]


def _norm(key: str) -> str:
    return re.sub(r"[^a-z0-9]+", "", key.lower().replace("algorithm", "alg").replace("equation", "eq"))


def cover_tokens(covers: str) -> frozenset[str]:
    """The paper items an obligation's ``covers`` text names, normalised.

    ``"Eq. 7"`` → ``eq7``; ``"Eqs. 10–11"`` → ``eq10, eq11``; ``"R1"`` → ``r1``;
    ``"Algorithm 1 line 7"`` → ``alg1, alg1line7``; plus the whole text normalised (so a phrase
    such as ``"R1 emergency cap"`` matches the fidelity row with that key).

    Examples
    --------
    >>> sorted(cover_tokens("Eqs. 10-11, R5"))
    ['eq10', 'eq11', 'eqs1011r5', 'r5']
    """
    toks: set[str] = {_norm(covers)}
    for m in re.finditer(r"\bEq(?:uation)?s?\.?\s*(\d+)(?:\s*(?:–|-|to)\s*(\d+))?", covers, re.I):
        lo = int(m.group(1))
        hi = int(m.group(2)) if m.group(2) else lo
        toks.update(f"eq{n}" for n in range(lo, max(lo, hi) + 1))
    toks.update(f"r{m.group(1)}" for m in re.finditer(r"\bR([1-5])\b", covers))
    for m in re.finditer(r"\bAlg(?:orithm)?\.?\s*1\b(?:\D*?\blines?\s*(\d+))?", covers, re.I):
        toks.add("alg1")
        if m.group(1):
            toks.add(f"alg1line{m.group(1)}")
    return frozenset(toks)


def _catalogue() -> Iterable[Any] | None:
    for name in ("nsguard_ref.obligations", "nsguard_ref.obligations.catalogue"):
        try:
            mod = importlib.import_module(name)
        except ImportError:
            continue
        cat = getattr(mod, "CATALOGUE", None)
        if cat is not None:
            items: Iterable[Any] = cat() if callable(cat) else cat
            return items
    return None


def obligation_index() -> dict[str, tuple[str, ...]] | None:
    """Obligation names per paper item, from the proof catalogue; ``None`` without one.

    The contract read here: ``CATALOGUE`` in ``nsguard_ref.obligations`` (or its ``catalogue``
    module) is an iterable — or a function returning one — of obligations, each with a ``name``
    and a ``covers`` text naming the paper items it is about (see :func:`cover_tokens`).

    Returns
    -------
    dict or None
        :func:`cover_tokens` token → obligation names (sorted, unique); ``None`` when no catalogue
        is importable, in which case the docs leave the obligations column out.

    Raises
    ------
    DocsError
        If an entry of the catalogue has no ``name`` or ``covers`` (so the gap is seen, not hidden).
    """
    items = _catalogue()
    if items is None:
        return None
    out: dict[str, set[str]] = {}
    for ob in items:
        name, covers = getattr(ob, "name", None), getattr(ob, "covers", None)
        if not isinstance(name, str) or not isinstance(covers, str | tuple | list):
            raise DocsError(f"obligation {ob!r}: expected a str `name` and a `covers` naming paper items")
        for c in (covers,) if isinstance(covers, str) else covers:
            for tok in cover_tokens(str(c)):
                out.setdefault(tok, set()).add(name)
    return {k: tuple(sorted(v)) for k, v in out.items()}


def obligations_for(index: Mapping[str, tuple[str, ...]], keys: Iterable[str]) -> tuple[str, ...]:
    names: set[str] = set()
    for k in keys:
        nk = _norm(k)
        names.update(index.get(nk, ()))
        if not re.fullmatch(r"(eq\d+|r\d|alg1(line\d+)?)", nk):  # a phrase: match inside covers texts
            for tok, obs in index.items():
                if nk in tok:
                    names.update(obs)
    return tuple(sorted(names))
