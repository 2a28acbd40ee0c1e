r"""sympy → exact rationals with enclosed square roots: an upper bound whose float never overshoots.

The rules evaluate their bounds in floating point (:mod:`nsguard_ref.lower.numeric`). For most
stages a rounding error of an ulp either way is harmless, but the ``sampled`` cap
:math:`u_\mathrm{cap}` is the *largest* command that keeps the next period brake-safe: a float one
ulp above the real cap lets the car end the period outside the brake-safe set by a rounding error
(about :math:`10^{-16}` m). A stage marked ``inward``
(:attr:`~nsguard_ref.derivations.compositions.Stage.inward`) is therefore *rounded inward*: its
float value :math:`c` is kept when :math:`c \le e(x)`, the stage's expression evaluated exactly at
the very floats it read; otherwise it becomes the largest float :math:`\le e(x)`, one ulp (or as
many as the float evaluation was off) toward the safe side.

How the exact value is decided. The expressions are built from ``+``, ``*``, integer powers,
square roots, ``Min``, ``Max``, ``Abs`` and ``Piecewise``. Every float is a dyadic rational, so
every operation but the square root is exact in :class:`fractions.Fraction`; a square root of a
rational is enclosed by integer square roots, :math:`\lfloor\sqrt{p r\,4^k}\rfloor / (r\,2^k)
\le \sqrt{p/r} \le (\lfloor\sqrt{p r\,4^k}\rfloor + 1)/(r\,2^k)` (exact when :math:`p r` is a
square), and the enclosure is carried through the rest by interval arithmetic. A comparison
(a ``Piecewise`` condition) that the enclosure cannot decide, or a float that falls inside it, is
retried with more bits :math:`k`; the answer is therefore exact — never a float comparison.

This is a lowering: it evaluates the stage's own sympy expression (the one the math, numpy, C and
z3 lowerings are generated from) and holds no formula of its own.

Examples
--------
:math:`\sqrt 2` rounds to the float ``1.4142135623730951``, which is above :math:`\sqrt 2`; the
inward float is the one below it:

>>> import math, sympy as sp
>>> x = sp.Symbol("x", real=True)
>>> at_most(sp.sqrt(x), {x: 2.0}, math.sqrt(2.0)) == math.nextafter(math.sqrt(2.0), 0.0)
True
>>> at_most(sp.sqrt(x), {x: 4.0}, 2.0)  # exact: kept
2.0
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from fractions import Fraction

import sympy as sp

__all__ = ["MAX_BITS", "ExactLoweringError", "at_most", "enclose", "float_at_most"]

MAX_BITS = 4096
"""Most bits of a square root's enclosure tried before giving up (:class:`ExactLoweringError`)."""

_START_BITS = 64


class ExactLoweringError(ValueError):
    """The expression holds an operation this lowering does not evaluate, or cannot be decided."""


class _Undecided(Exception):
    """The enclosure is too wide to decide a comparison; retry with more bits."""


@dataclass(frozen=True)
class Interval:
    """A closed interval of rationals ``lo <= value <= hi`` (a point when ``lo == hi``)."""

    lo: Fraction
    hi: Fraction


Value = Fraction | Interval
"""An exact rational, or an enclosure once a square root is involved."""


def _lo(v: Value) -> Fraction:
    return v if isinstance(v, Fraction) else v.lo


def _hi(v: Value) -> Fraction:
    return v if isinstance(v, Fraction) else v.hi


def _add(a: Value, b: Value) -> Value:
    if isinstance(a, Fraction) and isinstance(b, Fraction):
        return a + b
    return Interval(_lo(a) + _lo(b), _hi(a) + _hi(b))


def _mul(a: Value, b: Value) -> Value:
    if isinstance(a, Fraction) and isinstance(b, Fraction):
        return a * b
    ps = (_lo(a) * _lo(b), _lo(a) * _hi(b), _hi(a) * _lo(b), _hi(a) * _hi(b))
    return Interval(min(ps), max(ps))


