"""The rules table (``spec/rules.toml``): which bound limits which command axis (paper Eq. 10).

Each row is a sympy relation such as ``u <= g_coll`` or ``-s <= g_lat``, lowered to the numeric
matrix D, the right-hand sides and (for the cvxpy backend) cvxpy constraints; the bound vector g is
assembled in row order from the five rule outputs (paper Eq. 4). :data:`TABLE` is the shipped
table as generated code (:mod:`nsguard_ref.generated.rules_table`, written by ``nsguard-ref
codegen`` from :func:`load_table`), so the runtime reads it without sympy; if ``spec/rules.toml``
changed since, :data:`TABLE` is parsed from the file instead, with a warning.
"""

from __future__ import annotations

import functools
import hashlib
import tomllib
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from nsguard_ref._resources import spec_path
from nsguard_ref.errors import ParamError

if TYPE_CHECKING:
    import cvxpy as cp
    import sympy as sp

    U: sp.Symbol
    S_: sp.Symbol
    BOUND_SYMBOLS: dict[str, sp.Symbol]

BOUND_NAMES: tuple[str, ...] = ("coll", "speed", "red", "ped", "lat")
"""The entries of the bound vector g_act (paper Eq. 4), in order."""


@functools.cache
def _symbols() -> dict[str, Any]:
    import sympy as sp

    u, s = sp.symbols("u s", real=True)
    return {"U": u, "S_": s, "BOUND_SYMBOLS": {b: sp.Symbol(f"g_{b}", real=True) for b in BOUND_NAMES}}


def __getattr__(name: str) -> Any:
    # U, S_ and BOUND_SYMBOLS are sympy symbols: made on first use (imports sympy)
    if name in ("U", "S_", "BOUND_SYMBOLS"):
        return _symbols()[name]
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _parse(constraint: str, where: str) -> Any:
    import sympy as sp

    syms = _symbols()
    local = {"u": syms["U"], "s": syms["S_"], **{str(s): s for s in syms["BOUND_SYMBOLS"].values()}}
    try:
        rel = sp.parse_expr(constraint, local_dict=local, evaluate=True)
    except (SyntaxError, TypeError, KeyError) as exc:
        raise ParamError(f"{where}: cannot parse constraint {constraint!r}") from exc
    if not isinstance(rel, sp.LessThan):
        raise ParamError(f"{where}: constraint {constraint!r} is not of the form lhs <= rhs")
    return rel


@functools.cache
def _relation(constraint: str, rule: str) -> Any:
    return _parse(constraint, f"rules table row ({rule})")


@dataclass(frozen=True)
class Row:
    """One constraint of the rules table.

    Attributes
    ----------
    rule, bound
        The rule and the entry of g it reads.
    constraint
        The relation as written, e.g. ``"u <= g_coll"``.
    description
        What it means.
    """

    rule: str
    bound: str
    constraint: str
    description: str

    @property
    def relation(self) -> sp.Rel:
        """The constraint as a sympy relation (imports sympy)."""
        return _relation(self.constraint, self.rule)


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
        """The rows as cvxpy constraints over ``x = [u, s]`` and one Parameter per bound (imports cvxpy)."""
        from nsguard_ref.lower import cvxpy as lower_cvxpy

        syms = _symbols()
        env: dict[Any, Any] = {syms["U"]: x[0], syms["S_"]: x[1]}
        env.update({syms["BOUND_SYMBOLS"][b]: g[b] for b in BOUND_NAMES})
        return lower_cvxpy.constraints([r.relation for r in self.rows], env)

    def rows_of(self, bound: str) -> tuple[int, ...]:
        """Indices of the rows that use ``bound``."""
        return tuple(i for i, r in enumerate(self.rows) if r.bound == bound)


def load_table(path: str | None = None) -> RulesTable:
    """Parse ``spec/rules.toml`` (or ``path``) into a :class:`RulesTable` (imports sympy)."""
    from nsguard_ref.lower import cvxpy as lower_cvxpy

    file = spec_path("rules.toml") if path is None else path
    with open(file, "rb") as fh:
        doc = tomllib.load(fh)
    rows: list[Row] = []
    relations = []
    for i, raw in enumerate(doc.get("row", [])):
        where = f"rules table row {i} ({raw.get('rule', '?')})"
        if raw.get("bound") not in BOUND_NAMES:
            raise ParamError(f"{where}: bound {raw.get('bound')!r} is not one of {BOUND_NAMES}")
        if "constraint" not in raw:
            raise ParamError(f"{where}: cannot parse constraint None")
        relations.append(_parse(raw["constraint"], where))
        rows.append(Row(raw["rule"], raw["bound"], str(raw["constraint"]), raw.get("description", "")))
    syms = _symbols()
    D, rhs_exprs = lower_cvxpy.matrix(relations, (syms["U"], syms["S_"]))
    symbols = [syms["BOUND_SYMBOLS"][b] for b in BOUND_NAMES]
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


def _shipped_table() -> RulesTable:
    """The generated table, or the parsed file when it no longer matches the generated one."""
    from nsguard_ref.generated import rules_table as gen

    path = spec_path("rules.toml")
    if hashlib.sha256(path.read_bytes()).hexdigest() != gen.SOURCE_SHA256:
        warnings.warn(
            f"{path} changed since nsguard_ref/generated/rules_table.py was generated: parsing it "
            "(imports sympy); run `nsguard-ref codegen`",
            stacklevel=2,
        )
        return load_table(str(path))
    rows = tuple(Row(*r) for r in gen.ROWS)
    D = np.array(gen.D, dtype=np.float64).reshape(len(rows), 2)
    return RulesTable(rows, D, gen.RHS)


TABLE: RulesTable = _shipped_table()
