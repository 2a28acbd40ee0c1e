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


def _vector(expr: sp.Expr, args: Sequence[sp.Symbol]) -> Callable[..., Any]:
    fn = sp.lambdify(args, expr, modules="numpy", cse=True)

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
    raw = sp.lambdify(args, expr, modules="math", cse=True)

    def scalar(*values: float) -> float:
        return float(raw(*values))  # Min(1, .) may return the int 1

    source = sp.pycode(expr, fully_qualified_modules=False)
    return Lowered(name, expr, args, scalar, _vector(expr, args), source)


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
