r"""The feasible set and the projection of paper Eqs. 10–11 as z3 terms.

The rows are the runtime's own: :func:`nsguard_ref.projection.augmented_rows` of the rules table
(:data:`nsguard_ref.constraints.TABLE`), the box rows appended, and each row's right-hand side an
affine function of the rule bounds,

.. math::

    A = \begin{bmatrix} D \\ I_2 \\ -I_2 \end{bmatrix}, \qquad
    b = \begin{bmatrix} g \\ \mathbf 1 \end{bmatrix}.

A point :math:`x` with multipliers :math:`\lambda` is *certified* when the certificate predicate
:func:`nsguard_ref.certificate.holds` — the very function the runtime evaluates in rationals —
holds of it, lowered here with ``z3.And`` / ``z3.Or`` (:func:`certified`, :func:`kkt`). Nothing in
this module restates a KKT condition.

What is said *about* a certified point is written independently of the predicate: membership in
:math:`C` (:func:`in_polytope`, :func:`in_box`, :func:`in_set`, :func:`rules_hold`), squared
distances, the clamp. :class:`ProjectionArgument` holds the standard proof that a certified point
is the projection, as definitions and the two lemma statements the catalogue proves on their own:

.. math::

    \lVert y - x_0\rVert^2 - \lVert x - x_0\rVert^2
      = \lVert y - x\rVert^2 + 2\textstyle\sum_i \lambda_i (b_i - A_i y)
        - 2\textstyle\sum_i \lambda_i (b_i - A_i x)
    \quad \text{when } x_0 - x - A^\top\lambda = 0,

and, row by row, :math:`\lambda_i \ge 0 \land A_i y \le b_i \Rightarrow \lambda_i (b_i - A_i y) \ge 0`
and :math:`\lambda_i = 0 \lor A_i x = b_i \Rightarrow \lambda_i (b_i - A_i x) = 0`.

The clamp is the projection's closed form for axis-aligned D: each axis is clamped between the
largest lower and the smallest upper bound its rows imply.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import numpy as np
import sympy as sp
import z3

from nsguard_ref import certificate
from nsguard_ref.constraints import BOUND_NAMES, BOUND_SYMBOLS, S_, TABLE, RulesTable, U, is_axis_aligned
from nsguard_ref.lower.z3 import to_z3_bool
from nsguard_ref.obligations.builder import Builder, ObligationError, exact
from nsguard_ref.projection import augmented_rhs, augmented_rows

Point = tuple[z3.ArithRef, z3.ArithRef]
Coefficient = Any
"""A row coefficient: an exact ``int`` / :class:`~fractions.Fraction` (a given D) or a z3 term."""
Row = tuple[Coefficient, Coefficient]

Z3: certificate.Logic[z3.BoolRef] = certificate.Logic(z3.And, z3.Or)
"""The certificate predicate's connectives in z3."""

BOX: tuple[Row, ...] = augmented_rows(np.zeros((0, 2)))
"""The box rows u <= 1, s <= 1, −u <= 1, −s <= 1 exactly as the runtime appends them."""

GENERAL_ROWS: tuple[int, int] = (len(TABLE.rows), max(8, len(TABLE.rows) + 2))
"""Row counts of D for the general-D obligations: the shipped rules table's, and at least 8."""


def augmented(table: RulesTable = TABLE) -> list[Row]:
    """The rows of A as the runtime certificate reads them: D's rows, then the box rows."""
    return list(augmented_rows(table.D))


def bound_inputs(b: Builder, suffix: str = "") -> dict[str, z3.ArithRef]:
    """One rule bound per entry of g_act as inputs, in the ranges the range obligations prove.

    u-bounds in [−1, 1] (``range.*``), the steering cap in (0, 1] (``r5.cap_range``: it is at
    least s_floor > 0).
    """
    out: dict[str, z3.ArithRef] = {}
    for name in BOUND_NAMES:
        sym = b.scene(f"g_{name}{suffix}", -1.0 if name != "lat" else 0.0, 1.0, strict_low=name == "lat")
        out[name] = b.var(sym)
    return out


