"""Discharging obligations: each in its own z3 solver with its own timeout.

For one obligation under one profile:

1. *Vacuity*: the assumptions alone must be satisfiable, else the status is ``vacuous`` (the
   default strategy is tried first here, whatever the obligation's order).
2. *Domain*: no square root's radicand may be negative under the assumptions (with that root's
   own side conditions removed), else the side condition ``r*r == X`` would silently exclude
   inputs: status ``undefined``. One query over all radicands first; one per radicand only if it
   is not unsat.
3. *Abstract proof* (obligations with abstractable definitions): the assumptions without those
   definitions ∧ ¬goal unsat ⇒ ``proved`` — fewer assumptions, so the proof covers the original.
4. *Full*: assumptions ∧ ¬goal: ``unsat`` ⇒ proved; ``sat`` ⇒ a counterexample (its inputs as
   numbers), reported as a ``finding`` when the obligation documents one for the profile;
   ``unknown`` ⇒ not proved, with z3's reason.

Every query runs in a fresh solver with the obligation's timeout, once per strategy of the
obligation in order, until one gives a verdict. A proof that assumes a lemma (an instance of
another obligation) counts only when that lemma is proved under the same profile in the same run.
"""

from __future__ import annotations

import dataclasses
import fnmatch
import hashlib
import time
from collections.abc import Callable, Iterable, Sequence
from fractions import Fraction

import sympy as sp
import z3

from nsguard_ref.obligations.builder import Builder, ObligationError, Query, exact, model_values
from nsguard_ref.obligations.model import Obligation, Result, Status
from nsguard_ref.obligations.smt2 import to_smt2
from nsguard_ref.obligations.sources import Sources
from nsguard_ref.params import PROFILES, Params, load_params


def _solver(strategy: str) -> z3.Solver:
    if strategy == "default":
        return z3.Solver()
    if strategy == "preprocess":
        return z3.Then("simplify", "propagate-values", "solve-eqs", "smt").solver()
    if strategy == "nlsat":
        return z3.Tactic("qfnra-nlsat").solver()
    raise ObligationError(f"unknown z3 strategy {strategy!r}; known: default, preprocess, nlsat")


class Checker:
    """Runs queries with a list of strategies, each with the full timeout; remembers which decided."""

    def __init__(self, strategies: Sequence[str], timeout_s: float) -> None:
        self.strategies = tuple(strategies)
        self.timeout_ms = max(1, int(timeout_s * 1000))
        self.strategy = ""
        self.reason = ""

    def __call__(
        self, assertions: Sequence[z3.BoolRef], order: Sequence[str] | None = None
    ) -> tuple[z3.CheckSatResult, z3.Solver]:
        reasons: list[str] = []
        verdict, solver = z3.unknown, z3.Solver()
        for strategy in self.strategies if order is None else order:
            solver = _solver(strategy)
            solver.set("timeout", self.timeout_ms)
            solver.add(*assertions)
            verdict = solver.check()
            self.strategy = strategy
            if verdict != z3.unknown:
                return verdict, solver
            reasons.append(f"{strategy}: {solver.reason_unknown()}")
        self.reason = "; ".join(reasons)
        return verdict, solver


def _without(assertions: Iterable[z3.BoolRef], drop: Iterable[z3.BoolRef]) -> list[z3.BoolRef]:
    dropped = list(drop)
    return [a for a in assertions if not any(a.eq(d) for d in dropped)]


def fresh_context() -> None:
    """Start a new default z3 context for the next obligation.

    z3's behaviour on a nonlinear query depends on the internal ids of the terms already created
    in its context, so an obligation could be proved in 1 s after one history and time out after
    another (seen: sampled.cap_sound after the certificate tests). Every obligation is built in a
    context of its own, so its verdict depends on it alone. The z3 Python API keeps the default
    context in ``z3._main_ctx`` and creates it afresh when it is ``None``; no term of an earlier
    obligation is used after this point.
    """
    z3.z3._main_ctx = None


def build(ob: Obligation, params: Params, sources: Sources | None = None) -> Query:
    """The z3 query of ``ob`` under ``params`` (in a fresh z3 context)."""
    fresh_context()
    b = Builder(params, sources if sources is not None else Sources.default(), ob.mode(params.profile))
    goal = ob.build(b)
    return b.query(goal)


