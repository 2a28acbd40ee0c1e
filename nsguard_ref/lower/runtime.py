"""The checked-in lowering at run time: a profile's parameters bound to the generated functions.

:mod:`nsguard_ref.generated` holds every composition and derivation result the runtime evaluates,
printed from sympy by :mod:`nsguard_ref.lower.python`. This module is what uses them without
importing sympy: :func:`bind` selects a rule's variant from the profile's choices and fills its
parameters, giving a :class:`BoundComposition` whose :meth:`~BoundComposition.scalar` and
:meth:`~BoundComposition.vector` behave as those of :class:`nsguard_ref.lower.numeric.BoundComposition`
(the lambdified lowering, which tests compare it with). The array conventions the generated numpy
code applies to every stage live in :mod:`nsguard_ref.lower.broadcast` (the generated code imports
them from there, so it never imports this module back).
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

from nsguard_ref.generated.compositions import CHOICES, RULES, SOURCES, SOURCES_SHA256
from nsguard_ref.lower.broadcast import as_condition, as_number
from nsguard_ref.lower.files import tree_sha256

if TYPE_CHECKING:
    from nsguard_ref.derivations.compositions import Composition
    from nsguard_ref.params import Params

__all__ = ["RULES", "BoundComposition", "as_condition", "as_number", "bind", "choices_of", "stale"]


@functools.cache
def stale() -> bool:
    """Whether the sources the generated code was printed from changed since (then
    :class:`~nsguard_ref.formulas.Formulas` lambdifies sympy instead, with a warning).

    The hash :func:`nsguard_ref.lower.python.sources_sha256` records
    (:func:`~nsguard_ref.lower.files.tree_sha256`, no sympy); an unreadable source tree (a zip
    import) counts as current.
    """
    digest = tree_sha256(Path(__file__).resolve().parents[1], SOURCES)
    return digest is not None and digest != SOURCES_SHA256


def choices_of(params: Params) -> dict[str, Any]:
    """The profile choices that select a composition's structure (the fields of
    :class:`nsguard_ref.derivations.compositions.Choices`, which are Params fields)."""
    return {f: getattr(params, f) for f in CHOICES}


class BoundComposition:
    """A rule's generated composition with one profile's parameter values: what a rule calls.

    :meth:`scalar` evaluates every stage over floats (rounding an inward stage inward),
    :meth:`vector` over numpy arrays; both return the stage values by name, the bound last.
    """

    def __init__(
        self,
        rule: str,
        inputs: tuple[tuple[str, str | None], ...],
        defaults: tuple[Any, ...],
        scalar_fn: Callable[..., dict[str, Any]],
        vector_fn: Callable[..., dict[str, Any]],
        p: tuple[Any, ...],
        choices: Mapping[str, Any],
    ) -> None:
        self.rule = rule
        self._inputs = inputs
        self._defaults = defaults
        self._scalar = scalar_fn
        self._vector = vector_fn
        self._p = p
        self.choices = dict(choices)

    def _fill(self, values: tuple[Any, ...]) -> tuple[Any, ...]:
        if len(values) != len(self._inputs):
            names = ", ".join(n for n, _ in self._inputs)
            raise ValueError(f"{self.rule}: expected inputs ({names}), got {len(values)} values")
        if all(v is not None for v in values):
            return values
        out = []
        for (name, _), value, default in zip(self._inputs, values, self._defaults, strict=True):
            if value is None:
                if default is None:
                    raise ValueError(f"{self.rule}: input {name} has no default")
                value = default
            out.append(value)
        return tuple(out)

    def scalar(self, *values: Any, inward: bool = True) -> dict[str, Any]:
        """Every stage's value for one set of inputs (floats; ``None`` takes an input's default).

        ``inward=False`` skips the inward rounding of ``inward`` stages.
        """
        return self._scalar(self._p, *self._fill(values), inward=inward)

    def vector(self, *values: Any) -> dict[str, Any]:
        """Every stage's value over arrays of inputs (broadcast together)."""
        return self._vector(self._p, *self._fill(values))

    @property
    def composition(self) -> Composition:
        """The sympy composition this was generated from (imports sympy)."""
        from nsguard_ref.derivations.compositions import Choices, composition

        return composition(self.rule, Choices(**self.choices))


def bind(rule: str, params: Params) -> BoundComposition:
    """``rule``'s generated composition under ``params``'s choices, with its parameters filled."""
    # imported on first use: the generated modules are large, and a caller that only reads RULES
    # (the docs, the code generator) does not need them
    from nsguard_ref.generated import lowered_math, lowered_numpy

    entry = RULES[rule]
    choices = choices_of(params)
    for variant in entry["variants"]:
        if all(choices[f] == v for f, v in variant["choices"].items()):
            break
    else:  # pragma: no cover - the variants cover every choice (lower.c.rule_variants)
        raise KeyError(f"{rule}: no generated variant for {choices}")
    p = tuple(float(getattr(params, f)) for f in variant["params"])
    defaults = tuple(None if f is None else float(getattr(params, f)) for _, f in entry["inputs"])
    name = variant["function"]
    return BoundComposition(
        rule,
        entry["inputs"],
        defaults,
        getattr(lowered_math, name),
        getattr(lowered_numpy, name),
        p,
        choices,
    )
