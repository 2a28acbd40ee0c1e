"""Turning one obligation's symbolic terms into z3 assumptions and a goal.

A :class:`Builder` is handed to an obligation's ``build`` function. It owns the environment of
the z3 lowering (:mod:`nsguard_ref.lower.z3`):

- a derivation symbol whose :class:`~nsguard_ref.derivations.base.Quantity` names a parameter is
  bound on first use, either to a z3 variable ranging over the parameter's valid range in
  ``spec/params.toml`` (``parameters="free"``) or to the profile's value (``"fixed"``);
- scene inputs are declared with :meth:`Builder.scene`, with the bounds the obligation states;
- every square root's side conditions (``r >= 0``, ``r*r == X``) become assumptions, and each
  radicand ``X`` is remembered so the discharge can check the side condition excludes no input.

:meth:`Builder.define` names an intermediate term with a fresh variable. A definition marked
``abstractable`` may be dropped by the discharge: removing assumptions can only make a proof
harder, so an obligation proved without the definition is proved (the counterexample search
always keeps it).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Literal

import sympy as sp
import z3

from nsguard_ref.derivations import symbols as S
from nsguard_ref.derivations.base import Quantity
from nsguard_ref.derivations.compositions import BUILDERS, Choices, Composition, composition
from nsguard_ref.errors import NsguardError
from nsguard_ref.lower.z3 import to_z3, to_z3_bool
from nsguard_ref.obligations.sources import Sources
from nsguard_ref.params import Params, parameter_info

ParameterMode = Literal["free", "fixed"]


class ObligationError(NsguardError):
    """An obligation cannot be built (unknown parameter, undeclared symbol, ...)."""


def exact(value: float | int | Fraction) -> z3.ArithRef:
    """``value`` as an exact z3 rational (a float is a dyadic rational)."""
    f = Fraction(value)
    return z3.Q(f.numerator, f.denominator)


@dataclass
class Definition:
    """A named intermediate term: ``var == term`` plus the side conditions of ``term``."""

    name: str
    var: z3.ArithRef
    constraints: list[z3.BoolRef]
    abstractable: bool


@dataclass
class Radicand:
    """A square root introduced by the lowering: its variable, radicand and side conditions."""

    root: z3.ArithRef
    radicand: z3.ArithRef
    side: tuple[z3.BoolRef, z3.BoolRef]


@dataclass
class Query:
    """The z3 form of one obligation for one profile.

    Attributes
    ----------
    core
        Assumptions that are always kept: ranges, the obligation's hypotheses, side conditions of
        terms outside abstractable definitions, and the non-abstractable definitions.
    definitions
        Every :class:`Definition`; the abstractable ones may be dropped.
    goal
        The statement to prove.
    inputs
        The free variables a counterexample assigns (scene inputs and free parameters), by name.
    radicands
        Every square root, for the domain check.
    fixed
        The parameter values fixed at the profile, by name (fixed mode only).
    witness
        Extra conditions used only when a counterexample is turned into a replayable scene
        (margins, and that no other rule binds first); never part of a proof.
    uses
        Obligations (lemmas) an instance of which is assumed; a proof counts only when each of
        them is proved under the same profile.
    measure
        The quantity the goal bounds below (e.g. the margin h' after one period), when the
        obligation names one: a documented finding pins how negative it may get.
    pin_domain
        Extra conditions of the pin check only (the bounded part of the scene class where the
        pinned figure is measured, e.g. urban speeds), never part of a proof.
    """

    core: list[z3.BoolRef]
    definitions: list[Definition]
    goal: z3.BoolRef
    inputs: dict[str, z3.ArithRef]
    radicands: list[Radicand]
    fixed: dict[str, float] = field(default_factory=dict)
    witness: list[z3.BoolRef] = field(default_factory=list)
    uses: tuple[str, ...] = ()
    measure: z3.ArithRef | None = None
    pin_domain: list[z3.BoolRef] = field(default_factory=list)

    def assumptions(self, abstract: bool = False) -> list[z3.BoolRef]:
        """All assumptions; with ``abstract`` the abstractable definitions are left out."""
        out = list(self.core)
        for d in self.definitions:
            if not (abstract and d.abstractable):
                out.extend(d.constraints)
        return out

    @property
    def abstractable(self) -> bool:
        return any(d.abstractable for d in self.definitions)


class Builder:
    """Collects the z3 terms of one obligation under one profile.

    Parameters
    ----------
    params
        The profile's parameters (values for fixed mode, choices such as ``r1_distance``).
    sources
        The symbolic expressions to build from (the derivations' results by default).
    parameters
        ``"free"``: numeric parameters range over their valid ranges; ``"fixed"``: they take the
        profile's values.
    """

    def __init__(self, params: Params, sources: Sources, parameters: ParameterMode) -> None:
        self.params = params
        self.sources = sources
        self.parameters: ParameterMode = parameters
        self.inputs: dict[str, z3.ArithRef] = {}
        self.fixed: dict[str, float] = {}
        self._core: list[z3.BoolRef] = []
        self._definitions: list[Definition] = []
        self._radicands: list[Radicand] = []
        self._witness: list[z3.BoolRef] = []
        self._uses: list[str] = []
        self._measure: z3.ArithRef | None = None
        self._pin_domain: list[z3.BoolRef] = []
        self._env: dict[sp.Symbol, z3.ExprRef] = {}
        self._param_terms: dict[str, z3.ArithRef] = {}
        self._info = parameter_info()
        self._lowerings = 0

    # -- variables ------------------------------------------------------------------------------
    def param(self, name: str) -> sp.Symbol:
        """A sympy symbol standing for the numeric parameter ``name`` (a Params field)."""
        sym = sp.Symbol(name, real=True)
        self._env.setdefault(sym, self.param_term(name))
        return sym

    def param_term(self, name: str) -> z3.ArithRef:
        """The z3 term of parameter ``name``: a ranged variable (free) or its value (fixed)."""
        if name in self._param_terms:
            return self._param_terms[name]
        info = self._info.get(name)
        if info is None or info.low is None or info.high is None:
            raise ObligationError(f"parameter {name!r} is not a numeric parameter of spec/params.toml")
        value = getattr(self.params, name)
        if self.parameters == "fixed":
            term = exact(value)
            self.fixed[name] = float(value)
        else:
            term = z3.Real(name)
            self.inputs[name] = term
            self._core.extend([term >= exact(info.low), term <= exact(info.high)])
        self._param_terms[name] = term
        return term

    def bind(self, symbol: sp.Symbol, term: z3.ArithRef | sp.Symbol | float | int) -> None:
        """Give ``symbol`` a fixed z3 term, another symbol's term, or a number."""
        if isinstance(term, sp.Symbol):
            self._env[symbol] = self._term_of(term)
        elif isinstance(term, z3.ArithRef):
            self._env[symbol] = term
        else:
            self._env[symbol] = exact(term)

    def bind_param(self, symbol: sp.Symbol, name: str) -> None:
        """Bind a derivation symbol without a parameter of its own (e.g. ``a_brake``) to ``name``."""
        self._env[symbol] = self.param_term(name)

    def scene(
        self,
        name: str,
        low: float | None = None,
        high: float | None = None,
        *,
        strict_low: bool = False,
    ) -> sp.Symbol:
        """Declare a free scene input ``name`` with optional bounds; returns its sympy symbol."""
        sym = sp.Symbol(name, real=True)
        var = z3.Real(name)
        if name in self.inputs:
            raise ObligationError(f"input {name!r} declared twice")
        self.inputs[name] = var
        self._env[sym] = var
        if low is not None:
            self._core.append(var > exact(low) if strict_low else var >= exact(low))
        if high is not None:
            self._core.append(var <= exact(high))
        return sym

    def var(self, symbol: sp.Symbol) -> z3.ArithRef:
        """The z3 term currently bound to ``symbol`` (binding a parameter symbol on first use)."""
        return self._term_of(symbol)

    # -- terms ----------------------------------------------------------------------------------
    def _term_of(self, symbol: sp.Symbol) -> z3.ArithRef:
        if symbol not in self._env:
            q = S.QUANTITIES.get(symbol)
            if q is None or q.param is None:
                raise ObligationError(f"symbol {symbol} is not declared in this obligation")
            self._env[symbol] = self.param_term(q.param)
        term = self._env[symbol]
        if not isinstance(term, z3.ArithRef):
            raise ObligationError(f"symbol {symbol} is a condition, not a number")
        return term

    def truth(self, symbol: sp.Symbol) -> z3.BoolRef:
        """The z3 truth value of a condition defined by :meth:`compose` (a condition stage)."""
        term = self._env.get(symbol)
        if not isinstance(term, z3.BoolRef):
            raise ObligationError(f"symbol {symbol} is not a defined condition of this obligation")
        return term

    def _lower(self, expr: sp.Basic, sink: list[z3.BoolRef], record: bool = True) -> z3.ArithRef:
        self._bind_free(expr)
        self._lowerings += 1
        term, side = to_z3(expr, self._env, prefix=f"sqrt{self._lowerings}")
        if record:
            for i in range(0, len(side), 2):
                ge, eq = side[i], side[i + 1]
                self._radicands.append(Radicand(ge.arg(0), eq.arg(1), (ge, eq)))
        sink.extend(side)
        return term

    def _bind_free(self, expr: sp.Basic) -> None:
        for symbol in sorted(sp.sympify(expr).free_symbols, key=str):
            if symbol not in self._env:
                self._term_of(symbol)  # bind parameters on first use; undeclared inputs fail here

    def lower(self, expr: sp.Basic) -> z3.ArithRef:
        """The z3 term of ``expr``; its side conditions join the core assumptions."""
        return self._lower(expr, self._core)

    def define(self, name: str, expr: sp.Basic, *, abstractable: bool = False) -> sp.Symbol:
        """Name ``expr`` by a fresh variable; returns a symbol usable in later expressions."""
        sym = sp.Symbol(name, real=True)
        var = z3.Real(name)
        if sym in self._env:
            raise ObligationError(f"definition {name!r} declared twice")
        constraints: list[z3.BoolRef] = []
        term = self._lower(expr, constraints)
        constraints.append(var == term)
        self._env[sym] = var
        self._definitions.append(Definition(name, var, constraints, abstractable))
        return sym

    def define_condition(self, name: str, expr: sp.Basic) -> sp.Symbol:
        """Name the condition ``expr`` by a fresh z3 Bool; returns a symbol usable in conditions."""
        sym = sp.Symbol(name)
        var = z3.Bool(name)
        if sym in self._env:
            raise ObligationError(f"definition {name!r} declared twice")
        self._bind_free(expr)
        self._lowerings += 1
        formula, side = to_z3_bool(expr, self._env, prefix=f"sqrt{self._lowerings}")
        for i in range(0, len(side), 2):
            ge, eq = side[i], side[i + 1]
            self._radicands.append(Radicand(ge.arg(0), eq.arg(1), (ge, eq)))
        self._env[sym] = var
        self._definitions.append(Definition(name, var, [*side, var == formula], False))
        return sym

    # -- the rules' compositions ------------------------------------------------------------------
    def composition(self, rule: str) -> Composition:
        """``rule``'s composition under this profile's choices, built from :attr:`sources`."""
        choices = Choices.of(self.params)
        if not self.sources.replaced:
            return composition(rule, choices)
        return BUILDERS[rule](choices, self.sources.__getitem__)

    def compose(
        self,
        rule: str,
        inputs: Mapping[Quantity, sp.Expr | float],
        *,
        suffix: str = "",
        abstract: Iterable[str] = (),
        until: str | None = None,
    ) -> dict[str, sp.Symbol]:
        """Define every stage of ``rule``'s composition over ``inputs``; returns stage symbols by name.

        This is the same composition the running guard evaluates
        (:mod:`nsguard_ref.derivations.compositions`): each numeric stage becomes a
        :meth:`define` (``abstract`` names the stages that may be dropped), each condition stage a
        :meth:`define_condition`. An input not given must name a parameter (R5's wheelbase),
        which then fills it; ``suffix`` keeps two instances apart; ``until`` stops after that stage.
        """
        comp = self.composition(rule)
        env: dict[sp.Symbol, sp.Basic] = {}
        for q in comp.inputs:
            if q in inputs:
                env[q.symbol] = sp.sympify(inputs[q])
            elif q.param is None:
                raise ObligationError(f"{rule}: input {q.name} is not given")
        unknown = set(inputs) - set(comp.inputs)
        if unknown:
            names = sorted(q.name for q in unknown)
            raise ObligationError(f"{rule}: {names} are not inputs of the composition")
        drop = set(abstract)
        out: dict[str, sp.Symbol] = {}
        for st in comp.stages:
            expr = substituted(st.expr, env)
            name = f"{st.symbol!s}{suffix}"
            sym = (
                self.define_condition(name, expr)
                if st.condition
                else self.define(name, expr, abstractable=st.name in drop)
            )
            env[st.symbol] = sym
            out[st.name] = sym
            if st.name == until:
                break
        return out

    def result(self, key: str, subs: Mapping[Quantity, sp.Expr | float] | None = None) -> sp.Expr:
        """The derivation result ``key`` from :attr:`sources`, with quantities substituted."""
        expr = self.sources[key]
        if not subs:
            return expr
        return _simultaneous_subs(expr, tuple((q.symbol, sp.sympify(v)) for q, v in subs.items()))

    def assume(self, condition: z3.BoolRef) -> None:
        """An explicit hypothesis of the obligation."""
        self._core.append(condition)

    def lemma(self, name: str, instance: z3.BoolRef) -> None:
        """Assume ``instance``, an instance of the obligation ``name`` (which must be proved)."""
        self._core.append(instance)
        if name not in self._uses:
            self._uses.append(name)

    def witness_term(self, expr: sp.Basic) -> z3.ArithRef:
        """Lower ``expr`` for a witness condition only (its side conditions stay out of proofs)."""
        return self._lower(expr, self._witness, record=False)

    def measure(self, term: z3.ArithRef) -> z3.ArithRef:
        """Declare ``term`` the obligation's measured quantity (see :attr:`Query.measure`)."""
        self._measure = term
        return term

    def pin_domain(self, condition: z3.BoolRef) -> None:
        """A condition of the pin check only (see :attr:`Query.pin_domain`)."""
        self._pin_domain.append(condition)

    def witness(self, condition: z3.BoolRef) -> None:
        """A condition for the replayable witness of a counterexample (never a proof hypothesis)."""
        self._witness.append(condition)

    def query(self, goal: z3.BoolRef) -> Query:
        """Freeze the collected assumptions with ``goal``."""
        return Query(
            list(self._core),
            list(self._definitions),
            goal,
            dict(self.inputs),
            list(self._radicands),
            dict(self.fixed),
            list(self._witness),
            tuple(self._uses),
            self._measure,
            list(self._pin_domain),
        )


def substituted(expr: sp.Basic, mapping: Mapping[sp.Basic, sp.Basic]) -> sp.Basic:
    """``expr.xreplace(mapping)``, remembered in the process: the same stage over the same inputs
    is built by every obligation about its rule (and again on every run of the catalogue), and
    sympy re-evaluates each Min/Max it rebuilds — most of the time of building a query. Pure: the
    result depends on the expression and the mapping alone."""
    return _substituted(expr, tuple(mapping.items()))


@functools.lru_cache(maxsize=8192)
def _substituted(expr: sp.Basic, env: tuple[tuple[sp.Basic, sp.Basic], ...]) -> sp.Basic:
    return expr.xreplace(dict(env))


@functools.lru_cache(maxsize=8192)
def _simultaneous_subs(expr: sp.Basic, env: tuple[tuple[sp.Basic, sp.Basic], ...]) -> sp.Basic:
    """``expr.subs(dict(env), simultaneous=True)``, remembered (see :func:`substituted`)."""
    return expr.subs(dict(env), simultaneous=True)


def model_values(model: z3.ModelRef, inputs: Mapping[str, z3.ArithRef]) -> dict[str, str]:
    """The model's value of every input, as an exact rational or a 20-digit algebraic approximation."""
    out: dict[str, str] = {}
    for name, var in sorted(inputs.items()):
        val = model.eval(var, model_completion=True)
        if z3.is_rational_value(val):
            out[name] = str(Fraction(val.numerator_as_long(), val.denominator_as_long()))
        elif z3.is_algebraic_value(val):
            out[name] = val.as_decimal(20)
        else:  # pragma: no cover - inputs are real arithmetic
            out[name] = str(val)
    return out


def as_float(text: str) -> float:
    """A model value written by :func:`model_values` as a float (``"3/2"``, ``"1.54?"``)."""
    text = text.rstrip("?")
    value = float(Fraction(text))
    if not math.isfinite(value):  # pragma: no cover - rationals are finite
        raise ObligationError(f"model value {text!r} is not finite")
    return value
