"""The rules table (``spec/rules.toml``): which bound limits which command axis (paper Eq. 10).

Each row is a sympy relation such as ``u <= g_coll`` or ``-s <= g_lat``. :data:`TABLE` lowers
them once to the numeric matrix D and to cvxpy constraints; the bound vector g is assembled in
row order from the five rule outputs (paper Eq. 4).
"""

from __future__ import annotations

import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import cvxpy as cp
import numpy as np
import sympy as sp

from nsguard_ref._resources import spec_path
from nsguard_ref.errors import ParamError
from nsguard_ref.lower import cvxpy as lower_cvxpy

BOUND_NAMES: tuple[str, ...] = ("coll", "speed", "red", "ped", "lat")
"""The entries of the bound vector g_act (paper Eq. 4), in order."""

U, S_ = sp.symbols("u s", real=True)
BOUND_SYMBOLS: dict[str, sp.Symbol] = {b: sp.Symbol(f"g_{b}", real=True) for b in BOUND_NAMES}


@dataclass(frozen=True)
class Row:
    """One constraint of the rules table."""

    rule: str
    bound: str
    relation: sp.Rel
    description: str


@dataclass(frozen=True)
class RulesTable:
    """The rows of Eq. 10 and their lowering.

    Attributes
    ----------
    rows
        The relations, in order.
    D
        ``len(rows) x 2`` float matrix, generated from the relations.
    """

    rows: tuple[Row, ...]
    D: np.ndarray
    rhs: tuple[tuple[tuple[tuple[str, float], ...], float], ...]
    """Each row's right-hand side as ``((bound, coefficient), ...), constant``."""

    def g(self, bounds: Mapping[str, float]) -> list[float]:
        """The right-hand side vector for one step's bounds ``{"coll": ..., ...}``."""
        return [const + sum(c * bounds[b] for b, c in terms) for terms, const in self.rhs]

    def cvxpy_constraints(self, x: cp.Variable, g: Mapping[str, cp.Parameter]) -> list[cp.Constraint]:
        """The rows as cvxpy constraints over ``x = [u, s]`` and one Parameter per bound."""
        env: dict[sp.Symbol, cp.Expression | float] = {U: x[0], S_: x[1]}
        env.update({BOUND_SYMBOLS[b]: g[b] for b in BOUND_NAMES})
        return lower_cvxpy.constraints([r.relation for r in self.rows], env)

    def rows_of(self, bound: str) -> tuple[int, ...]:
        """Indices of the rows that use ``bound``."""
        return tuple(i for i, r in enumerate(self.rows) if r.bound == bound)


def load_table(path: str | None = None) -> RulesTable:
    """Parse ``spec/rules.toml`` (or ``path``) into a :class:`RulesTable`."""
    file = spec_path("rules.toml") if path is None else path
    with open(file, "rb") as fh:
        doc = tomllib.load(fh)
    local = {"u": U, "s": S_, **{str(s): s for s in BOUND_SYMBOLS.values()}}
    rows: list[Row] = []
    for i, raw in enumerate(doc.get("row", [])):
        where = f"rules table row {i} ({raw.get('rule', '?')})"
        if raw.get("bound") not in BOUND_NAMES:
            raise ParamError(f"{where}: bound {raw.get('bound')!r} is not one of {BOUND_NAMES}")
        try:
            rel = sp.parse_expr(raw["constraint"], local_dict=local, evaluate=True)
        except (SyntaxError, TypeError, KeyError) as exc:
            raise ParamError(f"{where}: cannot parse constraint {raw.get('constraint')!r}") from exc
        if not isinstance(rel, sp.LessThan):
            raise ParamError(f"{where}: constraint {raw['constraint']!r} is not of the form lhs <= rhs")
        rows.append(Row(raw["rule"], raw["bound"], rel, raw.get("description", "")))
    D, rhs_exprs = lower_cvxpy.matrix([r.relation for r in rows], (U, S_))
    symbols = [BOUND_SYMBOLS[b] for b in BOUND_NAMES]
    rhs = []
    for expr in rhs_exprs:
        coeffs, const = lower_cvxpy.affine_coefficients(expr, symbols)
        if const.free_symbols:
            raise ParamError(f"rules table: right-hand side {expr} uses unknown symbols")
        rhs.append(
            (tuple((b, c) for b, c in zip(BOUND_NAMES, coeffs, strict=True) if c != 0.0), float(const))
        )
    return RulesTable(tuple(rows), D, tuple(rhs))


def is_axis_aligned(D: Sequence[Sequence[float]] | np.ndarray) -> bool:
    """Whether every row of D constrains exactly one axis (then projection = clamp)."""
    arr = np.asarray(D, dtype=np.float64)
    return bool(np.all(np.count_nonzero(arr, axis=1) <= 1))


TABLE: RulesTable = load_table()
