"""sympy → Python/numpy: callable functions generated from the derivations.

Every numeric formula the rules evaluate comes from :func:`lower`, which lambdifies a derivation
result twice: once over Python's :mod:`math` (scalars, fast, for the reference guard step) and once
over numpy (arrays, for the batched fast guard). Parameters are ordinary arguments, so one
compiled function serves every profile.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import sympy as sp

from nsguard_ref.derivations import DERIVATIONS
from nsguard_ref.derivations.base import Quantity
from nsguard_ref.derivations.compositions import Composition, Stage
from nsguard_ref.lower import exact

if TYPE_CHECKING:
    from nsguard_ref.params import Params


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


@dataclass(frozen=True)
class LoweredStage:
    """One stage of a rule's composition as generated code.

    Attributes
    ----------
    stage
        The :class:`~nsguard_ref.derivations.compositions.Stage` it was generated from.
    args
        The symbols it reads (inputs, earlier stages, parameters), in call order.
    scalar, vector
        ``math`` and numpy functions of ``args``; a condition returns a bool (array).
    source
        The generated Python source of ``scalar``.
    """

    stage: Stage
    args: tuple[sp.Symbol, ...]
    scalar: Callable[..., Any]
    vector: Callable[..., Any]
    source: str


def _lower_stage(stage: Stage) -> LoweredStage:
    args = tuple(sorted(stage.expr.free_symbols, key=str))
    if stage.condition:
        code = merge_roots(stage.expr)  # one rounding per root, as in every numeric stage
        raw = sp.lambdify(args, code, modules="math")
        vec = sp.lambdify(args, code, modules="numpy")

        def scalar_cond(*values: float) -> bool:
            return bool(raw(*values))

        def vector_cond(*values: Any) -> Any:
            with np.errstate(all="ignore"):
                out = vec(*values)
            return np.asarray(out, dtype=np.bool_) & np.ones(
                np.broadcast_shapes(*(np.shape(v) for v in values)), dtype=np.bool_
            )

        return LoweredStage(stage, args, scalar_cond, vector_cond, sp.pycode(code))
    low = lower_expr(f"{stage.symbol}", stage.expr, args)
    return LoweredStage(stage, args, low.scalar, low.vector, low.source)


@functools.cache
def lower_composition(comp: Composition) -> LoweredComposition:
    """Lower every stage of ``comp`` (cached per composition)."""
    return LoweredComposition(comp, tuple(_lower_stage(st) for st in comp.stages))


@dataclass(frozen=True)
class LoweredComposition:
    """A rule's composition as generated code, stage by stage; :meth:`bind` fills the parameters."""

    composition: Composition
    stages: tuple[LoweredStage, ...]

    def bind(self, params: Params, cast: Callable[[float], Any] = float) -> BoundComposition:
        """Fill every parameter symbol from ``params`` (the quantity's ``param`` field names it).

        ``cast`` converts each parameter value (e.g. ``numpy.float32`` for a reduced-precision
        evaluation); inputs whose quantity names a parameter default to it (R5's wheelbase).
        """
        env = {q.symbol: cast(getattr(params, q.param)) for q in self.composition.parameters() if q.param}
        defaults = tuple(
            None if q.param is None else cast(getattr(params, q.param)) for q in self.composition.inputs
        )
        return BoundComposition(self, env, defaults)


class BoundComposition:
    """A lowered composition with one profile's parameter values: what a rule calls.

    :meth:`scalar` evaluates every stage over floats (the reference rules), :meth:`vector` over
    numpy arrays (the fast guard); both return the stage values by stage name, the bound last.
    :meth:`scalar` rounds an ``inward`` stage (the ``sampled`` cap) to a float no larger than its
    real value (:mod:`nsguard_ref.lower.exact`); :meth:`vector` keeps the float evaluation, which
    agrees with it to a few ulps.
    """

    def __init__(
        self, lowered: LoweredComposition, env: Mapping[sp.Symbol, Any], defaults: tuple[Any, ...]
    ) -> None:
        self.lowered = lowered
        self.composition = lowered.composition
        self._env = dict(env)
        self._defaults = defaults
        self._inputs = tuple(q.symbol for q in self.composition.inputs)

    def _run(self, values: Sequence[Any], vector: bool, inward: bool = True) -> dict[str, Any]:
        if len(values) != len(self._inputs):
            names = ", ".join(q.name for q in self.composition.inputs)
            raise ValueError(f"{self.composition.rule}: expected inputs ({names}), got {len(values)} values")
        env = dict(self._env)
        for sym, value, default in zip(self._inputs, values, self._defaults, strict=True):
            if value is None:
                if default is None:
                    raise ValueError(f"{self.composition.rule}: input {sym} has no default")
                value = default
            env[sym] = value
        out: dict[str, Any] = {}
        for ls in self.lowered.stages:
            fn = ls.vector if vector else ls.scalar
            val = fn(*[env[s] for s in ls.args])
            if ls.stage.inward and inward and not vector:
                # the largest safe command: never above its real value at these floats
                val = exact.at_most(ls.stage.expr, {s: env[s] for s in ls.args}, val)
            env[ls.stage.symbol] = val
            out[ls.stage.name] = val
        return out

    def scalar(self, *values: Any, inward: bool = True) -> dict[str, Any]:
        """Every stage's value for one set of inputs (floats; ``None`` takes an input's default).

        ``inward=False`` skips the inward rounding of ``inward`` stages: the plain float
        evaluation, which the numpy and C lowerings reproduce bit for bit.
        """
        return self._run(values, vector=False, inward=inward)

    def vector(self, *values: Any) -> dict[str, Any]:
        """Every stage's value over arrays of inputs (broadcast together)."""
        return self._run(values, vector=True)
