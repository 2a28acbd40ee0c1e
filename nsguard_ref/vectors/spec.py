"""Cases as data: a group's vectors are a list of rows, :class:`Step`, :class:`Boundary` and
:class:`Episode`, that :func:`build` runs on the reference, in order.

The rows of :mod:`~nsguard_ref.vectors.cases_r1` and :mod:`~nsguard_ref.vectors.cases_rules` are
parallel data (each a scene, what it shows and, for a boundary, the variable swept); the building
(the reference's step, the bisection, the case's layout) is here and in
:mod:`~nsguard_ref.vectors.boundary` / :mod:`~nsguard_ref.vectors.reference`, once.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from nsguard_ref.guard import Decision
from nsguard_ref.vectors.boundary import boundary
from nsguard_ref.vectors.reference import Reference, sequence_case, step_case


@dataclass(frozen=True)
class Step:
    """One step case: ``scene`` (a scene dict) run once; ``description`` says what it shows."""

    name: str
    description: str
    scene: dict[str, Any]
    profile: str = "paper"
    override: Mapping[str, Any] | None = None


@dataclass(frozen=True)
class Boundary:
    """Two step cases one ulp apart on either side of where ``crossed`` flips as ``variable``
    goes from ``lo`` to ``hi`` in ``scene(variable)`` (:func:`~nsguard_ref.vectors.boundary.boundary`)."""

    name: str
    what: str
    variable: str
    scene: Callable[[float], dict[str, Any]]
    crossed: Callable[[Decision], bool]
    lo: float
    hi: float
    profile: str = "paper"
    override: Mapping[str, Any] | None = None


@dataclass(frozen=True)
class Episode:
    """One sequence case: ``scenes`` run in order as one episode (the guard's state carried)."""

    name: str
    description: str
    scenes: Sequence[dict[str, Any]]
    profile: str = "paper"


Row = Step | Boundary | Episode
"""One row of a group's table."""


def build(ref: Reference, rows: Iterable[Row]) -> list[dict[str, Any]]:
    """The cases of ``rows``, in order (a boundary gives two: below, then above)."""
    cases: list[dict[str, Any]] = []
    for row in rows:
        if isinstance(row, Boundary):
            cases += boundary(
                ref,
                row.name,
                row.what,
                row.variable,
                row.scene,
                row.crossed,
                row.lo,
                row.hi,
                row.profile,
                row.override,
            )
        elif isinstance(row, Step):
            cases.append(step_case(ref, row.name, row.description, row.scene, row.profile, row.override))
        else:
            cases.append(sequence_case(ref, row.name, row.description, row.scenes, row.profile))
    return cases
