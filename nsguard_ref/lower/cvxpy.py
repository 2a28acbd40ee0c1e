"""sympy → cvxpy: linear relations in the command become constraint objects.

A relation ``lhs <= rhs`` that is affine in the decision variables (u, s) and in the bound symbols
becomes a cvxpy constraint over a ``cp.Variable`` and ``cp.Parameter`` objects, so a problem built
once is re-solved with new bounds each step (DPP). The same coefficient walk yields the numeric
row of D, so D and the constraints cannot drift apart.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
import sympy as sp

from nsguard_ref.errors import LoweringError

if TYPE_CHECKING:
    import cvxpy as cp


def affine_coefficients(expr: sp.Expr, variables: Sequence[sp.Symbol]) -> tuple[list[float], sp.Expr]:
    """Split ``expr`` into ``c · x + rest`` with constant ``c`` (floats) and ``rest`` free of x.

    Raises
    ------
    LoweringError
        If ``expr`` is not affine in ``variables``.
    """
    expr = sp.expand(expr)
    coeffs: list[float] = []
    rest = expr
    for var in variables:
        c = sp.diff(expr, var)
        if c.free_symbols:
            raise LoweringError(f"{expr} is not affine in {list(variables)} (d/d{var} = {c})")
        coeffs.append(float(c))
        rest = rest - c * var
    rest = sp.expand(rest)
    if rest.free_symbols & set(variables):
        raise LoweringError(f"{expr} is not affine in {list(variables)}")
    return coeffs, rest


def row_of(relation: sp.Rel, variables: Sequence[sp.Symbol]) -> tuple[list[float], sp.Expr]:
    """Normalise ``lhs <= rhs`` to ``D_i · x <= g_i``; return ``(D_i, g_i)``."""
    if not isinstance(relation, sp.LessThan):
        raise LoweringError(f"expected a '<=' relation, got {relation}")
    coeffs, rest = affine_coefficients(relation.lhs - relation.rhs, variables)
    return coeffs, sp.expand(-rest)


def to_cvxpy(expr: sp.Expr, env: Mapping[sp.Symbol, cp.Expression | float]) -> Any:
    """Lower an affine sympy expression to a cvxpy expression over ``env``."""
    import cvxpy as cp  # only the cvxpy backend needs it; D and g are read without

    expr = sp.sympify(expr)
    if isinstance(expr, sp.Symbol):
        if expr not in env:
            raise LoweringError(f"symbol {expr} has no cvxpy object in the environment")
        return env[expr]
    if isinstance(expr, sp.Number):
        return cp.Constant(float(expr))
    if isinstance(expr, sp.Add):
        out = to_cvxpy(expr.args[0], env)
        for a in expr.args[1:]:
            out = out + to_cvxpy(a, env)
        return out
    if isinstance(expr, sp.Mul):
        consts = [a for a in expr.args if isinstance(a, sp.Number)]
        others = [a for a in expr.args if not isinstance(a, sp.Number)]
        if len(others) != 1:
            raise LoweringError(f"{expr} is not affine (product of {len(others)} non-constants)")
        return float(sp.Mul(*consts)) * to_cvxpy(others[0], env)
    raise LoweringError(f"no cvxpy lowering for {type(expr).__name__}: {expr}")


def constraints(
    relations: Sequence[sp.Rel], env: Mapping[sp.Symbol, cp.Expression | float]
) -> list[cp.Constraint]:
    """cvxpy constraints ``lhs <= rhs`` for each sympy relation."""
    out: list[cp.Constraint] = []
    for rel in relations:
        if not isinstance(rel, sp.LessThan):
            raise LoweringError(f"expected a '<=' relation, got {rel}")
        out.append(to_cvxpy(rel.lhs, env) <= to_cvxpy(rel.rhs, env))
    return out


def matrix(relations: Sequence[sp.Rel], variables: Sequence[sp.Symbol]) -> tuple[np.ndarray, list[sp.Expr]]:
    """The numeric D and the right-hand sides g of a list of relations."""
    rows, rhs = zip(*(row_of(r, variables) for r in relations), strict=True) if relations else ((), ())
    return np.array(rows, dtype=np.float64).reshape(len(relations), len(variables)), list(rhs)