_MEMO: dict[str, Result] = {}
_MEMO_SIZE = 4096


def clear_memo() -> None:
    """Forget every remembered result (:func:`discharge` then solves every query again)."""
    _MEMO.clear()


def _memo_key(ob: Obligation, profile: str, q: Query, documented: str | None) -> str:
    """What decides a result: the queries as z3 prints them, the strategies, the timeout and the
    documented finding (a changed derivation, parameter, source or catalogue entry changes a query)."""
    parts = [ob.name, profile, repr(ob.strategies), repr(ob.timeout_s), repr(documented)]
    parts += [a.sexpr() for a in q.assumptions()]
    parts += ["--abstract--", *(a.sexpr() for a in q.assumptions(abstract=True))]
    parts += ["--goal--", q.goal.sexpr(), repr(sorted(q.uses)), repr(sorted(q.fixed.items()))]
    parts += [f"{r.radicand.sexpr()} {[c.sexpr() for c in r.side]}" for r in q.radicands]
    return hashlib.sha256("\n".join(parts).encode()).hexdigest()


def discharge(
    ob: Obligation,
    profile: str,
    *,
    sources: Sources | None = None,
    params: Params | None = None,
) -> Result:
    """Discharge ``ob`` under ``profile`` (or ``params``); see the module docstring.

    Results are remembered in the process by the query they decide (:func:`_memo_key`): the
    same query again (the docs generator re-runs the catalogue on every render) returns the
    same :class:`Result`, its time that of the solve; anything that changes a query is solved
    afresh. :func:`clear_memo` forgets them."""
    t0 = time.perf_counter()
    params = params if params is not None else load_params(profile)
    q = build(ob, params, sources)
    documented = ob.findings.get(profile)
    key = _memo_key(ob, profile, q, documented)
    if key in _MEMO:
        return _MEMO[key]
    res = _discharge(ob, profile, q, documented, t0)
    if len(_MEMO) >= _MEMO_SIZE:
        _MEMO.pop(next(iter(_MEMO)))
    _MEMO[key] = res
    return res


def _discharge(ob: Obligation, profile: str, q: Query, documented: str | None, t0: float) -> Result:
    _check = Checker(ob.strategies, ob.timeout_s)

    def result(
        status: Status,
        query: str,
        solver: z3.Solver,
        verdict: z3.CheckSatResult,
        reason: str | None = None,
        model: dict[str, str] | None = None,
    ) -> Result:
        return Result(
            name=ob.name,
            profile=profile,
            status=status,
            seconds=time.perf_counter() - t0,
            query=query,
            reason=reason,
            model=model,
            fixed=q.fixed,
            smt2=to_smt2(solver, ob.name, profile, query),
            expected=str(verdict),
            strategy=_check.strategy,
            uses=q.uses,
        )

    full = q.assumptions()
    # A satisfiable set of assumptions is usually found fastest by the default strategy.
    sat_first = ("default", *[s for s in ob.strategies if s != "default"])
    verdict, solver = _check(full, sat_first)
    if verdict == z3.unsat:
        return result("vacuous", "vacuity", solver, verdict, "the assumptions are unsatisfiable")
    if verdict == z3.unknown:
        return result("unknown", "vacuity", solver, verdict, f"vacuity check: {_check.reason}")

    if q.radicands:
        loose = _without(full, [c for r in q.radicands for c in r.side])
        verdict, solver = _check([*loose, z3.Or(*[r.radicand < 0 for r in q.radicands])])
        if verdict != z3.unsat:
            for rad in q.radicands:
                verdict, solver = _check([*_without(full, rad.side), rad.radicand < 0])
                if verdict == z3.sat:
                    return result(
                        "undefined",
                        "domain",
                        solver,
                        verdict,
                        f"radicand {rad.radicand} can be negative",
                        model_values(solver.model(), q.inputs),
                    )
                if verdict == z3.unknown:
                    return result("unknown", "domain", solver, verdict, f"domain check: {_check.reason}")

    if q.abstractable:
        verdict, solver = _check([*q.assumptions(abstract=True), z3.Not(q.goal)])
        if verdict == z3.unsat:
            return _proved(result, solver, verdict, "abstract", documented)

    verdict, solver = _check([*full, z3.Not(q.goal)])
    if verdict == z3.unsat:
        return _proved(result, solver, verdict, "full", documented)
    if verdict == z3.sat:
        model = model_values(solver.model(), q.inputs)
        if documented is not None:
            return _pinned_finding(ob, profile, q, full, _check, result, documented, model, solver)
        return result("counterexample", "full", solver, verdict, "the goal fails for the model", model)
    return result("unknown", "full", solver, verdict, _check.reason)


