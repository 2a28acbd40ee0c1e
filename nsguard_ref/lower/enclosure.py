r"""Exact rationals and enclosures of square roots: the arithmetic of the inward rounding, sympy-free.

:mod:`nsguard_ref.lower.exact` evaluates a stage's sympy expression with these operations (a tree
walk, for any expression); the checked-in code of :mod:`nsguard_ref.generated` calls them directly
(one straight-line function per inward stage, printed from the same expression by
:mod:`nsguard_ref.lower.python`), so the runtime rounds inward without importing sympy. The method
is described in :mod:`nsguard_ref.lower.exact`: every float is a dyadic rational, every operation
but the square root is exact in :class:`fractions.Fraction`, a square root is enclosed by integer
square roots to ``bits`` bits, and a comparison the enclosure cannot decide raises
:class:`Undecided` so that the caller retries with more bits.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

from nsguard_ref.errors import LoweringError

__all__ = [
    "MAX_BITS",
    "START_BITS",
    "ExactLoweringError",
    "Interval",
    "Undecided",
    "Value",
    "add",
    "at_most",
    "compare",
    "float_at_most",
    "hi",
    "lo",
    "mul",
    "no_branch",
    "power",
    "reciprocal",
    "sqrt",
    "vabs",
    "vmax",
    "vmin",
]

MAX_BITS = 4096
"""Most bits of a square root's enclosure tried before giving up (:class:`ExactLoweringError`)."""

START_BITS = 64
"""Bits of the first attempt."""


class ExactLoweringError(LoweringError, ValueError):
    """The expression holds an operation this lowering does not evaluate, or cannot be decided.

    A :class:`~nsguard_ref.errors.LoweringError` (so a project error), and a :class:`ValueError`
    as it always was for the callers that catch that."""


class Undecided(Exception):
    """The enclosure is too wide to decide a comparison; retry with more bits.

    Not a project error: a signal inside this lowering, always caught by its retry loop
    (:func:`at_most`; :func:`nsguard_ref.lower.exact.enclose` turns it into an
    :class:`ExactLoweringError`), never raised to a caller."""


@dataclass(frozen=True)
class Interval:
    """A closed interval of rationals ``lo <= value <= hi`` (a point when ``lo == hi``)."""

    lo: Fraction
    hi: Fraction


Value = Fraction | Interval
"""An exact rational, or an enclosure once a square root is involved."""


def lo(v: Value) -> Fraction:
    """The lower end of ``v`` (``v`` itself for a rational)."""
    return v if isinstance(v, Fraction) else v.lo


def hi(v: Value) -> Fraction:
    """The upper end of ``v``."""
    return v if isinstance(v, Fraction) else v.hi


def add(*vs: Value) -> Value:
    """The sum, left to right."""
    acc = vs[0]
    for b in vs[1:]:
        if isinstance(acc, Fraction) and isinstance(b, Fraction):
            acc = acc + b
        else:
            acc = Interval(lo(acc) + lo(b), hi(acc) + hi(b))
    return acc


def _mul2(a: Value, b: Value) -> Value:
    if isinstance(a, Fraction) and isinstance(b, Fraction):
        return a * b
    ps = (lo(a) * lo(b), lo(a) * hi(b), hi(a) * lo(b), hi(a) * hi(b))
    return Interval(min(ps), max(ps))


def mul(*vs: Value) -> Value:
    """The product, left to right."""
    acc = vs[0]
    for b in vs[1:]:
        acc = _mul2(acc, b)
    return acc


def reciprocal(v: Value) -> Value:
    """``1 / v``; :class:`Undecided` when an enclosure holds 0."""
    if isinstance(v, Fraction):
        if v == 0:
            raise ExactLoweringError("division by zero")
        return 1 / v
    if v.lo <= 0 <= v.hi:
        raise Undecided
    return Interval(1 / v.hi, 1 / v.lo)


def _sqrt_bounds(q: Fraction, bits: int) -> tuple[Fraction, Fraction]:
    p, r = q.numerator, q.denominator
    n = p * r
    root = math.isqrt(n)
    if root * root == n:
        return Fraction(root, r), Fraction(root, r)
    scaled = math.isqrt(n << (2 * bits))
    den = r << bits
    return Fraction(scaled, den), Fraction(scaled + 1, den)