def rhs_sym(bounds: Mapping[str, sp.Symbol], table: RulesTable = TABLE) -> list[sp.Expr]:
    """:func:`rhs` as sympy expressions of the bound symbols (for definitions)."""
    out: list[sp.Expr] = []
    for terms, const in table.rhs:
        t: sp.Expr = sp.Rational(const)
        for name, coeff in terms:
            t = t + sp.Rational(coeff) * bounds[name]
        out.append(t)
    return [*out, *(sp.Integer(1) for _ in BOX)]


def rows_sym(table: RulesTable = TABLE) -> list[tuple[sp.Expr, sp.Expr]]:
    """:func:`augmented` as exact sympy numbers."""
    return [(sp.Rational(row[0]), sp.Rational(row[1])) for row in augmented(table)]


def bound_symbols(b: Builder, suffix: str = "") -> dict[str, sp.Symbol]:
    """:func:`bound_inputs`, returning the symbols."""
    bounds = bound_inputs(b, suffix)
    return {name: sp.Symbol(str(term), real=True) for name, term in bounds.items()}


def rhs(bounds: Mapping[str, z3.ArithRef], table: RulesTable = TABLE) -> list[z3.ArithRef]:
    """b of the augmented system: each row's affine right-hand side, then the box's ones."""
    out: list[z3.ArithRef] = []
    for terms, const in table.rhs:
        t: z3.ArithRef = exact(const)
        for name, coeff in terms:
            t = t + exact(coeff) * bounds[name]
        out.append(t)
    return list(augmented_rhs(out))


def _dot(row: Row, x: Sequence[Any]) -> z3.ArithRef:
    return row[0] * x[0] + row[1] * x[1]


def row_value(row: Row, x: Point) -> z3.ArithRef:
    """:math:`A_i x` for one row."""
    return _dot(row, x)


def in_set(x: Point, b_vec: Sequence[z3.ArithRef], table: RulesTable = TABLE) -> z3.BoolRef:
    """``A x <= b``: x in C (paper Eq. 10), the box rows included."""
    return z3.And(*[row_value(r, x) <= bi for r, bi in zip(augmented(table), b_vec, strict=True)])


def in_polytope(rows: Sequence[Row], g: Sequence[z3.ArithRef], y: Point) -> z3.BoolRef:
    """``D y <= g`` for rows of D only (no box)."""
    return z3.And(*[_dot(r, y) <= gi for r, gi in zip(rows, g, strict=True)])


def in_box(y: Point) -> z3.BoolRef:
    """``y`` in U = [−1, 1]²."""
    return z3.And(y[0] >= -1, y[0] <= 1, y[1] >= -1, y[1] <= 1)


def rules_hold(x: Point, bounds: Mapping[str, z3.ArithRef], table: RulesTable = TABLE) -> z3.BoolRef:
    """Every relation of the rules table (``u <= g_coll``, ``-s <= g_lat``, …) at ``x``.

    Lowered from the relations of ``spec/rules.toml`` themselves, not from D: the statement of
    what each rule allows, independent of the matrix the projection is solved with.
    """
    env: dict[sp.Symbol, z3.ExprRef] = {U: x[0], S_: x[1]}
    env.update({BOUND_SYMBOLS[name]: bounds[name] for name in BOUND_NAMES})
    out: list[z3.BoolRef] = []
    for row in table.rows:
        formula, side = to_z3_bool(row.relation, env)
        if side:
            raise ObligationError(f"rules table relation {row.relation} is not linear")
        out.append(formula)
    return z3.And(*out)


@dataclass(frozen=True)
class Certified:
    """A point and multipliers that satisfy the certificate predicate (z3 terms and symbols)."""

    x: Point
    lam: list[z3.ArithRef]
    x_sym: tuple[sp.Symbol, sp.Symbol]
    lam_sym: list[sp.Symbol]


def certified(b: Builder, rows: Sequence[Row], b_vec: Sequence[Any], x0: Point, tag: str) -> Certified:
    """Declare a point x and one multiplier per row, and assume the certificate predicate.

    The multipliers are unbounded inputs: :math:`\\lambda \\ge 0` is the predicate's to state.
    """
    lam_sym = [b.scene(f"lambda{tag}_{i}") for i in range(len(rows))]
    x_sym = (b.scene(f"x{tag}_u"), b.scene(f"x{tag}_s"))
    x = (b.var(x_sym[0]), b.var(x_sym[1]))
    lam = [b.var(s) for s in lam_sym]
    b.assume(certificate.holds(rows, b_vec, x0, x, lam, Z3))
    return Certified(x, lam, x_sym, lam_sym)


