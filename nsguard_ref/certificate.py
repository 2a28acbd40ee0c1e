r"""The projection's KKT certificate, written once, over any arithmetic (paper Eq. 11).

A point :math:`x` with multipliers :math:`\lambda` *certifies* the Euclidean projection of
:math:`x_0` onto :math:`\{x : A x \le b\}` when

.. math::

    \underbrace{A x \le b}_{\text{primal feasibility}}, \quad
    \underbrace{\lambda \ge 0}_{\text{dual feasibility}}, \quad
    \underbrace{x = x_0 - A^\top \lambda}_{\text{stationarity}}, \quad
    \underbrace{\lambda_i = 0 \ \lor\ A_i x = b_i \ \ \forall i}_{\text{complementary slackness}} .

These four conditions are stated here and nowhere else. :func:`holds` is generic over the
arithmetic: its numbers only need ``+``, ``-``, ``*`` and the comparisons, and the connectives are
passed in as a :class:`Logic`. The runtime (:mod:`nsguard_ref.projection`) evaluates it with
:class:`fractions.Fraction` s and Python booleans (:data:`EXACT`) to accept a certificate; the
proof obligations (:mod:`nsguard_ref.obligations.qp_terms`) evaluate it with z3 terms and
``z3.And`` / ``z3.Or``, and prove that whatever satisfies it is *the* projection. A change here
changes what runs and what is proved alike.

Complementarity is a disjunction rather than :math:`\lambda_i (b_i - A_i x) = 0`: the same
condition, but linear in :math:`\lambda` once the row value is known, which keeps the z3 queries
linear where they can be.

Row coefficients that are the literal ``int`` s 0 or ±1 are folded (no product is formed), and a
row whose multiplier is the literal ``int`` 0 pulls nothing and satisfies its complementarity
disjunction: an axis-aligned row then costs no rational multiplication at runtime, where
:func:`nsguard_ref.projection.augmented_rows` gives integral entries as ``int`` s and inactive rows
a multiplier of ``0``. Folding never changes a value. z3 terms are never folded; the obligations
read the shipped rows through the same :func:`~nsguard_ref.projection.augmented_rows`, so the
folded form of a row is also its proved form.

Examples
--------
One row :math:`u + s \le 0` and :math:`x_0 = (1/2, 1/2)`: the projection is :math:`(0, 0)` with
:math:`\lambda = 1/2` (:math:`x_0 - \lambda\,(1, 1) = (0, 0)`, on the row):

>>> from fractions import Fraction as F
>>> A, b, x0 = [(F(1), F(1))], [F(0)], (F(1, 2), F(1, 2))
>>> holds(A, b, x0, (F(0), F(0)), [F(1, 2)], EXACT)
True
>>> failed(A, b, x0, (F(1, 2), F(1, 2)), [F(0)], EXACT)
['primal_feasibility']
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Generic, TypeVar

__all__ = ["CONDITIONS", "EXACT", "Logic", "conditions", "failed", "holds", "row_values"]

Truth = TypeVar("Truth")
"""What a condition evaluates to: ``bool`` at runtime, ``z3.BoolRef`` in proofs."""

Number = Any
"""A number of the arithmetic in use: ``int`` / :class:`~fractions.Fraction`, or a z3 term."""

CONDITIONS: tuple[str, str, str, str] = (
    "primal_feasibility",
    "dual_feasibility",
    "stationarity",
    "complementarity",
)
"""The names of the certificate's conditions, in the order :func:`conditions` returns them."""


@dataclass(frozen=True)
class Logic(Generic[Truth]):
    """The connectives of one arithmetic.

    Attributes
    ----------
    And, Or
        Conjunction and disjunction of any number (at least one) of conditions.
    """

    And: Callable[..., Truth]
    Or: Callable[..., Truth]


def _all(*conds: bool) -> bool:
    return all(conds)


def _any(*conds: bool) -> bool:
    return any(conds)


EXACT: Logic[bool] = Logic(_all, _any)
"""Python booleans, for :class:`~fractions.Fraction` arithmetic (the runtime certificate)."""


def _zero(v: Number) -> bool:
    """Whether ``v`` is the literal ``int`` 0 (never true of a z3 term)."""
    return type(v) is int and v == 0


def _scaled(a: Number, v: Number) -> Number | None:
    """``a * v``; ``None`` for a literal ``int`` coefficient 0 and no product for a literal ±1."""
    if type(a) is int:
        if a == 0:
            return None
        if a == 1:
            return v
        if a == -1:
            return -v
    return a * v