def _pinned_finding(
    ob: Obligation,
    profile: str,
    q: Query,
    full: Sequence[z3.BoolRef],
    check: Checker,
    result: Callable[..., Result],
    documented: str,
    model: dict[str, str],
    solver: z3.Solver,
) -> Result:
    """A documented finding, checked against its pin: the measure may not go below it."""
    pin = ob.pins.get(profile)
    if isinstance(pin, str):  # a region pin: the named obligation proves the rest
        return result("finding", "full", solver, z3.sat, documented, model)
    if pin is None or q.measure is None:
        return result("finding", "full", solver, z3.sat, documented, model)
    verdict, pin_solver = check([*full, *q.pin_domain, q.measure < exact(pin)])
    if verdict == z3.unsat:
        return result("finding", "full", solver, z3.sat, documented, model)
    if verdict == z3.sat:
        worse = model_values(pin_solver.model(), q.inputs)
        value = pin_solver.model().eval(q.measure, model_completion=True)
        return result(
            "finding_worse",
            "pin",
            pin_solver,
            verdict,
            f"worse than documented: the measure reaches {_decimal(value)} < pin {pin:g} ({documented})",
            worse,
        )
    return result("unknown", "pin", pin_solver, verdict, f"pin check: {check.reason}")


def _decimal(value: z3.ExprRef) -> str:
    if z3.is_algebraic_value(value):
        return str(value.as_decimal(12))
    if z3.is_rational_value(value):
        return f"{float(Fraction(value.numerator_as_long(), value.denominator_as_long())):.6g}"
    return str(value)


def worst_measure(
    ob: Obligation, profile: str, *, steps: int = 40, timeout_s: float | None = None
) -> tuple[float, float]:
    """Bracket the lowest value of ``ob``'s measure under ``profile`` by bisection: ``(lo, hi)``.

    "measure < lo" is unsat and "measure < hi" is sat (``hi`` is reached). Used to set and check
    the pins of documented findings; each step is one query under the obligation's strategies.
    """
    q = build(ob, load_params(profile))
    if q.measure is None:
        raise ObligationError(f"{ob.name} declares no measure")
    check = Checker(ob.strategies, timeout_s if timeout_s is not None else ob.timeout_s)
    base = [*q.assumptions(), *q.pin_domain]

    def reaches(t: float) -> bool:
        verdict, _ = check([*base, q.measure < exact(t)])
        if verdict == z3.unknown:
            raise ObligationError(f"{ob.name}@{profile}: measure < {t:g} undecided ({check.reason})")
        return bool(verdict == z3.sat)

    hi = 0.0
    if not reaches(hi):
        raise ObligationError(f"{ob.name}@{profile}: the measure never goes below 0 (no finding)")
    lo = -1.0
    while reaches(lo):
        hi, lo = lo, lo * 4.0
        if lo < -1e9:
            raise ObligationError(f"{ob.name}@{profile}: the measure is unbounded below")
    for _ in range(steps):
        mid = (lo + hi) / 2.0
        if reaches(mid):
            hi = mid
        else:
            lo = mid
    return lo, hi


def _proved(
    result: Callable[..., Result],
    solver: z3.Solver,
    verdict: z3.CheckSatResult,
    query: str,
    documented: str | None,
) -> Result:
    if documented is not None:
        return result(
            "finding_not_reproduced",
            query,
            solver,
            verdict,
            f"documented as a finding ({documented}) but proved: update the catalogue",
        )
    return result("proved", query, solver, verdict)


class _Recording(Sources):
    """Sources that remember which expressions a build reads."""

    def __init__(self, base: Sources, seen: set[str]) -> None:
        super().__init__(base.exprs, base.replaced)
        object.__setattr__(self, "_seen", seen)

    def __getitem__(self, key: str) -> sp.Expr:
        self._seen.add(key)  # type: ignore[attr-defined]
        return super().__getitem__(key)


