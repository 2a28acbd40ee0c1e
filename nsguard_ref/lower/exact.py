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

from collections.abc import Mapping
from fractions import Fraction

import sympy as sp

from nsguard_ref.lower import enclosure as E
from nsguard_ref.lower.enclosure import (
    MAX_BITS,
    ExactLoweringError,
    Interval,
    Value,
    float_at_most,
)

__all__ = ["MAX_BITS", "ExactLoweringError", "Interval", "at_most", "enclose", "float_at_most"]

_START_BITS = E.START_BITS

_OPS: dict[type, str] = {
    sp.GreaterThan: "ge",
    sp.LessThan: "le",
    sp.StrictGreaterThan: "gt",
    sp.StrictLessThan: "lt",
    sp.Equality: "eq",
    sp.Unequality: "ne",
}
"""The comparison of each sympy relational, by :func:`nsguard_ref.lower.enclosure.compare`'s name."""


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
            return E.add(*[self.num(a) for a in e.args])
        if e.is_Mul:
            return E.mul(*[self.num(a) for a in e.args])
        if e.is_Pow:
            return self._pow(e)
        if isinstance(e, sp.Min):
            return E.vmin(*[self.num(a) for a in e.args])
        if isinstance(e, sp.Max):
            return E.vmax(*[self.num(a) for a in e.args])
        if isinstance(e, sp.Abs):
            return E.vabs(self.num(e.args[0]))
        if isinstance(e, sp.Piecewise):
            for expr, cond in e.args:
                if self.truth(cond):
                    return self.num(expr)
            raise ExactLoweringError(f"no branch of {e} applies")
        if isinstance(e, sp.core.relational.Relational):
            op = _OPS.get(type(e))
            if op is None:  # pragma: no cover - every relational class is listed in _OPS
                raise ExactLoweringError(f"unsupported comparison {type(e).__name__}")
            return E.compare(op, self.num(e.lhs), self.num(e.rhs))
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
            return E.sqrt(self.num(base), self.bits)
        if exp == -sp.S.Half:
            return E.reciprocal(E.sqrt(self.num(base), self.bits))
        if exp.is_Integer:
            return E.power(self.num(base), int(exp))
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
    except E.Undecided as exc:
        raise ExactLoweringError(f"undecided at {bits} bits: {expr}") from exc
    return Interval(E.lo(v), E.hi(v))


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
    return E.at_most(lambda bits: _Evaluator(env, bits).num(expr), c, str(expr))
