r"""One record's verdict: the reference's answer (:class:`Expected`), the classes and the
:class:`Classifier` that decides them (see :mod:`nsguard_ref.oracle` for the classes and their
precedence, and the exact verdicts near the boundary of C).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from fractions import Fraction
from typing import Any, Final, Literal

from nsguard_ref.constraints import BOUND_NAMES, TABLE, RulesTable
from nsguard_ref.errors import NsguardError, short_repr
from nsguard_ref.projection import is_feasible_exact
from nsguard_ref.scene import Command, Scene
from nsguard_ref.trace import (
    TraceError,
)

RecordClass = Literal["agree", "conservative", "bound_mismatch", "unsafe", "invalid"]
CommandClass = Literal["agree", "conservative", "unsafe"]

CLASSES: Final[tuple[RecordClass, ...]] = ("agree", "conservative", "bound_mismatch", "unsafe", "invalid")
"""Record classes from mildest to worst: the precedence order (the worst applicable wins)."""

COMMAND_CLASSES: Final[tuple[CommandClass, ...]] = ("agree", "conservative", "unsafe")
"""Classes of the command alone, whatever the bounds."""

DEFAULT_TOL: Final = 1e-9
"""Default agreement tolerance, in command units (dimensionless) and bound units."""

EXACT_BAND_MIN: Final = 1e-12
"""Smallest half-width of the band around the boundary of C decided in exact arithmetic."""


# --------------------------------------------------------------------------------------------
# The reference's answer for one record.


@dataclass(frozen=True, slots=True)
class Expected:
    """What the reference says about one scene.

    Attributes
    ----------
    bounds
        The bound vector g_act (paper Eq. 4) by name: ``coll``, ``speed``, ``red``, ``ped``, ``lat``.
    g
        The right-hand side of the rules table's rows, in row order (``TABLE.g(bounds)``).
    x, x_exact
        The projection :math:`x^\\star` as floats and as exact rationals (paper Eq. 11).
    active_rules
        Rules whose rows are in the certified active set at :math:`x^\\star`.
    status
        ``"ok"``, or ``"projection_failed"`` (then :math:`x^\\star` is the fail-safe full brake).
    note
        Why the projection failed, when it did.
    """

    bounds: Mapping[str, float]
    g: tuple[float, ...]
    x: tuple[float, float]
    x_exact: tuple[Fraction, Fraction]
    active_rules: tuple[str, ...] = ()
    status: str = "ok"
    note: str | None = None


# --------------------------------------------------------------------------------------------
# One record's verdict.


@dataclass(frozen=True, slots=True)
class Mismatch:
    """One reported bound that differs from the reference's by more than tol."""

    rule: str
    bound: str
    candidate: float
    reference: float

    @property
    def difference(self) -> float:
        """Signed difference ``candidate - reference`` of the bound (command units)."""
        return self.candidate - self.reference


