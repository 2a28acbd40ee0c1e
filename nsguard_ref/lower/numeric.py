"""sympy → Python/numpy: callable functions generated from the derivations.

Every numeric formula the rules evaluate comes from :func:`lower`, which lambdifies a derivation
result twice: once over Python's :mod:`math` (scalars, fast, for the reference guard step) and once
over numpy (arrays, for the batched fast guard). Parameters are ordinary arguments, so one
compiled function serves every profile.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import sympy as sp

from nsguard_ref.derivations import DERIVATIONS
from nsguard_ref.derivations.base import Quantity


@dataclass(frozen=True)
class Lowered:
    """One derivation result as generated code.

    Attributes
    ----------
    name
        ``"<derivation>.<result>"``, e.g. ``"rss.v_allow"``.
    expr
        The sympy expression it was generated from.
    args
        The argument symbols, in call order.
    scalar
        Python-``math`` function of floats (the reference path).
    vector
        numpy function broadcasting over arrays (the fast path).
    source
        The generated Python source of ``scalar`` (printed in the docs, compared in tests).
    """

    name: str
    expr: sp.Expr
    args: tuple[sp.Symbol, ...]
    scalar: Callable[..., float]
    vector: Callable[..., Any]
    source: str

    def __call__(self, *values: float) -> float:
        return self.scalar(*values)


def _is_root(f: sp.Basic, exponent: sp.Rational) -> bool:
    return isinstance(f, sp.Pow) and f.exp == exponent


def merge_roots(expr: sp.Expr) -> sp.Expr:
    """Rewrite ``sqrt(a)·sqrt(b)`` as ``sqrt(a·b)`` (and likewise for ``1/sqrt``), unevaluated.

    sympy splits the square root of a product of positive symbols into a product of roots; the
    generated code then rounds once per factor (three roots of the factors can land one ulp away
    from the root of their product). Merging back gives the code a port would write, rounded once.
    Valid because every radicand of the derivations is nonnegative on its domain.
    """
    half = sp.S.Half

    def is_product_of_roots(e: sp.Basic) -> bool:
        return isinstance(e, sp.Mul) and (
            sum(_is_root(f, half) for f in e.args) >= 2 or sum(_is_root(f, -half) for f in e.args) >= 2
        )

    def merge(m: sp.Mul) -> sp.Expr:
        rest = [f for f in m.args if not (_is_root(f, half) or _is_root(f, -half))]
        for exponent in (half, -half):
            bases = [f.base for f in m.args if _is_root(f, exponent)]
            if len(bases) >= 2:
                rest.append(sp.Pow(sp.Mul(*bases), exponent, evaluate=False))
            else:
                rest.extend(sp.Pow(b, exponent) for b in bases)
        return sp.Mul(*rest, evaluate=False)

    out: sp.Expr = expr.replace(is_product_of_roots, merge)
    return out


def _vector(expr: sp.Expr, args: Sequence[sp.Symbol]) -> Callable[..., Any]:
    fn = sp.lambdify(args, expr, modules="numpy")

    def call(*values: Any) -> Any:
        # np.select evaluates every Piecewise branch; the unselected one may divide by zero
        # (the v -> 0 branch of s_max). The selected value is unaffected.
        with np.errstate(divide="ignore", invalid="ignore"):
            out = fn(*values)
        return np.asarray(out, dtype=np.float64) + np.zeros(
            np.broadcast_shapes(*(np.shape(v) for v in values))
        )

    return call


@functools.cache
def lower_expr(name: str, expr: sp.Expr, args: tuple[sp.Symbol, ...]) -> Lowered:
    """Lambdify ``expr`` over ``args`` into a :class:`Lowered` pair of functions."""
    missing = expr.free_symbols - set(args)
    if missing:
        raise ValueError(f"{name}: free symbols {sorted(map(str, missing))} are not arguments")
    code = merge_roots(expr)  # no cse: it would re-split the merged roots
    raw = sp.lambdify(args, code, modules="math")

    def scalar(*values: float) -> float:
        return float(raw(*values))  # Min(1, .) may return the int 1

    source = sp.pycode(code, fully_qualified_modules=False)
    return Lowered(name, expr, args, scalar, _vector(code, args), source)


def lower(derivation: str, result: str, args: Sequence[Quantity]) -> Lowered:
    """Lower ``DERIVATIONS[derivation].result(result)`` with the given argument order.

    Parameters
    ----------
    derivation, result
        Which expression, e.g. ``("rss", "v_allow")``.
    args
        The quantities that become the function's positional arguments, in order.
    """
    expr = DERIVATIONS[derivation].result(result)
    return lower_expr(f"{derivation}.{result}", expr, tuple(q.symbol for q in args))
