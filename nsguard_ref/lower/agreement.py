"""Evaluate one lowered formula four ways (sympy exact, math, numpy, z3) and compare.

Used by the tests (on hypothesis-drawn inputs) and by ``nsguard-ref selfcheck`` (on a fixed grid),
so both check agreement the same way.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import mpmath
import numpy as np
import sympy as sp
import z3

from nsguard_ref.errors import LoweringError
from nsguard_ref.lower.numeric import Lowered
from nsguard_ref.lower.z3 import to_z3

REL_TOL = 1e-12
"""Relative tolerance (floor 1 absolute unit scale) for float lowerings against exact values."""


@functools.cache
def _mpmath_fn(expr: sp.Expr, args: tuple[sp.Symbol, ...]) -> Callable[..., Any]:
    fn: Callable[..., Any] = sp.lambdify(args, expr, modules="mpmath")
    return fn


def sympy_value(low: Lowered, values: Sequence[float]) -> sp.Float:
    """``low.expr`` at ``values`` in 60-digit arithmetic (the inputs are exact binary floats).

    Exact symbolic substitution is not used: at inputs within 1e-300 of a branch point sympy
    cannot decide a ``Max`` and refuses; 60 significant digits decide every branch the float
    lowerings can see.
    """
    with mpmath.workdps(60):
        out = _mpmath_fn(low.expr, low.args)(*(mpmath.mpf(v) for v in values))
        return sp.Float(out, 40)


def z3_value(low: Lowered, values: Sequence[float], timeout_ms: int = 10_000) -> Fraction:
    """The value z3 assigns to the lowered term at ``values`` (algebraic numbers to 40 digits)."""
    env = {s: z3.RealVal(Fraction(v)) for s, v in zip(low.args, values, strict=True)}
    term, side = to_z3(low.expr, env)
    out = z3.Real("out")
    solver = z3.Solver()
    solver.set("timeout", timeout_ms)
    solver.add(*side, out == term)
    verdict = solver.check()
    if verdict != z3.sat:
        raise LoweringError(f"{low.name}: z3 found no value at {list(values)} ({verdict})")
    val = solver.model().eval(out, model_completion=True)
    if z3.is_algebraic_value(val):
        val = val.approx(40)
    return Fraction(val.as_fraction())


def close(a: float, b: float, rel: float = REL_TOL) -> bool:
    """``|a − b| <= rel · max(1, |a|, |b|)``."""
    return abs(a - b) <= rel * max(1.0, abs(a), abs(b))


@dataclass(frozen=True)
class Agreement:
    """The four values of one formula at one input, and whether they agree."""

    name: str
    values: tuple[float, ...]
    exact: float
    scalar: float
    vector: float
    z3: float | None

    @property
    def ok(self) -> bool:
        return (
            close(self.scalar, self.exact)
            and close(self.vector, self.exact)
            and (self.z3 is None or close(self.z3, self.exact))
        )

    @property
    def max_error(self) -> float:
        others = [self.scalar, self.vector] + ([] if self.z3 is None else [self.z3])
        return max(abs(o - self.exact) / max(1.0, abs(self.exact)) for o in others)


def compare(low: Lowered, values: Sequence[float], with_z3: bool = True) -> Agreement:
    """Evaluate ``low`` at ``values`` through every lowering."""
    vals = tuple(float(v) for v in values)
    exact = float(sympy_value(low, vals))
    vector = float(np.asarray(low.vector(*[np.array([v]) for v in vals])).reshape(-1)[0])
    z = float(z3_value(low, vals)) if with_z3 else None
    return Agreement(low.name, vals, exact, low.scalar(*vals), vector, z)
