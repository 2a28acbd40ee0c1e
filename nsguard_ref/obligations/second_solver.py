"""The re-check of the exported queries (:mod:`nsguard_ref.obligations.smt2`) by a second solver, cvc5.

The re-check (:func:`recheck`) runs cvc5 through its Python API (PyPI ``cvc5``, a ``dev``
dependency) in a child process (:class:`~nsguard_ref.obligations.cvc5_runner.Cvc5`, re-exported
here with its budget). Its budget is a deterministic *resource* limit per query and logic
(cvc5's ``rlimit-per``, :data:`RLIMIT_PER` units), never wall time, so a verdict does not depend on
the machine's load; the worker's start-up is outside it. When cvc5 gives no verdict on the full
query, the re-check tries the derived exports :data:`ROUTES` names for that obligation, each named
after the full one (``<name>@<profile>.<variant>.smt2``), each decided by z3 too, each under
:data:`RLIMIT_DERIVED`:

- ``inline``: the same query with every defining equation ``v = t`` substituted (``v`` no longer
  occurs): equisatisfiable, so the verdict is the theorem's own;
- ``fixed``: the obligation rebuilt with its parameters fixed at the profile's values (only for a
  proved obligation whose parameters are free): cvc5 then confirms the profile's instance only;
- ``fixed.split`` / ``split``: the fixed (or inlined) query split along its case conditions (the
  conditions of its if-then-else terms, the disjuncts of a top-level disjunction), one export per
  case, at most :data:`~nsguard_ref.obligations.smt2.MAX_CASES`: unsat when every case is unsat,
  sat when a case is sat;
- ``pinned``: for a finding, the query with every input pinned to z3's counterexample: cvc5
  confirms that this counterexample is one.

:func:`ladder` walks all of them in turn (``recheck(..., derived=True)``); that is how the routes
were chosen. The policy (``tests/test_obligations_solvers.py``): cvc5's verdict must equal z3's, on
every export used; a different verdict fails; an obligation no route decides must be listed in
:data:`SINGLE_SOLVER` with the reason, and is reported (``docs/proofs.md``) as single-solver.
"""

from __future__ import annotations

import dataclasses
import json
import sys
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import z3

from nsguard_ref.obligations.cvc5_runner import (
    CVC5_LOGICS,
    RLIMIT_PER,
    SAFETY_NET_S,
    Answer,
    Cvc5,
    SecondSolverError,
    import_cvc5,
)
from nsguard_ref.obligations.discharge import Checker, build
from nsguard_ref.obligations.model import Obligation, Result
from nsguard_ref.obligations.smt2 import (
    assertions_of,
    case_split,
    derived_file,
    inline_definitions,
    query_text,
)
from nsguard_ref.params import load_params

__all__ = [
    "CVC5_LOGICS",
    "RECORD",
    "RLIMIT_DERIVED",
    "RLIMIT_PER",
    "ROUTES",
    "ROUTE_BUDGETS",
    "ROUTE_NAMES",
    "SAFETY_NET_S",
    "SINGLE_SOLVER",
    "Answer",
    "Attempt",
    "Cvc5",
    "Export",
    "Level",
    "Recheck",
    "SecondSolverError",
    "ladder",
    "recheck",
    "recheck_all",
    "route_level",
    "table",
    "write_record",
    "write_second_solver",
    "z3_verdict",
]

# ---------------------------------------------------------------------------------------------
# the budget
RLIMIT_DERIVED: Mapping[str, int] = {"QF_NRA": 400_000, "ALL": 1_000_000}
"""The budget of a derived export (:data:`ROUTES`), coverings first: a fixed-parameter instance
is a problem in few variables, which coverings decides (the largest measured: 277,283 units,
the inlined ``qp.projection_identity.m8``; 167,465 for ``r1.v_allow_tight@rss`` fixed), while
incremental linearisation mostly runs to its limit."""