def readers(
    pairs: Sequence[tuple[Obligation, str]], key: str, sources: Sources | None = None
) -> list[tuple[Obligation, str]]:
    """The pairs whose query reads the source expression ``key`` (their builds are run, not solved).

    A pair that does not read ``key`` builds the same query whatever ``key`` holds, so only these
    can change verdict when that expression is replaced.
    """
    base = sources if sources is not None else Sources.default()
    params: dict[str, Params] = {}
    out: list[tuple[Obligation, str]] = []
    for ob, profile in pairs:
        seen: set[str] = set()
        build(ob, params.setdefault(profile, load_params(profile)), _Recording(base, seen))
        if key in seen:
            out.append((ob, profile))
    return out


def select(
    obligations: Sequence[Obligation], profiles: Sequence[str] | None = None, only: str | None = None
) -> list[tuple[Obligation, str]]:
    """The (obligation, profile) pairs to run, in catalogue order then profile order.

    ``only`` is a shell-style pattern matched against the obligation name (``"qp.*"``) or
    ``name@profile``.
    """
    chosen = PROFILES if profiles is None else tuple(profiles)
    out: list[tuple[Obligation, str]] = []
    for profile in chosen:
        for ob in obligations:
            if profile not in ob.profiles:
                continue
            if only is not None and not (
                fnmatch.fnmatchcase(ob.name, only) or fnmatch.fnmatchcase(f"{ob.name}@{profile}", only)
            ):
                continue
            out.append((ob, profile))
    return out


def _with_lemmas(
    pairs: Sequence[tuple[Obligation, str]], catalogue: Sequence[Obligation]
) -> list[tuple[Obligation, str]]:
    """``pairs`` plus every lemma they may use (declared by ``Obligation.lemmas``, and the lemmas'
    lemmas), each lemma before the obligations that use it."""
    by_name = {ob.name: ob for ob in catalogue}
    out: list[tuple[Obligation, str]] = []
    seen: set[tuple[str, str]] = set()

    def add(ob: Obligation, profile: str) -> None:
        if (ob.name, profile) in seen:
            return
        seen.add((ob.name, profile))
        for lemma in ob.lemmas:  # a lemma's own lemmas first (the tree, depth first)
            lem = by_name[lemma]
            if profile in lem.profiles:
                add(lem, profile)
        out.append((ob, profile))

    for ob, profile in pairs:
        add(ob, profile)
    return out


def run(
    pairs: Sequence[tuple[Obligation, str]],
    *,
    sources: Sources | None = None,
    progress: Callable[[Result], None] | None = None,
    catalogue: Sequence[Obligation] | None = None,
) -> list[Result]:
    """Discharge every pair in order, lemmas they use first.

    ``progress`` is called with each result as it completes. A result whose proof assumes a lemma
    that is not proved under the same profile is downgraded to ``unknown``.
    """
    if catalogue is None:
        from nsguard_ref.obligations.catalogue import CATALOGUE

        catalogue = CATALOGUE
    todo = _with_lemmas(pairs, catalogue)
    params = {p: load_params(p) for p in {p for _, p in todo}}
    done: dict[tuple[str, str], Result] = {}
    out: list[Result] = []
    for ob, profile in todo:
        res = discharge(ob, profile, sources=sources, params=params[profile])
        missing = [
            u for u in res.uses if done.get((u, profile)) is None or done[(u, profile)].status != "proved"
        ]
        if res.status == "proved" and missing:
            states = ", ".join(
                f"{u} is {done[(u, profile)].status if (u, profile) in done else 'not run'}" for u in missing
            )
            res = dataclasses.replace(res, status="unknown", reason=f"relies on a lemma not proved: {states}")
        narrower = [
            u for u in res.uses if not res.fixed and (u, profile) in done and done[(u, profile)].fixed
        ]
        if res.status == "proved" and narrower:
            res = dataclasses.replace(
                res,
                status="unknown",
                reason=f"every parameter is free but it relies on lemmas proved only at the profile's "
                f"values: {', '.join(narrower)}",
            )
        done[(ob.name, profile)] = res
        out.append(res)
        if progress is not None:
            progress(res)
    return out