def _reciprocal(v: Value) -> Value:
    if isinstance(v, Fraction):
        if v == 0:
            raise ExactLoweringError("division by zero")
        return 1 / v
    if v.lo <= 0 <= v.hi:
        raise _Undecided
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


def _sqrt(v: Value, bits: int) -> Value:
    lo, hi = _lo(v), _hi(v)
    if hi < 0:
        raise ExactLoweringError(f"square root of a negative number ({float(hi)!r})")
    if lo < 0:
        raise _Undecided
    a, b = _sqrt_bounds(lo, bits)
    if lo == hi and a == b:
        return a
    return Interval(a, _sqrt_bounds(hi, bits)[1] if hi != lo else b)


def _compare(op: type, a: Value, b: Value) -> bool:
    if isinstance(a, Fraction) and isinstance(b, Fraction):
        return bool(op(a, b))
    if op is sp.GreaterThan or op is sp.LessThan:
        big, small = (a, b) if op is sp.GreaterThan else (b, a)
        if _lo(big) >= _hi(small):
            return True
        if _hi(big) < _lo(small):
            return False
    elif op is sp.StrictGreaterThan or op is sp.StrictLessThan:
        big, small = (a, b) if op is sp.StrictGreaterThan else (b, a)
        if _lo(big) > _hi(small):
            return True
        if _hi(big) <= _lo(small):
            return False
    elif op is sp.Equality or op is sp.Unequality:
        if _hi(a) < _lo(b) or _hi(b) < _lo(a):
            return op is sp.Unequality
    else:  # pragma: no cover - every relational class is listed above
        raise ExactLoweringError(f"unsupported comparison {op.__name__}")
    raise _Undecided


_COMPARE = {
    sp.GreaterThan: lambda a, b: a >= b,
    sp.LessThan: lambda a, b: a <= b,
    sp.StrictGreaterThan: lambda a, b: a > b,
    sp.StrictLessThan: lambda a, b: a < b,
    sp.Equality: lambda a, b: a == b,
    sp.Unequality: lambda a, b: a != b,
}


class _Evaluator:
    def __init__(self, env: Mapping[sp.Symbol, Fraction], bits: int) -> None:
        self.env = env
        self.bits = bits
        self.memo: dict[sp.Basic, Value | bool] = {}

    def num(self, e: sp.Basic) -> Value:
        v = self.value(e)
        if isinstance(v, bool):
            raise ExactLoweringError(f"expected a number, got the truth value {e}")
        return v

    def truth(self, e: sp.Basic) -> bool:
        v = self.value(e)
        if not isinstance(v, bool):
            raise ExactLoweringError(f"expected a truth value, got the number {e}")
        return v

    def value(self, e: sp.Basic) -> Value | bool:
        if e.is_Symbol:
            if e not in self.env:
                raise ExactLoweringError(f"symbol {e} has no value")
            return self.env[e]
        if e.is_Rational:
            return Fraction(int(e.p), int(e.q))
        hit = self.memo.get(e)
        if hit is not None:
            return hit
        out = self._value(e)
        self.memo[e] = out
        return out

    def _value(self, e: sp.Basic) -> Value | bool:
        if e is sp.true or e is sp.false:
            return bool(e)
        if e.is_Add:
            acc = self.num(e.args[0])
            for a in e.args[1:]:
                acc = _add(acc, self.num(a))
            return acc
        if e.is_Mul:
            acc = self.num(e.args[0])
            for a in e.args[1:]:
                acc = _mul(acc, self.num(a))
            return acc
        if e.is_Pow:
            return self._pow(e)
        if isinstance(e, sp.Min | sp.Max):
            vals = [self.num(a) for a in e.args]
            pick = min if isinstance(e, sp.Min) else max
            if all(isinstance(v, Fraction) for v in vals):
                return pick(vals)  # type: ignore[type-var]
            return Interval(pick(_lo(v) for v in vals), pick(_hi(v) for v in vals))
        if isinstance(e, sp.Abs):
            v = self.num(e.args[0])
            if isinstance(v, Fraction):
                return abs(v)
            if v.lo >= 0:
                return v
            if v.hi <= 0:
                return Interval(-v.hi, -v.lo)
            return Interval(Fraction(0), max(-v.lo, v.hi))
        if isinstance(e, sp.Piecewise):
            for expr, cond in e.args:
                if self.truth(cond):
                    return self.num(expr)
            raise ExactLoweringError(f"no branch of {e} applies")
        if isinstance(e, sp.core.relational.Relational):
            a, b = self.num(e.lhs), self.num(e.rhs)
            if isinstance(a, Fraction) and isinstance(b, Fraction):
                return bool(_COMPARE[type(e)](a, b))
            return _compare(type(e), a, b)
        if isinstance(e, sp.And):
            return all(self.truth(a) for a in e.args)
        if isinstance(e, sp.Or):
            return any(self.truth(a) for a in e.args)
        if isinstance(e, sp.Not):
            return not self.truth(e.args[0])
        raise ExactLoweringError(f"the exact lowering does not evaluate {type(e).__name__} ({e})")

    def _pow(self, e: sp.Basic) -> Value:
        base, exp = e.args
        if exp == sp.S.Half:
            return _sqrt(self.num(base), self.bits)
        if exp == -sp.S.Half:
            return _reciprocal(_sqrt(self.num(base), self.bits))
        if exp.is_Integer:
            b = self.num(base)
            k = abs(int(exp))
            acc: Value
            if isinstance(b, Fraction):
                acc = b**k
            elif k % 2 == 0 and b.lo < 0 < b.hi:  # an even power of an interval around 0
                acc = Interval(Fraction(0), max(-b.lo, b.hi) ** k)
            else:
                acc = Fraction(1)
                for _ in range(k):
                    acc = _mul(acc, b)
            return _reciprocal(acc) if int(exp) < 0 else acc
        raise ExactLoweringError(f"the exact lowering does not evaluate the power {e}")