ROUTES: Mapping[str, tuple[str, ...]] = {
    **dict.fromkeys(
        (
            "r1.v_allow_sound",
            "r1.v_allow_tight",
            "sampled.margin_monotone_accel",
            "sampled.margin_monotone_state",
            "sampled.cap_at_actuation",
            "sampled.cap_maximal",
            "sampled.cap_units",
        ),
        ("fixed",),
    ),
    **dict.fromkeys(("sampled.cap_units_converse", "sampled.cap_monotone_d"), ("fixed.split",)),
    "step.invariant.r1": ("fixed", "pinned"),
    **dict.fromkeys(("qp.projection_identity.m6", "qp.projection_identity.m8"), ("inline",)),
}
"""Obligation → the derived routes (:data:`ROUTE_NAMES`) the re-check tries, in order, when cvc5
gives no verdict on the full query (a route that does not apply — nothing free to fix, no model to
pin — is passed over). Chosen by measurement: ``recheck(..., derived=True)`` walks the whole ladder,
and the obligations of :data:`SINGLE_SOLVER` are those no route decided."""

ROUTE_BUDGETS: Mapping[str, tuple[Mapping[str, int], float]] = {
    "sampled.cap_monotone_d": ({"QF_NRA": 2_000_000}, 300.0),
}
"""Obligation → the budget of its derived exports and their hang net (s), where
:data:`RLIMIT_DERIVED` is too small: coverings decides every case of ``sampled.cap_monotone_d``'s
fixed-parameter split, the largest at 1,353,210 units (56 s on a loaded 2-core machine)."""

_MONOTONE = (
    "v_allow's two branches compared (an obstacle speed below 0 against one at 0, where the "
    "branches meet): no cvc5 verdict on the full query or its fixed-parameter instance; of the 8 "
    "cases of the instance's split 7 are decided and on that one coverings ran 60 s without "
    "spending its budget (1,000,000 units); r1.v_allow_monotone_v_obs, which assumes it, and the "
    "above-0 lemma are re-checked"
)
SINGLE_SOLVER: Mapping[str, str] = {
    "r1.v_allow_monotone_v_obs.below_0": _MONOTONE,
    "tight.no_needless_braking.r1": "R1's whole composition (v_allow, the template, the sampled "
    "cap) under the out-of-reach hypotheses: no cvc5 verdict on the full query; of the 8 cases of "
    "its inlined split 7 are decided and on the first coverings ran 120 s without spending its "
    "budget (3,000,000 units)",
}
"""Obligation → why cvc5 gives no verdict on any of its exports (every profile it runs under).
An obligation left undecided by cvc5 and not listed here fails the re-check test."""


@dataclass(frozen=True)
class Export:
    """One query for the second solver: its file stem (``name@profile[.variant]``) and text."""

    key: str
    text: str
    assertions: tuple[z3.BoolRef, ...] = field(default=(), repr=False, compare=False)


@dataclass(frozen=True)
class Level:
    """One rung of the ladder: its route (``"full query"``, ``"inlined"``, ``"fixed instance"``,
    ``"split"``, ``"fixed instance, split"``) and its exports."""

    route: str
    exports: tuple[Export, ...]


def ladder(ob: Obligation, result: Result) -> Iterator[Level]:
    """The full query, then the derived exports (module docstring), built lazily in that order."""
    name, profile = result.name, result.profile
    key = f"{name}@{profile}"
    yield Level("full query", (Export(key, result.smt2),))
    z3.z3._main_ctx = None  # a fresh context, as for every obligation
    inlined = inline_definitions(assertions_of(result.smt2))
    text = query_text(inlined, name, profile, "inlined")
    base = Level("inlined", (Export(f"{key}.inline", text, tuple(inlined)),))
    yield base
    fixed = _fixed_instance(ob, result)
    if fixed is not None:
        base = Level(
            "fixed instance",
            (Export(f"{key}.fixed", query_text(fixed, name, profile, "fixed-parameter"), tuple(fixed)),),
        )
        yield base
    cases = case_split(list(base.exports[0].assertions))
    if cases:
        exports = _cases(base.exports[0].key, cases, name, profile)
        yield Level("fixed instance, split" if fixed is not None else "split", exports)


ROUTE_NAMES: Mapping[str, str] = {
    "fixed": "fixed instance",
    "fixed.split": "fixed instance, split",
    "pinned": "pinned model",
    "inline": "inlined",
    "split": "split",
}
"""The derived routes :data:`ROUTES` may name, and the route each is reported as."""


