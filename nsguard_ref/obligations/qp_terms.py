r"""The feasible set and projection of paper Eqs. 10–11 as z3 terms, from the rules table.

Everything is read from :data:`nsguard_ref.constraints.TABLE`: the rows of D (exact rationals of
its floats) and each row's right-hand side as an affine function of the rule bounds. With the box
rows appended, the constraints are :math:`A x \le b`,

.. math::

    A = \begin{bmatrix} D \\ I_2 \\ -I_2 \end{bmatrix}, \qquad
    b = \begin{bmatrix} g \\ \mathbf 1 \end{bmatrix},

and a point :math:`x` with multipliers :math:`\lambda` satisfies the KKT conditions of
:math:`\min \tfrac12 \lVert x - x_0 \rVert^2` over :math:`A x \le b` when
:math:`x = x_0 - A^\top \lambda`, :math:`\lambda \ge 0`, :math:`A x \le b` and, row by row,
:math:`\lambda_i = 0 \lor A_i x = b_i` (complementarity as a disjunction keeps it linear).

The clamp is the projection's closed form for axis-aligned D: each axis is clamped between the
largest lower and the smallest upper bound its rows imply.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from fractions import Fraction

import z3

from nsguard_ref.constraints import BOUND_NAMES, TABLE, RulesTable, is_axis_aligned
from nsguard_ref.obligations.builder import Builder, ObligationError, exact

Point = tuple[z3.ArithRef, z3.ArithRef]


def _rows(table: RulesTable) -> list[tuple[Fraction, Fraction]]:
    return [(Fraction(float(r[0])), Fraction(float(r[1]))) for r in table.D]


def augmented(table: RulesTable = TABLE) -> list[tuple[Fraction, Fraction]]:
    """The rows of A: D's rows, then u <= 1, s <= 1, −u <= 1, −s <= 1."""
    one, zero = Fraction(1), Fraction(0)
    return [*_rows(table), (one, zero), (zero, one), (-one, zero), (zero, -one)]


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


def rhs(bounds: Mapping[str, z3.ArithRef], table: RulesTable = TABLE) -> list[z3.ArithRef]:
    """b of the augmented system: each row's affine right-hand side, then the box."""
    out: list[z3.ArithRef] = []
    for terms, const in table.rhs:
        t: z3.ArithRef = exact(const)
        for name, coeff in terms:
            t = t + exact(coeff) * bounds[name]
        out.append(t)
    return [*out, exact(1), exact(1), exact(1), exact(1)]


def row_value(row: tuple[Fraction, Fraction], x: Point) -> z3.ArithRef:
    return exact(row[0]) * x[0] + exact(row[1]) * x[1]


def in_set(x: Point, b_vec: Sequence[z3.ArithRef], table: RulesTable = TABLE) -> z3.BoolRef:
    """``A x <= b``: x in C (paper Eq. 10)."""
    return z3.And(*[row_value(r, x) <= bi for r, bi in zip(augmented(table), b_vec, strict=True)])


def kkt(b: Builder, x0: Point, b_vec: Sequence[z3.ArithRef], tag: str, table: RulesTable = TABLE) -> Point:
    """Declare a KKT point x (with multipliers) of the projection of x0; return x."""
    rows = augmented(table)
    lam = [b.var(b.scene(f"lambda{tag}_{i}", 0.0)) for i in range(len(rows))]
    x = (b.var(b.scene(f"x{tag}_u")), b.var(b.scene(f"x{tag}_s")))
    for axis in (0, 1):
        pull = sum((exact(r[axis]) * li for r, li in zip(rows, lam, strict=True)), exact(0))
        b.assume(x[axis] == x0[axis] - pull)
    b.assume(in_set(x, b_vec, table))
    for r, bi, li in zip(rows, b_vec, lam, strict=True):
        b.assume(z3.Or(li == 0, row_value(r, x) == bi))
    return x


def clamp(x0: Point, b_vec: Sequence[z3.ArithRef], table: RulesTable = TABLE) -> Point:
    """The coordinate clamp of x0 between the bounds the (axis-aligned) rows imply."""
    if not is_axis_aligned(table.D):
        raise ObligationError("the clamp is the projection only for an axis-aligned rules table")
    out: list[z3.ArithRef] = []
    for axis in (0, 1):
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
        assert hi is not None and lo is not None  # the box rows bound both axes
        raised = z3.If(x0[axis] < lo, lo, x0[axis])
        out.append(z3.If(raised > hi, hi, raised))
    return out[0], out[1]


def sq_dist(x: Point, y: Point) -> z3.ArithRef:
    """Squared Euclidean distance."""
    du, ds = x[0] - y[0], x[1] - y[1]
    return du * du + ds * ds