def kkt(b: Builder, x0: Point, b_vec: Sequence[z3.ArithRef], tag: str, table: RulesTable = TABLE) -> Point:
    """Declare a point certified (by the runtime's predicate) as the projection of x0; return it."""
    return certified(b, augmented(table), b_vec, x0, tag).x


@dataclass(frozen=True)
class GeneralSet:
    """A feasible set with a general D: every coefficient and bound a free input.

    Attributes
    ----------
    D, g
        The m free rows of D and their bounds (z3 terms), and their sympy symbols (``D_sym``,
        ``g_sym``) for definitions.
    """

    D: list[Row]
    g: list[z3.ArithRef]
    D_sym: list[tuple[sp.Symbol, sp.Symbol]]
    g_sym: list[sp.Symbol]

    @property
    def rows(self) -> list[Row]:
        """The augmented rows: D, then the runtime's box rows."""
        return [*self.D, *BOX]

    @property
    def rhs(self) -> list[Any]:
        return list(augmented_rhs(self.g))

    def rows_sym(self) -> list[tuple[sp.Expr, sp.Expr]]:
        return [*self.D_sym, *((sp.Integer(a), sp.Integer(c)) for a, c in BOX)]

    def rhs_sym(self) -> list[sp.Expr]:
        return [*self.g_sym, *(sp.Integer(1) for _ in BOX)]

    def contains(self, y: Point) -> z3.BoolRef:
        """``y`` in C = {D y <= g} ∩ U, written from D, g and the box directly."""
        return z3.And(in_polytope(self.D, self.g, y), in_box(y))


def general_set(b: Builder, m: int, tag: str = "") -> GeneralSet:
    """m rows ``d_i_u u + d_i_s s <= g_i`` with every coefficient and bound free."""
    D_sym = [(b.scene(f"d{tag}_{i}_u"), b.scene(f"d{tag}_{i}_s")) for i in range(m)]
    g_sym = [b.scene(f"g{tag}_{i}") for i in range(m)]
    return GeneralSet([(b.var(p), b.var(q)) for p, q in D_sym], [b.var(s) for s in g_sym], D_sym, g_sym)


def point(b: Builder, name: str) -> tuple[Point, tuple[sp.Symbol, sp.Symbol]]:
    """A free point ``(name_u, name_s)``: its z3 terms and its sympy symbols."""
    syms = (b.scene(f"{name}_u"), b.scene(f"{name}_s"))
    return (b.var(syms[0]), b.var(syms[1])), syms


@dataclass(frozen=True)
class ProjectionArgument:
    """The standard proof that a certified point x is the projection of x0, as z3 facts.

    Built by :func:`projection_argument`; every quantity is a definition (a fresh variable equal
    to its term), the products abstractable: without them the main query is linear in its monomials.

    Attributes
    ----------
    dist_y, dist_x, dist_yx
        :math:`\\lVert y - x_0\\rVert^2`, :math:`\\lVert x - x_0\\rVert^2`, :math:`\\lVert y - x\\rVert^2`.
    identity
        The lemma ``qp.projection_identity.m<m>``: :math:`x = x_0 - A^\\top\\lambda` (written here,
        apart from the certificate) implies the identity of the module docstring;
        :math:`\\lVert y - x\\rVert^2 \\ge 0`, and :math:`> 0` when :math:`y \\ne x`.
    rows
        Per row, the lemma ``qp.kkt_row_signs``: the sign of :math:`\\lambda_i (b_i - A_i y)`
        and the vanishing of :math:`\\lambda_i (b_i - A_i x)`, each under its own hypotheses.
    """

    dist_y: z3.ArithRef
    dist_x: z3.ArithRef
    dist_yx: z3.ArithRef
    identity: z3.BoolRef
    rows: list[z3.BoolRef]


def _sq(p: Sequence[sp.Expr], q: Sequence[sp.Expr]) -> sp.Expr:
    return (p[0] - q[0]) ** 2 + (p[1] - q[1]) ** 2


