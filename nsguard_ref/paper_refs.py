"""References to the paper (and to DESIGN.md) as data: what a rule implements, what an obligation
covers, what a row of the fidelity table is about.

A :class:`PaperRef` is one item, written as the docs write it and checked against a small grammar:

- ``"Eq. 7"`` — a numbered equation of §3 (1–11);
- ``"Alg. 1"``, ``"Alg. 1 line 3"`` — Algorithm 1 or one of its lines (1–8);
- ``"R1"`` … ``"R5"`` — a rule of Table 1; ``"R1 step 4"``, ``"R1 emergency cap"`` — a named part
  of a rule (the parts a rule declares in its :class:`~nsguard_ref.rules.base.RuleLinks`);
- ``"Table 1"``, ``"§3.2"`` — a table or section of the paper;
- ``"DESIGN §11"`` — a section of DESIGN.md (a decision the paper leaves open).

:class:`Covers` is what an obligation is about: its items and a few words of what it says about
them; its text (``str``) is rendered from the items, so an index (the docs' obligations columns)
reads the items and never parses the text.
"""

from __future__ import annotations

import re
from collections.abc import Iterable
from dataclasses import dataclass

from nsguard_ref.errors import NsguardError

__all__ = ["Covers", "PaperRef", "PaperRefError", "covers", "refs", "render_refs"]


class PaperRefError(NsguardError, ValueError):
    """A paper reference that does not follow the grammar of :class:`PaperRef`."""


_GRAMMAR: tuple[tuple[str, re.Pattern[str]], ...] = (
    ("eq", re.compile(r"Eq\. (?P<n>[1-9]|1[01])")),
    ("alg", re.compile(r"Alg\. 1(?: line (?P<n>[1-8]))?")),
    ("rule", re.compile(r"R(?P<n>[1-5])")),
    ("rule part", re.compile(r"R(?P<n>[1-5]) [A-Za-z0-9_][A-Za-z0-9_ ]*[A-Za-z0-9_]")),
    ("paper", re.compile(r"Table 1|§3(?:\.[1-9])?")),
    ("design", re.compile(r"DESIGN §(?P<n>[1-9][0-9]?)")),
)


@dataclass(frozen=True, order=True)
class PaperRef:
    """One item of the paper or of DESIGN.md (see the module docstring for the grammar).

    Attributes
    ----------
    key
        The item as the docs write it, e.g. ``"Eq. 7"``, ``"R1 emergency cap"``.

    Raises
    ------
    PaperRefError
        If ``key`` follows none of the forms; the message names it.
    """

    key: str

    def __post_init__(self) -> None:
        if not isinstance(self.key, str) or not any(p.fullmatch(self.key) for _, p in _GRAMMAR):
            forms = '"Eq. N", "Alg. 1 line N", "R1", "R1 <part>", "Table 1", "§3.2", "DESIGN §N"'
            raise PaperRefError(f"paper reference key: {self.key!r} is none of {forms}")

    @property
    def kind(self) -> str:
        """``"eq"``, ``"alg"``, ``"rule"``, ``"rule part"``, ``"paper"`` or ``"design"``."""
        return next(kind for kind, p in _GRAMMAR if p.fullmatch(self.key))

    @property
    def number(self) -> int | None:
        """The equation, line, rule or DESIGN section number; ``None`` when the form has none."""
        m = next(p.fullmatch(self.key) for _, p in _GRAMMAR if p.fullmatch(self.key))
        n = m.groupdict().get("n") if m is not None else None
        return int(n) if n else None

    @property
    def rule(self) -> str | None:
        """The rule (``"R1"`` …) a rule or rule-part reference is about; ``None`` otherwise."""
        return self.key.split(" ", 1)[0] if self.kind in ("rule", "rule part") else None

    def __str__(self) -> str:
        return self.key


def refs(*keys: str) -> tuple[PaperRef, ...]:
    """``PaperRef`` of each key, in order (``refs("R1", "Eq. 7")``)."""
    return tuple(PaperRef(k) for k in keys)


def render_refs(items: Iterable[PaperRef]) -> str:
    """The items as one phrase: consecutive equations joined (``Eqs. 7-8``), DESIGN sections too
    (``DESIGN §5, §11``).

    Examples
    --------
    >>> render_refs(refs("R1", "Eq. 7", "Eq. 8", "§3.2"))
    'R1, Eqs. 7-8, §3.2'
    >>> render_refs(refs("DESIGN §5", "DESIGN §11"))
    'DESIGN §5, §11'
    """
    out: list[str] = []
    items = list(items)
    k = 0
    while k < len(items):
        r = items[k]
        if r.kind == "eq":
            j = k
            while j + 1 < len(items) and items[j + 1].kind == "eq":
                j += 1
            nums = [items[i].number for i in range(k, j + 1)]
            if len(nums) == 1:
                out.append(r.key)
            elif nums == list(range(nums[0] or 0, (nums[0] or 0) + len(nums))):
                out.append(f"Eqs. {nums[0]}-{nums[-1]}")
            else:
                out.append("Eqs. " + ", ".join(str(n) for n in nums))
            k = j + 1
            continue
        if r.kind == "design" and out and k > 0 and items[k - 1].kind == "design":
            out.append(f"§{r.number}")
        else:
            out.append(r.key)
        k += 1
    return ", ".join(out)


@dataclass(frozen=True)
class Covers:
    """What an obligation is about: the paper items, and what it says of them in a few words.

    Attributes
    ----------
    items
        The items (at least one).
    note
        A short qualifier, e.g. ``"the executed command"``; may be empty.

    Raises
    ------
    PaperRefError
        If ``items`` is empty or holds a non-:class:`PaperRef`.
    """

    items: tuple[PaperRef, ...]
    note: str = ""

    def __post_init__(self) -> None:
        if not self.items or not all(isinstance(r, PaperRef) for r in self.items):
            raise PaperRefError(f"covers items: expected one or more PaperRef, got {self.items!r}")

    def __str__(self) -> str:
        text = render_refs(self.items)
        return f"{text} ({self.note})" if self.note else text


def covers(*keys: str, note: str = "") -> Covers:
    """``Covers(refs(*keys), note)``: ``covers("R1", "Eq. 7", note="the executed command")``."""
    return Covers(refs(*keys), note)