@dataclass(frozen=True, slots=True)
class RecordResult:
    """The verdict on one record, with its evidence.

    Attributes
    ----------
    line
        Line (JSON Lines) or row (Parquet) number; the position in the input for crosscheck.
    cls
        The record's class (the worst that applies, see :mod:`nsguard_ref.oracle`).
    command_class
        ``agree``, ``conservative`` or ``unsafe`` for the command alone (``None`` if invalid).
    rules
        Rules named: the violated rows' rules (unsafe), the rules whose rows the candidate is
        tight on while the reference is not (conservative); mismatched rules are in
        :attr:`mismatches`.
    mismatches
        Every reported bound outside tol of the reference's.
    violation
        How far :math:`x_c` lies outside C: :math:`\\max(0, \\max_i D_i x_c - g_i)`.
    distance
        :math:`\\lVert x_c - x^\\star \\rVert_\\infty`.
    exact
        Whether membership in C was decided in exact rational arithmetic.
    candidate, expected
        :math:`x_c` and :math:`x^\\star` (floats).
    reason, field
        Why an invalid record is invalid, and the offending field.
    replay_from
        The line of the first record of the stretch of the episode that reproduces the
        reference's state at this record (the state before it was empty).
    gap_steps
        Steps missing between the previous record of the episode and this one.
    """

    line: int
    cls: RecordClass
    episode: str | None = None
    step: int | None = None
    command_class: CommandClass | None = None
    rules: tuple[str, ...] = ()
    mismatches: tuple[Mismatch, ...] = ()
    violation: float = 0.0
    distance: float = 0.0
    exact: bool = False
    candidate: tuple[float, float] | None = None
    expected: tuple[float, float] | None = None
    expected_bounds: Mapping[str, float] | None = None
    reference_status: str = "ok"
    reason: str | None = None
    field: str | None = None
    replay_from: int | None = None
    gap_steps: int = 0

    @property
    def mismatched_rules(self) -> tuple[str, ...]:
        """The rules whose reported bound differs from the reference's, de-duplicated, in order."""
        return tuple(dict.fromkeys(m.rule for m in self.mismatches))

    @property
    def named_rules(self) -> tuple[str, ...]:
        """Every rule this verdict names (violated, mismatched, over-enforced), de-duplicated."""
        return tuple(dict.fromkeys((*self.rules, *self.mismatched_rules)))

    def severity(self) -> float:
        """The size of the departure used to rank worst cases within the record's class."""
        if self.cls == "unsafe":
            return self.violation
        if self.cls == "bound_mismatch":
            return max(abs(m.difference) for m in self.mismatches)
        if self.cls == "conservative":
            return self.distance
        return 0.0

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form of the verdict (the fields its class needs, for the JSON report)."""
        d: dict[str, Any] = {
            "line": self.line,
            "class": self.cls,
            "episode": self.episode,
            "step": self.step,
        }
        if self.cls == "invalid":
            d.update(field=self.field, reason=self.reason)
            return d
        d.update(
            command_class=self.command_class,
            rules=list(self.rules),
            mismatches=[
                {"rule": m.rule, "bound": m.bound, "candidate": m.candidate, "reference": m.reference}
                for m in self.mismatches
            ],
            violation=self.violation,
            distance=self.distance,
            exact=self.exact,
            candidate=None if self.candidate is None else {"u": self.candidate[0], "s": self.candidate[1]},
            expected=None if self.expected is None else {"u": self.expected[0], "s": self.expected[1]},
            expected_bounds=None if self.expected_bounds is None else dict(self.expected_bounds),
            reference_status=self.reference_status,
            replay_from=self.replay_from,
        )
        return d


def invalid_result(line: int, exc: TraceError | NsguardError, episode: str | None = None) -> RecordResult:
    """The result for a record that cannot be checked."""
    field_ = getattr(exc, "field", None)
    reason = exc.reason if isinstance(exc, TraceError) else str(exc)
    if isinstance(exc, TraceError):
        reason = f"{exc.reason} (got {short_repr(exc.value)})"
    return RecordResult(line, "invalid", episode=episode, reason=reason, field=field_)


class Classifier:
    """Classify one candidate output against the reference's :class:`Expected`.

    Parameters
    ----------
    table
        The rules table (D and the rule of each row).
    tol
        Agreement tolerance (absolute, command and bound units).
    """

    def __init__(self, table: RulesTable = TABLE, tol: float = DEFAULT_TOL) -> None:
        if not (isinstance(tol, int | float) and math.isfinite(tol) and tol >= 0):
            raise NsguardError(f"tol: must be a finite number >= 0 (got {tol!r})")
        self.table = table
        self.tol = float(tol)
        self.band = max(self.tol, EXACT_BAND_MIN)
        self._D = [(float(r[0]), float(r[1])) for r in table.D]
        self._row_rules = tuple(r.rule for r in table.rows)
        self._bound_rule: dict[str, str] = {}
        for r in table.rows:
            self._bound_rule.setdefault(r.bound, r.rule)

    def rule_of(self, bound: str) -> str:
        """The rule that fills ``bound`` (``coll`` → ``R1``)."""
        return self._bound_rule[bound]

    def classify(
        self,
        line: int,
        scene: Scene,
        output: Command,
        bounds: Mapping[str, float] | None,
        expected: Expected,
        *,
        replay_from: int | None = None,
        gap_steps: int = 0,
    ) -> RecordResult:
        """The verdict on one record (see :mod:`nsguard_ref.oracle` for the classes)."""
        return self.classify_values(
            line,
            scene.episode,
            scene.step,
            output.u,
            output.s,
            bounds,
            expected,
            replay_from=replay_from,
            gap_steps=gap_steps,
        )

    def classify_values(
        self,
        line: int,
        episode: str | None,
        step: int | None,
        u: float,
        s: float,
        bounds: Mapping[str, float] | None,
        expected: Expected,
        *,
        replay_from: int | None = None,
        gap_steps: int = 0,
    ) -> RecordResult:
        """:meth:`classify` on the record's values (episode, step, executed command ``(u, s)``)."""
        tol = self.tol
        xu, xs = expected.x
        distance = max(abs(u - xu), abs(s - xs))
        mismatches: list[Mismatch] = []
        if bounds:
            for name in BOUND_NAMES:
                if name in bounds:
                    cand, ref = bounds[name], expected.bounds[name]
                    if not abs(cand - ref) <= tol:
                        mismatches.append(Mismatch(self._bound_rule[name], name, cand, ref))
        g = expected.g
        resid = [d0 * u + d1 * s - gi for (d0, d1), gi in zip(self._D, g, strict=True)]
        margin = max(resid) if resid else -math.inf
        exact = False
        rules: tuple[str, ...] = ()
        command_class: CommandClass
        if distance <= tol:
            command_class = "agree"
        elif margin > self.band:
            command_class = "unsafe"
            rules = self._named(i for i, r in enumerate(resid) if r > 0.0)
        elif margin < -self.band:
            command_class = "conservative"
            rules = self._over_enforced(resid, expected)
        else:
            exact = True
            if is_feasible_exact(self.table.D, g, (u, s)):
                command_class = "conservative"
                rules = self._over_enforced(resid, expected)
            else:
                command_class = "unsafe"
                cu, cs = Fraction(u), Fraction(s)
                rules = self._named(
                    i
                    for i, ((d0, d1), gi) in enumerate(zip(self._D, g, strict=True))
                    if Fraction(d0) * cu + Fraction(d1) * cs > Fraction(gi)
                )
        if command_class == "unsafe":
            cls: RecordClass = "unsafe"
        elif mismatches:
            cls = "bound_mismatch"
        else:
            cls = command_class
        return RecordResult(
            line=line,
            cls=cls,
            episode=episode,
            step=step,
            command_class=command_class,
            rules=rules,
            mismatches=tuple(mismatches),
            violation=max(0.0, margin),
            distance=distance,
            exact=exact,
            candidate=(u, s),
            expected=expected.x,
            expected_bounds=expected.bounds,
            reference_status=expected.status,
            replay_from=replay_from,
            gap_steps=gap_steps,
        )

    def fragile(
        self, r: RecordResult, bounds: Mapping[str, float] | None, expected: Expected, margin: float
    ) -> bool:
        """Could moving the reference's numbers by ``margin`` change this verdict?

        True when the distance to x*, a bound difference, the largest residual or (for the rules
        named) any residual lies within ``margin`` of the threshold it is compared with, or when
        the verdict was decided exactly (exact decisions must use the reference's own g).
        """
        tol = self.tol
        if r.exact or abs(r.distance - tol) <= margin:
            return True
        if bounds:
            for name, cand in bounds.items():
                if abs(abs(cand - expected.bounds[name]) - tol) <= margin:
                    return True
        if r.command_class == "agree" or r.candidate is None:
            return False
        u, s = r.candidate
        resid = [d0 * u + d1 * s - gi for (d0, d1), gi in zip(self._D, expected.g, strict=True)]
        top = max(resid) if resid else -math.inf
        if abs(top - self.band) <= margin or abs(top + self.band) <= margin:
            return True
        if r.command_class == "unsafe":
            return any(abs(x) <= margin for x in resid)
        xu, xs = expected.x
        at_ref = [d0 * xu + d1 * xs - gi for (d0, d1), gi in zip(self._D, expected.g, strict=True)]
        return any(abs(abs(x) - tol) <= margin for x in (*resid, *at_ref))

    def _named(self, rows: Iterable[int]) -> tuple[str, ...]:
        return tuple(dict.fromkeys(self._row_rules[i] for i in rows))

    def _over_enforced(self, resid: Sequence[float], expected: Expected) -> tuple[str, ...]:
        # Rows the candidate sits on (within tol) although the reference's x* does not.
        xu, xs = expected.x
        at_ref = [d0 * xu + d1 * xs - gi for (d0, d1), gi in zip(self._D, expected.g, strict=True)]
        return self._named(
            i for i, r in enumerate(resid) if abs(r) <= self.tol and not abs(at_ref[i]) <= self.tol
        )