def row_signs(
    lam: z3.ArithRef, row: Row, b_i: Any, x: Point, y: Point, slack_y: z3.ArithRef, slack_x: z3.ArithRef
) -> z3.BoolRef:
    """``qp.kkt_row_signs`` for one row: ``slack_y`` is λ(b − a·y), ``slack_x`` is λ(b − a·x)."""
    return z3.And(
        z3.Implies(z3.And(lam >= 0, _dot(row, y) <= b_i), slack_y >= 0),
        z3.Implies(z3.Or(lam == 0, _dot(row, x) == b_i), slack_x == 0),
    )


def _sym_dot(row: Sequence[sp.Expr], v: Sequence[sp.Expr]) -> sp.Expr:
    return row[0] * v[0] + row[1] * v[1]


def row_argument(
    b: Builder,
    row: tuple[sp.Expr, sp.Expr],
    b_i: sp.Expr,
    lam: sp.Symbol,
    x: Sequence[sp.Symbol],
    y: Sequence[sp.Symbol],
    name: str,
) -> tuple[z3.ArithRef, z3.ArithRef, z3.BoolRef]:
    """Define λ(b − a·y) and λ(b − a·x) for one row (abstractable); return them and their signs."""
    slack_y = b.var(b.define(f"ty{name}", lam * (b_i - _sym_dot(row, y)), abstractable=True))
    slack_x = b.var(b.define(f"tx{name}", lam * (b_i - _sym_dot(row, x)), abstractable=True))
    xz, yz = (b.var(x[0]), b.var(x[1])), (b.var(y[0]), b.var(y[1]))
    fact = row_signs(b.var(lam), (_z(b, row[0]), _z(b, row[1])), _z(b, b_i), xz, yz, slack_y, slack_x)
    return slack_y, slack_x, fact


def projection_argument(
    b: Builder,
    rows: Sequence[tuple[sp.Expr, sp.Expr]],
    b_vec: Sequence[sp.Expr],
    x0: Sequence[sp.Symbol],
    x: Sequence[sp.Symbol],
    lam: Sequence[sp.Symbol],
    y: Sequence[sp.Symbol],
    tag: str = "",
) -> ProjectionArgument:
    """Define the quantities of the projection proof for ``x`` (multipliers ``lam``) against ``y``.

    Parameters
    ----------
    rows, b_vec
        The augmented system :math:`A x \\le b` as sympy expressions (symbols for a general D,
        integers for the box rows).
    x0, x, lam, y
        Symbols of the proposal, the certified point, its multipliers and a competitor.
    tag
        Appended to the names it defines (two arguments in one query).
    """
    slack_y, slack_x, signs = [], [], []
    for i, (r, bi, li) in enumerate(zip(rows, b_vec, lam, strict=True)):
        sy, sx, fact = row_argument(b, r, bi, li, x, y, f"{tag}_{i}")
        slack_y.append(sy)
        slack_x.append(sx)
        signs.append(fact)
    xz, x0z = (b.var(x[0]), b.var(x[1])), (b.var(x0[0]), b.var(x0[1]))
    rows_z = [(_z(b, r[0]), _z(b, r[1])) for r in rows]
    lam_z = [b.var(li) for li in lam]
    stationary = z3.And(
        *[xz[k] == x0z[k] - z3.Sum([r[k] * li for r, li in zip(rows_z, lam_z, strict=True)]) for k in (0, 1)]
    )
    dist_y = b.var(b.define(f"dist_y{tag}", _sq(y, x0), abstractable=True))
    dist_x = b.var(b.define(f"dist_x{tag}", _sq(x, x0), abstractable=True))
    dist_yx = b.var(b.define(f"dist_yx{tag}", _sq(y, x), abstractable=True))
    different = z3.Or(b.var(y[0]) != xz[0], b.var(y[1]) != xz[1])
    identity = z3.And(
        z3.Implies(stationary, dist_y - dist_x == dist_yx + 2 * z3.Sum(slack_y) - 2 * z3.Sum(slack_x)),
        dist_yx >= 0,
        z3.Implies(different, dist_yx > 0),
    )
    return ProjectionArgument(dist_y, dist_x, dist_yx, identity, signs)


