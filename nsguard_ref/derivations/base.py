"""Building blocks of a derivation: symbols that carry units, and the kept steps.

A derivation is a short list of :class:`Step` values, each an equation with a sentence saying
which physical fact produced it. The docs print the steps; the lowerings consume the results.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import sympy as sp


@dataclass(frozen=True)
class Quantity:
    """A sympy symbol with its unit, meaning and the parameter (if any) that supplies it.

    Parameters
    ----------
    symbol
        The sympy symbol, created with the assumptions the physics guarantees
        (``nonnegative`` speeds, ``positive`` decelerations, ...).
    unit
        SI unit, ``"1"`` for dimensionless.
    description
        What the quantity is, with its sign convention.
    param
        Name of the :class:`~nsguard_ref.params.Params` field that supplies its value, or
        ``None`` when the value comes from the scene at run time.
    """

    symbol: sp.Symbol
    unit: str
    description: str
    param: str | None = None

    @property
    def name(self) -> str:
        return str(self.symbol)


@dataclass(frozen=True)
class Step:
    """One kept step of a derivation: ``lhs = rhs``, justified by ``text``.

    ``paper_eq`` is the equation number in the paper's §3 that the step reproduces, if any.
    """

    label: str
    text: str
    lhs: sp.Expr
    rhs: sp.Expr
    paper_eq: int | None = None


@dataclass(frozen=True)
class Derivation:
    """A named derivation: its quantities, kept steps and final results (by name)."""

    name: str
    title: str
    summary: str
    quantities: tuple[Quantity, ...]
    steps: tuple[Step, ...]
    results: dict[str, sp.Expr] = field(default_factory=dict)

    def result(self, name: str) -> sp.Expr:
        """The final expression called ``name`` (e.g. ``"d_safe"``, ``"v_allow"``)."""
        return self.results[name]

    def quantity(self, name: str) -> Quantity:
        for q in self.quantities:
            if q.name == name:
                return q
        raise KeyError(name)


def larger_root(expr: sp.Expr, var: sp.Symbol) -> sp.Expr:
    """The larger real root of ``expr = 0``, a quadratic in ``var`` with positive leading term.

    The quadratic formula on the coefficients ``A var² + B var + C``: with ``A > 0`` the larger
    root is ``(−B + sqrt(B² − 4AC)) / (2A)``, one square root over the whole discriminant (so the
    z3 lowering needs one auxiliary variable, not one per factor).
    """
    poly = sp.Poly(sp.expand(expr), var)
    if poly.degree() != 2:
        raise ValueError(f"expected a quadratic in {var}, got degree {poly.degree()}")
    qa, qb, qc = poly.all_coeffs()
    if qa.is_positive is not True:
        raise ValueError(f"leading coefficient {qa} of the quadratic in {var} is not positive")
    disc = sp.factor(sp.expand(qb**2 - 4 * qa * qc))
    return (-qb + sp.sqrt(disc)) / (2 * qa)


def clip(x: sp.Expr, low: sp.Expr, high: sp.Expr) -> sp.Expr:
    """``clip(x, low, high) = min(max(x, low), high)`` as a sympy expression."""
    return sp.Min(sp.Max(x, low), high)
