"""sympy → z3: real-arithmetic terms for the proof obligations.

Square roots become fresh variables ``r`` with the side conditions ``r >= 0`` and ``r*r == X``
(products of square roots are merged into one, ``sqrt(a)*sqrt(b) = sqrt(a*b)`` for ``a, b >= 0``);
``Min``/``Max``/``Piecewise``/``Abs`` become ``If``. Numbers are converted exactly (a float is a
dyadic rational). A construct the lowering does not know is an error, never an approximation.
"""

from __future__ import annotations

from collections.abc import Mapping
from fractions import Fraction

import sympy as sp
import z3

from nsguard_ref.errors import LoweringError

__all__ = ["LoweringError", "to_z3", "to_z3_bool"]  # LoweringError: re-exported from nsguard_ref.errors


def _num(value: sp.Expr) -> z3.ArithRef:
    if isinstance(value, sp.Integer):
        return z3.RealVal(int(value))
    if isinstance(value, sp.Rational):
        return z3.Q(int(value.p), int(value.q))
    if isinstance(value, sp.Float):
        f = Fraction(float(value))
        return z3.Q(f.numerator, f.denominator)
    raise LoweringError(f"not a number: {value!r}")


class Z3Lowering:
    """Translate sympy expressions over an environment of z3 terms.

    Parameters
    ----------
    env
        Maps each free sympy symbol to a z3 arithmetic term (a ``z3.Real`` or a value).
    prefix
        Name prefix of the auxiliary square-root variables.

    Attributes
    ----------
    side
        Side conditions defining the auxiliary variables; conjoin them with any goal or
        assumption that uses the terms.
    """

    def __init__(self, env: Mapping[sp.Symbol, z3.ExprRef], prefix: str = "sqrt") -> None:
        self.env = dict(env)
        self.prefix = prefix
        self.side: list[z3.BoolRef] = []
        self._roots: dict[sp.Expr, z3.ArithRef] = {}

    # -- public -----------------------------------------------------------------------------
    def term(self, expr: sp.Basic) -> z3.ArithRef:
        """The z3 arithmetic term of ``expr``."""
        return self._t(sp.sympify(expr))

    def boolean(self, expr: sp.Basic) -> z3.BoolRef:
        """The z3 formula of a sympy relational or boolean expression."""
        return self._b(sp.sympify(expr))

    # -- internals --------------------------------------------------------------------------
    def _sqrt(self, radicand: sp.Expr) -> z3.ArithRef:
        radicand = sp.expand(radicand)
        if radicand in self._roots:
            return self._roots[radicand]
        r = z3.Real(f"{self.prefix}_{len(self._roots)}")
        x = self._t(radicand)
        self.side.extend([r >= 0, r * r == x])
        self._roots[radicand] = r
        return r

    def _t(self, e: sp.Expr) -> z3.ArithRef:
        if isinstance(e, sp.Symbol):
            term = self.env.get(e)
            if not isinstance(term, z3.ArithRef):
                raise LoweringError(f"symbol {e} has no z3 term in the environment (or is a condition)")
            return term
        if isinstance(e, sp.Number):
            return _num(e)
        if isinstance(e, sp.Add):
            terms = [self._t(a) for a in e.args]
            out = terms[0]
            for t in terms[1:]:
                out = out + t
            return out
        if isinstance(e, sp.Mul):
            return self._mul(e)
        if isinstance(e, sp.Pow):
            return self._pow(e.base, e.exp)
        if isinstance(e, sp.Max | sp.Min):
            args = [self._t(a) for a in e.args]
            out = args[0]
            for a in args[1:]:
                out = z3.If(a > out, a, out) if isinstance(e, sp.Max) else z3.If(a < out, a, out)
            return out
        if isinstance(e, sp.Abs):
            a = self._t(e.args[0])
            return z3.If(a >= 0, a, -a)
        if isinstance(e, sp.Piecewise):
            return self._piecewise(list(e.args))
        raise LoweringError(f"no z3 lowering for {type(e).__name__}: {e}")

    def _mul(self, e: sp.Mul) -> z3.ArithRef:
        radicands: list[sp.Expr] = []
        inv_radicands: list[sp.Expr] = []
        rest: list[z3.ArithRef] = []
        for f in e.args:
            if isinstance(f, sp.Pow) and f.exp == sp.Rational(1, 2):
                radicands.append(f.base)
            elif isinstance(f, sp.Pow) and f.exp == sp.Rational(-1, 2):
                inv_radicands.append(f.base)
            else:
                rest.append(self._t(f))
        if radicands:  # sqrt(a)*sqrt(b) = sqrt(a*b), all radicands >= 0 by the side conditions
            rest.append(self._sqrt(sp.Mul(*radicands)))
        if inv_radicands:
            rest.append(1 / self._sqrt(sp.Mul(*inv_radicands)))
        out = rest[0]
        for t in rest[1:]:
            out = out * t
        return out

    def _pow(self, base: sp.Expr, exp: sp.Expr) -> z3.ArithRef:
        if exp == sp.Rational(1, 2):
            return self._sqrt(base)
        if exp == sp.Rational(-1, 2):
            return 1 / self._sqrt(base)
        if isinstance(exp, sp.Integer):
            n = int(exp)
            b = self._t(base)
            if n == 0:
                return z3.RealVal(1)
            out = b
            for _ in range(abs(n) - 1):
                out = out * b
            return out if n > 0 else 1 / out
        if isinstance(exp, sp.Rational) and exp.q == 2:
            return self._pow(sp.sqrt(base), sp.Integer(exp.p))
        raise LoweringError(f"no z3 lowering for the power {base}**{exp}")

    def _piecewise(self, pieces: list[tuple[sp.Expr, sp.Basic]]) -> z3.ArithRef:
        value, cond = pieces[0]
        if cond == sp.true or len(pieces) == 1:
            if cond != sp.true:
                raise LoweringError("Piecewise without an otherwise branch")
            return self._t(value)
        return z3.If(self._b(cond), self._t(value), self._piecewise(pieces[1:]))

    def _b(self, e: sp.Basic) -> z3.BoolRef:
        if isinstance(e, sp.Symbol):  # a named condition (a composition's condition stage)
            term = self.env.get(e)
            if not isinstance(term, z3.BoolRef):
                raise LoweringError(f"condition {e} has no z3 truth value in the environment")
            return term
        if e == sp.true:
            return z3.BoolVal(True)
        if e == sp.false:
            return z3.BoolVal(False)
        if isinstance(e, sp.And):
            return z3.And(*[self._b(a) for a in e.args])
        if isinstance(e, sp.Or):
            return z3.Or(*[self._b(a) for a in e.args])
        if isinstance(e, sp.Not):
            return z3.Not(self._b(e.args[0]))
        if isinstance(e, sp.ITE):  # sympy folds a relation over a Piecewise into one
            cond, then, other = (self._b(a) for a in e.args)
            return z3.If(cond, then, other)
        if isinstance(e, sp.Rel):
            lhs, rhs = self._t(e.lhs), self._t(e.rhs)
            if isinstance(e, sp.GreaterThan):
                return lhs >= rhs
            if isinstance(e, sp.StrictGreaterThan):
                return lhs > rhs
            if isinstance(e, sp.LessThan):
                return lhs <= rhs
            if isinstance(e, sp.StrictLessThan):
                return lhs < rhs
            if isinstance(e, sp.Equality):
                return lhs == rhs
            if isinstance(e, sp.Unequality):
                return lhs != rhs
        raise LoweringError(f"no z3 lowering for the condition {e}")


def to_z3(
    expr: sp.Basic, env: Mapping[sp.Symbol, z3.ExprRef], prefix: str = "sqrt"
) -> tuple[z3.ArithRef, list[z3.BoolRef]]:
    """Lower ``expr``; return the term and the side conditions its square roots need."""
    low = Z3Lowering(env, prefix)
    return low.term(expr), low.side


def to_z3_bool(
    expr: sp.Basic, env: Mapping[sp.Symbol, z3.ExprRef], prefix: str = "sqrt"
) -> tuple[z3.BoolRef, list[z3.BoolRef]]:
    """Lower the condition ``expr``; return the formula and its square roots' side conditions."""
    low = Z3Lowering(env, prefix)
    return low.boolean(expr), low.side