def route_level(ob: Obligation, result: Result, route: str) -> Level | None:
    """The derived exports of one route (:data:`ROUTE_NAMES`); ``None`` when it does not apply
    (no free parameter to fix, no model to pin)."""
    name, profile = result.name, result.profile
    key = f"{name}@{profile}"
    z3.z3._main_ctx = None  # a fresh context, as for every obligation
    if route == "pinned":
        pinned = _pinned_model(result)
        if pinned is None:
            return None
        text = query_text(pinned, name, profile, "pinned-model")
        return Level(ROUTE_NAMES[route], (Export(f"{key}.pinned", text, tuple(pinned)),))
    if route == "inline":
        inlined = inline_definitions(assertions_of(result.smt2))
        text = query_text(inlined, name, profile, "inlined")
        return Level(ROUTE_NAMES[route], (Export(f"{key}.inline", text, tuple(inlined)),))
    if route == "split":
        inlined = inline_definitions(assertions_of(result.smt2))
        cases = case_split(inlined)
        if not cases:
            return None
        return Level(ROUTE_NAMES[route], _cases(f"{key}.inline", cases, name, profile))
    fixed = _fixed_instance(ob, result)
    if fixed is None:
        return None
    if route == "fixed":
        text = query_text(fixed, name, profile, "fixed-parameter")
        return Level(ROUTE_NAMES[route], (Export(f"{key}.fixed", text, tuple(fixed)),))
    if route == "fixed.split":
        cases = case_split(fixed)
        if not cases:
            return None
        return Level(ROUTE_NAMES[route], _cases(f"{key}.fixed", cases, name, profile))
    raise SecondSolverError(f"unknown derived route {route!r} (one of {', '.join(ROUTE_NAMES)})")


def _cases(stem: str, cases: Sequence[Sequence[z3.BoolRef]], name: str, profile: str) -> tuple[Export, ...]:
    return tuple(
        Export(f"{stem}.case{i + 1}", query_text(c, name, profile, f"case {i + 1} of {len(cases)}"), tuple(c))
        for i, c in enumerate(cases)
    )


def _pinned_model(result: Result) -> list[z3.BoolRef] | None:
    """A finding's full query with every input z3's counterexample gives pinned to its value
    (definitions substituted): cvc5 then confirms that this counterexample is one."""
    if result.expected != "sat" or not result.model:
        return None
    assertions = assertions_of(result.smt2)
    consts: dict[str, z3.ExprRef] = {}
    for a in assertions:
        for v in z3.z3util.get_vars(a):
            consts.setdefault(str(v), v)
    pins = [consts[k] == z3.RealVal(value) for k, value in sorted(result.model.items()) if k in consts]
    if not pins:
        return None
    return inline_definitions([*assertions, *pins])


def _fixed_instance(ob: Obligation, result: Result) -> list[z3.BoolRef] | None:
    """The deciding query rebuilt with every parameter at the profile's value (inlined), for a
    proved obligation with free parameters; ``None`` otherwise."""
    if result.fixed or result.expected != "unsat" or result.query not in ("full", "abstract"):
        return None
    q = build(dataclasses.replace(ob, parameters="fixed"), load_params(result.profile))
    if not q.fixed:
        return None
    return inline_definitions([*q.assumptions(abstract=result.query == "abstract"), z3.Not(q.goal)])


# ---------------------------------------------------------------------------------------------
# the re-check
@dataclass(frozen=True)
class Attempt:
    """cvc5 on one level: its verdict, the units its exports used (the largest), and z3's."""

    route: str
    cvc5: str
    z3: str
    units: int
    detail: str = ""
    exports: tuple[str, ...] = ()


@dataclass(frozen=True)
class Recheck:
    """The second solver's result for one obligation under one profile."""

    name: str
    profile: str
    z3: str
    attempts: tuple[Attempt, ...]
    reason: str = ""

    @property
    def key(self) -> str:
        return f"{self.name}@{self.profile}"

    @property
    def decided(self) -> Attempt | None:
        """The attempt that gave cvc5's verdict, if any."""
        last = self.attempts[-1] if self.attempts else None
        return last if last is not None and last.cvc5 in ("sat", "unsat") else None

    @property
    def agrees(self) -> bool:
        d = self.decided
        return d is not None and d.cvc5 == d.z3

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "profile": self.profile,
            "z3": self.z3,
            "attempts": [dataclasses.asdict(a) for a in self.attempts],
            **({"reason": self.reason} if self.reason else {}),
        }