def row_values(A: Sequence[Sequence[Number]], x: Sequence[Number]) -> list[Number]:
    """:math:`A_i x` for every row :math:`i` (a literal ``0`` for a row of literal zeros)."""
    out: list[Number] = []
    for row in A:
        acc: Number | None = None
        for a_ik, x_k in zip(row, x, strict=True):
            term = _scaled(a_ik, x_k)
            if term is not None:
                acc = term if acc is None else acc + term
        out.append(0 if acc is None else acc)
    return out


def conditions(
    A: Sequence[Sequence[Number]],
    b: Sequence[Number],
    x0: Sequence[Number],
    x: Sequence[Number],
    lam: Sequence[Number],
    logic: Logic[Truth],
) -> dict[str, Truth]:
    r"""The four KKT conditions of :math:`\min \tfrac12\lVert x - x_0\rVert^2` s.t. :math:`A x \le b`.

    Parameters
    ----------
    A
        The rows :math:`A_i` (each of the length of ``x``); for the guard, the augmented system
        :math:`[D; I_2; -I_2]` of :mod:`nsguard_ref.projection`.
    b
        The right-hand sides :math:`b_i`, one per row.
    x0
        The proposal :math:`x_0`.
    x
        The candidate point.
    lam
        One multiplier :math:`\lambda_i` per row (0 for a row outside the active set).
    logic
        The connectives: :data:`EXACT` for Python booleans, ``Logic(z3.And, z3.Or)`` for z3.

    Returns
    -------
    dict
        :data:`CONDITIONS` → the condition (a ``bool`` or a z3 formula), in that order.

    Raises
    ------
    ValueError
        If the lengths of ``A``, ``b`` and ``lam``, or of ``x``, ``x0`` and the rows, differ.

    Notes
    -----
    .. math::

        A_i x \le b_i,\quad \lambda_i \ge 0,\quad
        x_k = x_{0,k} - \textstyle\sum_i A_{ik}\lambda_i,\quad
        \lambda_i = 0 \lor A_i x = b_i .
    """
    if not (len(A) == len(b) == len(lam)) or len(x) != len(x0):
        raise ValueError(
            f"certificate: {len(A)} rows, {len(b)} right-hand sides and {len(lam)} multipliers; "
            f"x has {len(x)} entries and x0 {len(x0)}"
        )
    ax = row_values(A, x)
    pulled: list[Number] = list(x0)  # x0 - A^T lambda, row by row
    for row, lam_i in zip(A, lam, strict=True):
        if _zero(lam_i):  # a literal 0 multiplier pulls nothing
            continue
        for k, a_ik in enumerate(row):
            term = _scaled(a_ik, lam_i)
            if term is not None:
                pulled[k] = pulled[k] - term
    stationarity = [x_k == p_k for x_k, p_k in zip(x, pulled, strict=True)]
    return {
        "primal_feasibility": logic.And(*[v <= b_i for v, b_i in zip(ax, b, strict=True)]),
        "dual_feasibility": logic.And(*[lam_i >= 0 for lam_i in lam]),
        "stationarity": logic.And(*stationarity),
        # A literal 0 multiplier satisfies its row's disjunction whatever the row value.
        "complementarity": logic.And(
            *[
                lam_i == 0 if _zero(lam_i) else logic.Or(lam_i == 0, v == b_i)
                for lam_i, v, b_i in zip(lam, ax, b, strict=True)
            ]
        ),
    }


def holds(
    A: Sequence[Sequence[Number]],
    b: Sequence[Number],
    x0: Sequence[Number],
    x: Sequence[Number],
    lam: Sequence[Number],
    logic: Logic[Truth],
) -> Truth:
    """Whether ``(x, lam)`` certifies the projection of ``x0`` onto ``{A x <= b}``.

    The conjunction of :func:`conditions` (same parameters). With :data:`EXACT` and exact
    rationals the answer is a proof that ``x`` is the projection (``qp.certificate_is_projection.*``
    proves this implication for a general ``A``).
    """
    return logic.And(*conditions(A, b, x0, x, lam, logic).values())


def failed(
    A: Sequence[Sequence[Number]],
    b: Sequence[Number],
    x0: Sequence[Number],
    x: Sequence[Number],
    lam: Sequence[Number],
    logic: Logic[bool] = EXACT,
) -> list[str]:
    """The names of the conditions that do not hold, in exact arithmetic (for error messages)."""
    return [name for name, ok in conditions(A, b, x0, x, lam, logic).items() if not ok]