def sqrt(v: Value, bits: int) -> Value:
    """An enclosure of ``sqrt(v)`` to ``bits`` bits (exact when ``v`` is a rational square)."""
    low, high = lo(v), hi(v)
    if high < 0:
        raise ExactLoweringError(f"square root of a negative number ({float(high)!r})")
    if low < 0:
        raise Undecided
    a, b = _sqrt_bounds(low, bits)
    if low == high and a == b:
        return a
    return Interval(a, _sqrt_bounds(high, bits)[1] if high != low else b)


def power(b: Value, exp: int) -> Value:
    """``b ** exp`` for an integer ``exp`` (an even power of an interval around 0 starts at 0)."""
    k = abs(exp)
    acc: Value
    if isinstance(b, Fraction):
        acc = b**k
    elif k % 2 == 0 and b.lo < 0 < b.hi:
        acc = Interval(Fraction(0), max(-b.lo, b.hi) ** k)
    else:
        acc = Fraction(1)
        for _ in range(k):
            acc = _mul2(acc, b)
    return reciprocal(acc) if exp < 0 else acc


def vmin(*vs: Value) -> Value:
    """The minimum (of the ends, for enclosures)."""
    if all(isinstance(v, Fraction) for v in vs):
        return min(vs)  # type: ignore[type-var]
    return Interval(min(lo(v) for v in vs), min(hi(v) for v in vs))


def vmax(*vs: Value) -> Value:
    """The maximum (of the ends, for enclosures)."""
    if all(isinstance(v, Fraction) for v in vs):
        return max(vs)  # type: ignore[type-var]
    return Interval(max(lo(v) for v in vs), max(hi(v) for v in vs))


def vabs(v: Value) -> Value:
    """``|v|``."""
    if isinstance(v, Fraction):
        return abs(v)
    if v.lo >= 0:
        return v
    if v.hi <= 0:
        return Interval(-v.hi, -v.lo)
    return Interval(Fraction(0), max(-v.lo, v.hi))


_EXACT: dict[str, Callable[[Fraction, Fraction], bool]] = {
    "ge": lambda a, b: a >= b,
    "le": lambda a, b: a <= b,
    "gt": lambda a, b: a > b,
    "lt": lambda a, b: a < b,
    "eq": lambda a, b: a == b,
    "ne": lambda a, b: a != b,
}


def compare(op: str, a: Value, b: Value) -> bool:
    """``a op b`` (``op`` one of ``ge le gt lt eq ne``); :class:`Undecided` if the enclosures overlap."""
    if isinstance(a, Fraction) and isinstance(b, Fraction):
        return _EXACT[op](a, b)
    if op in ("ge", "le"):
        big, small = (a, b) if op == "ge" else (b, a)
        if lo(big) >= hi(small):
            return True
        if hi(big) < lo(small):
            return False
    elif op in ("gt", "lt"):
        big, small = (a, b) if op == "gt" else (b, a)
        if lo(big) > hi(small):
            return True
        if hi(big) <= lo(small):
            return False
    elif op in ("eq", "ne"):
        if hi(a) < lo(b) or hi(b) < lo(a):
            return op == "ne"
    else:
        raise ExactLoweringError(f"unsupported comparison {op!r}")
    raise Undecided


def no_branch(what: str) -> Any:
    """Raise: no branch of a piecewise definition applies."""
    raise ExactLoweringError(f"no branch of {what} applies")


def float_at_most(q: Fraction) -> float:
    """The largest float ``<= q``."""
    f = float(q)
    return f if Fraction(f) <= q else math.nextafter(f, -math.inf)


def at_most(evaluate: Callable[[int], Value], c: float, what: str = "the expression") -> float:
    r"""``c`` if ``c <= e`` exactly, else the largest float ``<= e``, where ``evaluate(bits)`` encloses ``e``.

    ``evaluate`` is retried with four times the bits while it raises :class:`Undecided` or its
    enclosure cannot decide the answer, up to :data:`MAX_BITS`.

    Raises
    ------
    ExactLoweringError
        If the expression cannot be evaluated, or not decided within :data:`MAX_BITS` bits.
    """
    fc = Fraction(c)
    bits = START_BITS
    while bits <= MAX_BITS:
        try:
            v = evaluate(bits)
        except Undecided:
            bits *= 4
            continue
        if fc <= lo(v):
            return c
        below = float_at_most(lo(v))
        if float_at_most(hi(v)) == below:
            return below
        bits *= 4
    raise ExactLoweringError(f"could not decide {what} against {c!r} within {MAX_BITS} bits")
