"""An obligation as data, and the result of discharging it."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, Literal

import z3

from nsguard_ref.obligations.builder import Builder, ParameterMode
from nsguard_ref.paper_refs import Covers, PaperRefError
from nsguard_ref.params import PROFILES

Status = Literal[
    "proved",
    "finding",
    "counterexample",
    "unknown",
    "vacuous",
    "undefined",
    "finding_not_reproduced",
    "finding_worse",
]
"""Outcome of one obligation under one profile.

- ``proved``: assumptions ∧ ¬goal is unsat (and the assumptions are satisfiable).
- ``finding``: a counterexample for an obligation documented to fail under this profile.
- ``counterexample``: assumptions ∧ ¬goal is sat and no finding is documented: a defect.
- ``unknown``: z3 gave no verdict within the timeout (its reason is kept); not proved.
- ``vacuous``: the assumptions alone are unsat, so a proof would say nothing.
- ``undefined``: a square root's radicand can be negative under the assumptions, so its side
  condition would silently exclude inputs.
- ``finding_not_reproduced``: documented as a finding but proved: the documentation is stale.
- ``finding_worse``: a documented finding whose measured quantity now goes below its pinned
  figure: the guard got worse, not only still wrong.
"""

OK_STATUSES: frozenset[str] = frozenset({"proved", "finding"})
"""Statuses that let ``nsguard-ref prove`` exit 0."""


@dataclass(frozen=True, kw_only=True)
class Obligation:
    """One proof obligation of DESIGN §7 (built by keyword: its first fields are all text).

    Attributes
    ----------
    name
        Stable dotted name, e.g. ``"qp.never_widens"``.
    covers
        The paper items it is about (equations, rules, parts of a rule, DESIGN sections) and a
        few words of what it says of them (:class:`~nsguard_ref.paper_refs.Covers`; its ``str``
        is the text the docs print). The docs' indexes read the items, never the text.
    statement
        The goal in words.
    assumptions
        The hypotheses in words (beyond the valid ranges).
    parameters
        ``"free"``: every numeric parameter is a variable over its range in
        ``spec/params.toml``; ``"fixed"``: the profile's values.
    parameters_why
        Why the parameters are fixed (fixed mode).
    build
        Declares inputs and hypotheses on a :class:`~nsguard_ref.obligations.builder.Builder`
        and returns the goal.
    timeout_s
        z3's budget for each query of this obligation.
    profiles
        Profiles it is stated for.
    findings
        Profile → one-sentence explanation, for profiles where the property is known to fail.
    pins
        Profile → how far the finding may go. A number is the documented worst value of the
        obligation's measured quantity (e.g. the lowest h' in metres, found by
        :func:`~nsguard_ref.obligations.discharge.worst_measure` and rounded outward): the query
        "measure < pin" must be unsat, so a change that makes the finding worse fails, not only
        one that removes it. A name is the obligation that proves the property outside the
        finding's region (where the measure is unbounded over free parameters). Every finding
        has a pin.
    replay
        How a counterexample becomes a scene (``"r1"``, ``"r3"``, ``"r4"``, ``"cap"``), if it can.
    lemmas
        Obligations whose instances the build may assume (run first; must be proved).
    fixed_for_findings
        Under a profile where the obligation is a documented finding, fix the parameters at the
        profile's values (the counterexample replays through that profile's guard); elsewhere
        they follow ``parameters``.
    strategies
        z3 strategies tried in order on each query, each with the full timeout, until one gives
        a verdict: ``"default"`` (``z3.Solver()``), ``"preprocess"`` (simplify, propagate values,
        solve equations, then the SMT core), ``"nlsat"`` (``qfnra-nlsat``).
    """

    name: str
    covers: Covers
    statement: str
    assumptions: str
    build: Callable[[Builder], z3.BoolRef]
    parameters: ParameterMode = "free"
    parameters_why: str = ""
    timeout_s: float = 10.0
    profiles: tuple[str, ...] = PROFILES
    findings: Mapping[str, str] = field(default_factory=lambda: MappingProxyType({}))
    pins: Mapping[str, float | str] = field(default_factory=lambda: MappingProxyType({}))
    replay: str | None = None
    strategies: tuple[str, ...] = ("default", "preprocess")
    lemmas: tuple[str, ...] = ()
    fixed_for_findings: bool = False

    def __post_init__(self) -> None:
        if not isinstance(self.covers, Covers):
            raise PaperRefError(
                f"obligation {self.name}: covers must be a Covers (paper_refs.covers), got {self.covers!r}"
            )

    def mode(self, profile: str) -> ParameterMode:
        """The parameter mode under ``profile`` (see ``parameters`` and ``fixed_for_findings``)."""
        if self.fixed_for_findings and profile in self.findings:
            return "fixed"
        return self.parameters

    def describe(self) -> dict[str, Any]:
        """The obligation's data (without the builder), for reports and docs."""
        return {
            "name": self.name,
            "covers": str(self.covers),
            "statement": self.statement,
            "assumptions": self.assumptions,
            "parameters": self.parameters,
            "parameters_why": self.parameters_why,
            "timeout_s": self.timeout_s,
            "profiles": list(self.profiles),
            "findings": dict(self.findings),
            "pins": dict(self.pins),
            "strategies": list(self.strategies),
        }


@dataclass(frozen=True)
class Result:
    """The outcome of one obligation under one profile, with its evidence.

    Attributes
    ----------
    name, profile
        Which obligation, under which profile.
    status
        See :data:`Status`.
    seconds
        Wall time of every query of this obligation.
    query
        Which query decided: ``"abstract"`` (abstractable definitions dropped), ``"full"``,
        ``"vacuity"`` or ``"domain"``.
    reason
        z3's reason for ``unknown``; the explanation for ``finding``; what failed otherwise.
    model
        The counterexample's inputs (exact rationals, or algebraic numbers to 20 digits).
    fixed
        The parameter values fixed at the profile (fixed mode).
    smt2
        The deciding query as SMT-LIB2 text (``(check-sat)`` at the end).
    expected
        z3's verdict on ``smt2``: ``"unsat"``, ``"sat"`` or ``"unknown"``.
    strategy
        The z3 strategy that gave the deciding verdict.
    uses
        Lemmas the proof relies on (see :attr:`Query.uses <nsguard_ref.obligations.builder.Query>`).
    """

    name: str
    profile: str
    status: Status
    seconds: float
    query: str
    reason: str | None = None
    model: Mapping[str, str] | None = None
    fixed: Mapping[str, float] = field(default_factory=dict)
    smt2: str = field(default="", repr=False)
    expected: str = ""
    strategy: str = ""
    uses: tuple[str, ...] = ()

    @property
    def ok(self) -> bool:
        return self.status in OK_STATUSES

    def to_dict(self) -> dict[str, Any]:
        """JSON form (``nsguard-ref prove --json``): no SMT-LIB text."""
        out: dict[str, Any] = {
            "name": self.name,
            "profile": self.profile,
            "status": self.status,
            "seconds": round(self.seconds, 4),
            "query": self.query,
        }
        if self.reason is not None:
            out["reason"] = self.reason
        if self.model is not None:
            out["model"] = dict(self.model)
        if self.fixed:
            out["fixed"] = dict(self.fixed)
        if self.uses:
            out["uses"] = list(self.uses)
        return out