def firm_identity(
    b: Builder,
    a: Sequence[sp.Symbol],
    c: Sequence[sp.Symbol],
    p: Sequence[sp.Symbol],
    q: Sequence[sp.Symbol],
    first: ProjectionArgument,
    second: ProjectionArgument,
) -> tuple[z3.BoolRef, z3.ArithRef]:
    r"""The lemma ``qp.firm_identity`` for two projections, and :math:`\lVert a - c\rVert^2`.

    ``first`` is the argument for :math:`p` (the projection of :math:`a`) against :math:`q`,
    ``second`` the one for :math:`q` (of :math:`c`) against :math:`p`. The identity

    .. math::

        \lVert a - c\rVert^2 - \lVert p - q\rVert^2 = \lVert (a - c) - (p - q)\rVert^2
          + (\lVert q - a\rVert^2 - \lVert p - a\rVert^2 + \lVert p - c\rVert^2
          - \lVert q - c\rVert^2) - 2 \lVert p - q\rVert^2

    (the bracket is :math:`2 (p - q)^\top (a - c)`), with the two copies of
    :math:`\lVert p - q\rVert^2` equal and the square non-negative: what makes the projection
    non-expansive once each argument bounds its bracket from below.
    """
    diff = [a[k] - c[k] - p[k] + q[k] for k in (0, 1)]
    dist_ac = b.var(b.define("dist_ac", _sq(a, c), abstractable=True))
    firm = b.var(b.define("dist_firm", diff[0] ** 2 + diff[1] ** 2, abstractable=True))
    bracket = first.dist_y - first.dist_x + second.dist_y - second.dist_x
    statement = z3.And(
        dist_ac - first.dist_yx == firm + bracket - 2 * first.dist_yx,
        first.dist_yx == second.dist_yx,
        firm >= 0,
    )
    return statement, dist_ac


def _z(b: Builder, e: sp.Expr) -> Any:
    """A row entry or right-hand side as the predicate sees it: a symbol's z3 term, an exact
    integer or rational, or (a right-hand side such as ``g_coll + 1/2``) its lowering."""
    if isinstance(e, sp.Symbol):
        return b.var(e)
    if isinstance(e, sp.Integer):
        return int(e)
    if isinstance(e, sp.Rational):
        return exact(Fraction(int(e.p), int(e.q)))
    return b.lower(e)


def axis_bounds(
    b_vec: Sequence[z3.ArithRef], axis: int, table: RulesTable = TABLE
) -> tuple[z3.ArithRef, z3.ArithRef]:
    """The largest lower and the smallest upper bound the (axis-aligned) rows put on one axis."""
    if not is_axis_aligned(table.D):
        raise ObligationError("the clamp is the projection only for an axis-aligned rules table")
    hi: z3.ArithRef | None = None
    lo: z3.ArithRef | None = None
    for r, bi in zip(augmented(table), b_vec, strict=True):
        c = r[axis]
        if c > 0:
            v = bi / exact(c)
            hi = v if hi is None else z3.If(v < hi, v, hi)
        elif c < 0:
            v = bi / exact(c)
            lo = v if lo is None else z3.If(v > lo, v, lo)
    if hi is None or lo is None:
        raise ObligationError("the box rows bound both axes; a table without them has no clamp")
    return lo, hi


def clamp_1d(x: z3.ArithRef, lo: z3.ArithRef, hi: z3.ArithRef) -> z3.ArithRef:
    """``x`` raised to ``lo``, then lowered to ``hi``."""
    raised = z3.If(x < lo, lo, x)
    return z3.If(raised > hi, hi, raised)


def clamp(x0: Point, b_vec: Sequence[z3.ArithRef], table: RulesTable = TABLE) -> Point:
    """The coordinate clamp of x0 between the bounds the (axis-aligned) rows imply."""
    u = clamp_1d(x0[0], *axis_bounds(b_vec, 0, table))
    s = clamp_1d(x0[1], *axis_bounds(b_vec, 1, table))
    return u, s


def clamp_axis_fact(x: z3.ArithRef, lo: z3.ArithRef, hi: z3.ArithRef, y: z3.ArithRef) -> z3.BoolRef:
    """``qp.clamp_axis``: ``lo <= y <= hi`` implies the clamp of ``x`` is no farther from ``x``."""
    c = clamp_1d(x, lo, hi)
    return z3.Implies(z3.And(lo <= y, y <= hi), (c - x) * (c - x) <= (y - x) * (y - x))


def sq_dist(x: Point, y: Point) -> z3.ArithRef:
    """Squared Euclidean distance."""
    du, ds = x[0] - y[0], x[1] - y[1]
    return du * du + ds * ds