def _combine(verdicts: Sequence[str]) -> str:
    """A level's verdict: unsat when every export is, sat when one is (the rest decided)."""
    if all(v == "unsat" for v in verdicts):
        return "unsat"
    if "sat" in verdicts and all(v in ("sat", "unsat") for v in verdicts):
        return "sat"
    return next((v for v in verdicts if v not in ("sat", "unsat")), "unknown")


def z3_verdict(ob: Obligation, assertions: Sequence[z3.BoolRef]) -> str:
    """z3's verdict on a derived export, with the obligation's strategies and timeout."""
    verdict, _ = Checker(ob.strategies, ob.timeout_s)(list(assertions))
    return str(verdict)


def _routed(ob: Obligation, result: Result) -> Iterator[Level]:
    """The full query, then the derived routes :data:`ROUTES` names, each built when reached (each
    in a fresh z3 context)."""
    yield next(ladder(ob, result))
    for route in ROUTES.get(ob.name, ()):
        level = route_level(ob, result, route)
        if level is not None:
            yield level


def recheck(
    ob: Obligation,
    result: Result,
    cvc5: Cvc5,
    written: Callable[[Export], None] | None = None,
    *,
    derived: bool = False,
) -> Recheck:
    """cvc5 on ``result``'s full query, and with ``derived`` down the ladder of its derived exports
    until a level is decided (module docstring; the ladder can take minutes per hard query, so the
    shipped record and the test use the full query alone).

    ``written`` is called with every derived export tried (to save it next to the full one)."""
    attempts: list[Attempt] = []
    levels = ladder(ob, result) if derived else _routed(ob, result)
    for level in levels:
        verdicts, z3s, details = [], [], []
        units = 0
        budget, net = (
            (None, None)
            if level.route == "full query"
            else ROUTE_BUDGETS.get(ob.name, (RLIMIT_DERIVED, None))
        )
        for ex in level.exports:
            if written is not None and ex.assertions:
                written(ex)
            answer = cvc5.check(ex.text, budget, net)
            verdicts.append(answer.verdict)
            units = max(units, answer.units)
            if answer.detail and answer.verdict not in ("sat", "unsat"):
                details.append(f"{ex.key}: {answer.detail}")
            z3s.append(result.expected if not ex.assertions else z3_verdict(ob, ex.assertions))
            if answer.verdict not in ("sat", "unsat"):
                break  # the level is not decided: no need to run its other cases
        attempts.append(
            Attempt(
                level.route,
                _combine(verdicts) if len(verdicts) == len(level.exports) else verdicts[-1],
                _combine(z3s) if len(z3s) == len(level.exports) else "",
                units,
                "; ".join(details),
                tuple(ex.key for ex in level.exports),
            )
        )
        if attempts[-1].cvc5 in ("sat", "unsat"):
            break
    reason = "" if attempts and attempts[-1].cvc5 in ("sat", "unsat") else SINGLE_SOLVER.get(ob.name, "")
    return Recheck(result.name, result.profile, result.expected, tuple(attempts), reason)


def recheck_all(
    obligations: Sequence[Obligation],
    results: Sequence[Result],
    directory: Path | None = None,
    progress: Callable[[Recheck], None] | None = None,
    *,
    derived: bool = False,
) -> list[Recheck]:
    """:func:`recheck` every result; with ``directory``, the derived exports tried are written there."""
    by_name = {ob.name: ob for ob in obligations}
    out: list[Recheck] = []

    def save(ex: Export) -> None:
        if directory is not None:
            directory.mkdir(parents=True, exist_ok=True)
            (directory / f"{ex.key}.smt2").write_text(ex.text)

    with Cvc5() as cvc5:
        for r in results:
            rc = recheck(by_name[r.name], r, cvc5, save, derived=derived)
            out.append(rc)
            if progress is not None:
                progress(rc)
    return out


RECORD = "cvc5.json"
"""The re-check's record, next to the exports (``nsguard-ref prove --smt2 DIR --second-solver`` writes it)."""