def enclose(
    expr: sp.Basic, values: Mapping[sp.Symbol, float | Fraction], bits: int = _START_BITS
) -> Interval:
    """An interval holding ``expr`` at ``values`` (floats read exactly), square roots to ``bits`` bits.

    Raises
    ------
    ExactLoweringError
        For an operation the lowering does not evaluate, a missing symbol, or a comparison the
        enclosure at ``bits`` bits cannot decide.
    """
    env = {s: v if isinstance(v, Fraction) else Fraction(v) for s, v in values.items()}
    try:
        v = _Evaluator(env, bits).num(expr)
    except _Undecided as exc:
        raise ExactLoweringError(f"undecided at {bits} bits: {expr}") from exc
    return Interval(_lo(v), _hi(v))


def float_at_most(q: Fraction) -> float:
    """The largest float ``<= q``."""
    f = float(q)
    return f if Fraction(f) <= q else math.nextafter(f, -math.inf)


def at_most(expr: sp.Basic, values: Mapping[sp.Symbol, float | Fraction], c: float) -> float:
    r"""``c`` if ``c <= expr(values)`` exactly, else the largest float ``<= expr(values)``.

    Parameters
    ----------
    expr
        A numeric sympy expression over the symbols of ``values``.
    values
        Every free symbol's value; floats are read as their exact rationals.
    c
        The float evaluation of ``expr`` (or any float estimate of it).

    Returns
    -------
    float
        A float :math:`\le` the exact value, equal to ``c`` whenever ``c`` already is, otherwise
        the float just below (or at) the exact value.

    Raises
    ------
    ExactLoweringError
        If the expression cannot be evaluated, or not decided within :data:`MAX_BITS` bits.
    """
    env = {s: v if isinstance(v, Fraction) else Fraction(v) for s, v in values.items()}
    fc = Fraction(c)
    bits = _START_BITS
    while bits <= MAX_BITS:
        try:
            v = _Evaluator(env, bits).num(expr)
        except _Undecided:
            bits *= 4
            continue
        if fc <= _lo(v):
            return c
        below = float_at_most(_lo(v))
        if float_at_most(_hi(v)) == below:
            return below
        bits *= 4
    raise ExactLoweringError(f"could not decide {expr} against {c!r} within {MAX_BITS} bits")