def write_record(directory: Path, rechecks: Sequence[Recheck]) -> Path:
    path = directory / RECORD
    doc = {
        "rlimit_per": dict(RLIMIT_PER),
        "rlimit_derived": dict(RLIMIT_DERIVED),
        "route_budgets": {name: dict(budget) for name, (budget, _) in ROUTE_BUDGETS.items()},
        "results": [r.to_dict() for r in rechecks],
    }
    path.write_text(json.dumps(doc, indent=1) + "\n")
    return path


def write_second_solver(obligations: Sequence[Obligation], results: Sequence[Result], directory: Path) -> str:
    """Re-check every result with cvc5, write the derived exports it tried and :data:`RECORD` in
    ``directory`` (stale derived exports removed); returns a one-line summary."""
    try:
        import_cvc5()
    except SecondSolverError as exc:
        return f"no cvc5 re-check: {exc}"
    directory.mkdir(parents=True, exist_ok=True)
    for old in directory.glob("*.smt2"):
        if derived_file(old.name):
            old.unlink()
    total = len(results)
    done: list[Recheck] = []

    def progress(rc: Recheck) -> None:
        done.append(rc)
        verdict = rc.decided.cvc5 if rc.decided is not None else "no verdict"
        print(f"  cvc5 [{len(done)}/{total}] {rc.key}: {verdict}", file=sys.stderr, flush=True)

    rechecks = recheck_all(obligations, results, directory, progress)
    write_record(directory, rechecks)
    decided = sum(rc.decided is not None for rc in rechecks)
    wrong = [rc.key for rc in rechecks if rc.decided is not None and not rc.agrees]
    full = sum(rc.decided is not None and rc.decided.route == "full query" for rc in rechecks)
    line = f"cvc5 decides {decided} of {len(rechecks)} ({full} on the full query)"
    return line + (f"; DIFFERENT VERDICT from z3: {', '.join(wrong)}" if wrong else ", each as z3 does")


def table(doc: Mapping[str, Any]) -> list[str]:
    """The cvc5 table of ``docs/proofs.md`` from a record (:func:`write_record`), as lines."""
    rows = doc.get("results", [])
    decided = [r for r in rows if r["attempts"] and r["attempts"][-1]["cvc5"] in ("sat", "unsat")]
    full = [r for r in decided if r["attempts"][-1]["route"] == "full query"]
    lines = [
        f"cvc5 {len(decided)} of {len(rows)} obligation × profile pairs decided, the same verdict as "
        f"z3 on each ({len(full)} on the full query; the others on a derived export: `inlined` = "
        "definitions substituted, equisatisfiable; `fixed instance` = parameters at the profile's "
        "values, so cvc5 confirms that instance only; `split` = one export per case, each decided; "
        "`pinned model` = a finding's inputs pinned to z3's counterexample, so cvc5 confirms that "
        "counterexample). Budget per query: "
        + ", ".join(f"{n:,} resource units in {logic}" for logic, n in doc.get("rlimit_per", {}).items())
        + " (a derived export: "
        + ", ".join(f"{n:,} in {logic}" for logic, n in doc.get("rlimit_derived", {}).items())
        + "".join(
            f"; `{name}`'s own: " + ", ".join(f"{n:,} in {logic}" for logic, n in budget.items())
            for name, budget in doc.get("route_budgets", {}).items()
        )
        + "), tried in that order, no wall time; *units* is the most one export of the "
        "deciding route used. Recorded by `nsguard-ref prove --smt2 proofs/smt2 --second-solver` "
        f"(`proofs/smt2/{RECORD}`).",
        "",
        "| obligation | z3 | cvc5 | route | units | reason if single-solver |",
        "|---|---|---|---|---|---|",
    ]
    for r in rows:
        last: Mapping[str, Any] = r["attempts"][-1] if r["attempts"] else {"cvc5": ""}
        ok = last["cvc5"] in ("sat", "unsat")
        cvc5 = last["cvc5"] if ok else "no verdict"
        route = last["route"] if ok else (" → ".join(a["route"] for a in r["attempts"]) or "not sent")
        units = f"{last['units']:,}" if ok else "—"
        why = "" if ok else r.get("reason", "")
        lines.append(f"| `{r['name']}@{r['profile']}` | {r['z3']} | {cvc5} | {route} | {units} | {why} |")
    return lines
